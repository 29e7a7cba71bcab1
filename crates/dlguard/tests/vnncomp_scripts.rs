//! The VNN-COMP scripts (`vnncomp/prepare_instance.sh`, `vnncomp/run_instance.sh`) on the
//! competition's own test instances: the result file's verdicts, and a `sat` witness that lies in
//! the property's input box with outputs equal to the network's (checked here independently, by
//! the f64 forward pass).

mod common;

use common::{repo, scratch, shared};
use std::path::Path;
use std::process::Command;

fn o_sat(t: &Path) -> String {
    t.join("test_sat.onnx").display().to_string()
}

fn script(name: &str, args: &[&str]) -> i32 {
    Command::new("bash")
        .arg(repo().join("vnncomp").join(name))
        .args(args)
        .env("DLGUARD", env!("CARGO_BIN_EXE_dlguard"))
        .status()
        .unwrap()
        .code()
        .unwrap_or(-1)
}

/// Runs one instance through both scripts; the result file's text.
fn run_instance(onnx: &Path, vnnlib: &Path, dir: &Path, timeout: &str) -> String {
    let (o, v) = (onnx.display().to_string(), vnnlib.display().to_string());
    assert_eq!(script("prepare_instance.sh", &["v1", "test", &o, &v]), 0);
    let res = dir.join("result.txt").display().to_string();
    let code = script("run_instance.sh", &["v1", "test", &o, &v, &res, timeout]);
    assert_eq!(code, 0, "run_instance.sh exits 0 whatever the verdict");
    std::fs::read_to_string(&res).unwrap()
}

/// `((X_0 v)\n (X_1 v)\n ... (Y_0 v))` as (name, value) pairs.
fn witness(text: &str) -> Vec<(String, f64)> {
    let body = text.strip_prefix("sat\n").expect("sat first");
    let body = body
        .trim()
        .strip_prefix('(')
        .unwrap()
        .strip_suffix(')')
        .unwrap();
    body.lines()
        .map(|l| {
            let l = l.trim().trim_start_matches('(').trim_end_matches(')');
            let (n, v) = l.split_once(' ').unwrap();
            (n.to_string(), v.parse().unwrap())
        })
        .collect()
}

#[test]
fn the_competition_scripts_answer_in_its_format() {
    let Some(shared) = shared("vnncomp/test") else {
        return;
    };
    let t = shared.join("vnncomp/test");
    let dir = scratch("vnncomp_scripts");
    // test_sat has a counterexample; test_unsat and test_small have none.
    let sat = run_instance(
        &t.join("test_sat.onnx"),
        &t.join("test_prop.vnnlib"),
        &dir,
        "60",
    );
    let w = witness(&sat);
    let xs: Vec<f64> = w
        .iter()
        .filter(|(n, _)| n.starts_with("X_"))
        .map(|p| p.1)
        .collect();
    let ys: Vec<f64> = w
        .iter()
        .filter(|(n, _)| n.starts_with("Y_"))
        .map(|p| p.1)
        .collect();
    let net = nn::onnx::load(&t.join("test_sat.onnx")).unwrap();
    assert_eq!(
        (xs.len(), ys.len()),
        (net.input_dim(), net.output_dim()),
        "{sat}"
    );
    for (i, (n, _)) in w.iter().enumerate() {
        let expect = if i < xs.len() {
            format!("X_{i}")
        } else {
            format!("Y_{}", i - xs.len())
        };
        assert_eq!(n, &expect, "{sat}");
    }
    // Independently: the written inputs, read exactly, with the network's exact outputs there,
    // satisfy the property's unsafe set, and the written outputs are those outputs rounded.
    let src = std::fs::read_to_string(t.join("test_prop.vnnlib")).unwrap();
    let spec = nnv::vnnlib::parse("test_prop.vnnlib", &src).unwrap();
    let x: Vec<nn::Rational> = xs.iter().map(|v| nn::to_rational(*v).unwrap()).collect();
    let y = net.forward_exact(&x);
    assert!(
        spec.unsafe_set.eval(&x, &y),
        "the written witness is not a counterexample"
    );
    for (k, (a, b)) in y.iter().zip(&ys).enumerate() {
        let a = nnv::region::to_f64(a);
        assert!(
            (a - b).abs() <= 1e-12 * (1.0 + a.abs()),
            "Y_{k}: exact {a}, written {b}"
        );
    }
    for (onnx, prop) in [
        ("test_unsat.onnx", "test_prop.vnnlib"),
        ("test_small.onnx", "test_small.vnnlib"),
    ] {
        assert_eq!(
            run_instance(&t.join(onnx), &t.join(prop), &dir, "60"),
            "unsat\n",
            "{onnx}"
        );
    }
    // A damaged network is `error`, not a verdict.
    let bad = dir.join("bad.onnx");
    std::fs::write(&bad, b"not an onnx file").unwrap();
    assert_eq!(
        run_instance(&bad, &t.join("test_prop.vnnlib"), &dir, "60"),
        "error\n"
    );
    // The result file is for VNN-LIB properties only: with a polynomial property the flag is
    // refused (exit 2), never silently ignored.
    let r = common::dlguard(&[
        "verify",
        "--net",
        &o_sat(&t),
        "--spec",
        "f",
        "--fixed",
        "x",
        "--mapping",
        "m",
        "--vnncomp-result",
        &dir.join("poly.txt").display().to_string(),
    ]);
    r.assert_code(2).assert_stderr("--vnncomp-result");
    // An unwritable result file is a located error too.
    let r = common::dlguard(&[
        "verify",
        "--net",
        &o_sat(&t),
        "--vnnlib",
        &t.join("test_prop.vnnlib").display().to_string(),
        "--quiet",
        "--vnncomp-result",
        "/nonexistent-dir/r.txt",
    ]);
    r.assert_code(2)
        .assert_stderr("cannot write /nonexistent-dir/r.txt");
    // Wrong script version or arity: refused.
    let o = o_sat(&t);
    assert_ne!(script("prepare_instance.sh", &["v2", "test", &o, &o]), 0);
    assert_ne!(script("run_instance.sh", &["v1", "test", &o]), 0);
}
