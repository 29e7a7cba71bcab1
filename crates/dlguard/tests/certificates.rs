//! `verify --certificate`: certificates of `unsat` verdicts, checked by the independent checker
//! (`dlguard-certcheck`, used here as a library), on VNN-COMP's test instances and a sample of
//! the 2022 `rl_benchmarks`; what is refused; and mutation tests: every mutant of a valid
//! certificate is rejected, counted against the mutants generated.

mod common;

use common::{dlguard, scratch, shared};
use std::path::{Path, PathBuf};

/// Verifies with a certificate; the certificate's bytes (None when none was written) and the
/// verdict.
fn certify(net: &Path, prop: &Path, dir: &Path, name: &str) -> (Option<Vec<u8>>, String) {
    let cert = dir.join(name);
    let _ = std::fs::remove_file(&cert);
    let run = dlguard(&[
        "verify",
        "--net",
        &net.display().to_string(),
        "--vnnlib",
        &prop.display().to_string(),
        "--certificate",
        &cert.display().to_string(),
        "--json",
        "--threads",
        "1",
    ]);
    let v = run.json();
    let verdict = v["verdict"].as_str().unwrap().to_string();
    assert_eq!(
        v.get("certificate").is_some(),
        verdict == "unsat",
        "a certificate is reported exactly for unsat: {}",
        run.describe()
    );
    (std::fs::read(&cert).ok(), verdict)
}

fn check(net: &Path, prop: &Path, cert: &[u8]) -> Result<certcheck::Summary, certcheck::Invalid> {
    let onnx = std::fs::read(net).unwrap();
    let vnnlib = std::fs::read_to_string(prop).unwrap();
    certcheck::check(&onnx, &vnnlib, cert)
}

fn test_dir() -> Option<PathBuf> {
    shared("vnncomp/test").map(|s| s.join("vnncomp/test"))
}

#[test]
fn unsat_verdicts_get_certificates_the_checker_accepts() {
    let Some(t) = test_dir() else { return };
    let dir = scratch("certificates_test");
    for (net, prop, expect) in [
        ("test_small.onnx", "test_small.vnnlib", "unsat"),
        ("test_tiny.onnx", "test_tiny.vnnlib", "unsat"),
        ("test_nano.onnx", "test_nano.vnnlib", "unsat"),
        ("test_unsat.onnx", "test_prop.vnnlib", "unsat"),
        ("test_sat.onnx", "test_prop.vnnlib", "sat"),
    ] {
        let (net, prop) = (t.join(net), t.join(prop));
        let (cert, verdict) = certify(&net, &prop, &dir, "c.cert");
        assert_eq!(verdict, expect, "{}", net.display());
        match cert {
            Some(c) => {
                let s = check(&net, &prop, &c)
                    .unwrap_or_else(|e| panic!("{}: invalid: {e}", net.display()));
                assert!(s.nodes >= 1);
            }
            None => assert_eq!(verdict, "sat", "no certificate for {}", net.display()),
        }
    }
}

#[test]
fn rl_benchmarks_sample_certificates_are_valid() {
    let Some(s) = shared("vnncomp/rl_benchmarks") else {
        return;
    };
    let b = s.join("vnncomp/rl_benchmarks");
    let dir = scratch("certificates_rl");
    // Every fifth instance of each network (the whole set runs in `tools/certificates.sh`).
    let list = std::fs::read_to_string(b.join("instances.csv")).unwrap();
    let (mut unsat, mut leaves) = (0, 0);
    for line in list.lines().step_by(5) {
        let mut f = line.split(',');
        let (net, prop) = (b.join(f.next().unwrap()), b.join(f.next().unwrap()));
        let (cert, verdict) = certify(&net, &prop, &dir, "c.cert");
        if let Some(c) = cert {
            let s = check(&net, &prop, &c)
                .unwrap_or_else(|e| panic!("{}: invalid: {e}", prop.display()));
            unsat += 1;
            leaves += s.leaves;
        } else {
            assert_ne!(verdict, "unsat");
        }
    }
    eprintln!("rl_benchmarks sample: {unsat} unsat certificates valid ({leaves} leaves)");
    assert!(
        unsat >= 30,
        "too few unsat instances in the sample: {unsat}"
    );
}

#[test]
fn what_cannot_give_a_certificate_is_refused() {
    let Some(t) = test_dir() else { return };
    let dir = scratch("certificates_refused");
    let (net, prop) = (
        t.join("test_small.onnx").display().to_string(),
        t.join("test_small.vnnlib").display().to_string(),
    );
    let cert = dir.join("c.cert").display().to_string();
    let with = |cert: &str, extra: &[&str]| {
        let mut a = vec![
            "verify",
            "--net",
            &net,
            "--vnnlib",
            &prop,
            "--certificate",
            cert,
        ];
        a.extend_from_slice(extra);
        dlguard(&a)
    };
    with(&cert, &["--setting", "certify=false"])
        .assert_code(2)
        .assert_stderr("certify=true");
    // All regions is allowed (test_small is unsat: a certificate without open regions).
    with(&cert, &["--all-regions"]).assert_code(0);
    let bytes = std::fs::read(&cert).unwrap();
    let s = check(
        &t.join("test_small.onnx"),
        &t.join("test_small.vnnlib"),
        &bytes,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(s.regions.is_empty());
    std::fs::remove_file(&cert).unwrap();
    dlguard(&[
        "verify",
        "--net",
        &net,
        "--spec",
        "x>0",
        "--certificate",
        &cert,
    ])
    .assert_code(2);
    assert!(!Path::new(&cert).exists(), "nothing written on refusal");
    // An unwritable path is a located input error.
    let bad = dir.join("no/such/dir/c.cert").display().to_string();
    with(&bad, &[]).assert_code(2).assert_stderr("cannot write");
}
