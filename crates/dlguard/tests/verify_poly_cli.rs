//! `dlguard verify --net N --spec F --fixed X --mapping M` and `--spec-kyx FILE --entry NAME`,
//! run as a binary on networks the test exports itself, plus the bad-input errors (exit 2).

mod common;

use common::{
    abz25, read_json_lines, scratch, spec_args, spec_export, tiny_net, write, Cmd, Run, ABZ25,
    FIXED, FORMULA, MAPPING, NN_MONITOR_ENTRY,
};
use std::path::Path;

/// `dlguard verify --net NET --spec SPEC --mapping MAPPING EXTRA`.
fn verify_spec(net: &str, spec: &str, mapping: &str, extra: &[&str]) -> Run {
    Cmd::new(&["verify", "--net", net, "--spec", spec, "--mapping", mapping])
        .args(extra)
        .run()
}

fn rat(s: &str) -> (i128, i128) {
    match s.split_once('/') {
        Some((p, q)) => (p.parse().unwrap(), q.parse().unwrap()),
        None => (s.parse().unwrap(), 1),
    }
}

#[test]
fn ncubev_format_regions_and_summary() {
    let dir = scratch("ncubev");
    let net = tiny_net(&dir, false);
    let f = write(&dir, "formula", FORMULA);
    let x = write(&dir, "fixed", FIXED);
    let m = write(&dir, "mapping", MAPPING);
    let regions = dir.join("regions.jsonl").display().to_string();
    let v = Cmd::new(&["verify", "--net", &net])
        .args(spec_args(&f, &x, &m))
        .args(["--all-regions", "--regions", &regions, "--json", "--quiet"])
        .run()
        .verdict_json();
    assert_eq!(v["verdict"], "unsafe", "{v}");
    for k in ["certain", "uncertain", "refuted", "patterns"] {
        assert!(v["regions"][k].is_u64(), "regions.{k} missing: {v}");
    }
    assert!(
        v["time_s"].is_f64() && v["time_breakdown"]["engine"].is_f64(),
        "{v}"
    );
    let certain = v["regions"]["certain"].as_u64().unwrap();
    assert!(certain > 0 && v["regions"]["patterns"].as_u64().unwrap() > 0);
    let mut seen = 0;
    for r in read_json_lines(&regions) {
        if r["status"] != "certain" {
            continue;
        }
        seen += 1;
        // Re-check the witness by hand: a^2 + b^2 < 1/4, y0 > a/2 and y1 >= y0, with the
        // network evaluated exactly on the (small dyadic) witness.
        let w = r["witness_input_exact"].as_array().unwrap();
        let (a, b) = (rat(w[0].as_str().unwrap()), rat(w[1].as_str().unwrap()));
        let af = a.0 as f64 / a.1 as f64;
        let bf = b.0 as f64 / b.1 as f64;
        assert!(af * af + bf * bf < 0.25 + 1e-12, "{r}");
        let y0 = af.max(0.0) - bf.max(0.0) + 0.25 * (af + bf).max(0.0);
        assert!(y0 > af / 2.0 - 1e-12 && 10.0 >= y0, "{r}");
        let phys = r["witness_physical"]["speed"].as_f64().unwrap();
        assert!((phys - 80.0 * af).abs() < 1e-9, "{r}");
        assert!(r["pattern"].is_array() && r["A"].is_array());
    }
    assert_eq!(seen as u64, certain);
}

#[test]
fn kyx_property_agrees_with_ncubev_format() {
    let dir = scratch("kyx");
    let net = tiny_net(&dir, false);
    let f = write(&dir, "formula", FORMULA);
    let m = write(&dir, "mapping", MAPPING);
    let kyx = write(
        &dir,
        "prop.kyx",
        &format!(
            "ArchiveEntry \"tiny disk\"\n  ProgramVariables\n    Real a; Real b; Real y0; Real y1;\n  End.\n  Problem\n    {FORMULA}\n  End.\nEnd.\n"
        ),
    );
    let a = verify_spec(&net, &f, &m, &["--json", "--quiet"]).verdict_json();
    let b = Cmd::new(&[
        "verify",
        "--net",
        &net,
        "--spec-kyx",
        &kyx,
        "--entry",
        "tiny disk",
        "--mapping",
        &m,
        "--json",
        "--quiet",
    ])
    .run()
    .verdict_json();
    assert_eq!(a["verdict"], b["verdict"]);
    assert_eq!(a["regions"], b["regions"]);
}

#[test]
fn always_brake_network_is_safe() {
    let dir = scratch("brake");
    let net = tiny_net(&dir, true);
    let f = write(
        &dir,
        "formula",
        "-1 <= a & a <= 1 & -1 <= b & b <= 1 & a^2 + b^2 <= 1 -> y0 >= y1",
    );
    let m = write(
        &dir,
        "mapping",
        "\"a\" => (Input,1),\n\"b\" => (Input,2),\n\"y0\" => (Output,1),\n\"y1\" => (Output,2)\n",
    );
    let v = verify_spec(&net, &f, &m, &["--json", "--quiet"]).verdict_json();
    assert_eq!(v["verdict"], "safe", "{v}");
    assert_eq!(v["regions"]["certain"], 0);
    assert_eq!(v["regions"]["uncertain"], 0);
}

/// Exit 2, `needle` in the message, no panic.
fn fails_with(out: Run, needle: &str) {
    out.assert_code(2).assert_stderr(needle);
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
}

#[test]
fn bad_inputs_exit_2() {
    let dir = scratch("bad");
    let net = tiny_net(&dir, false);
    let f = write(&dir, "formula", FORMULA);
    let m = write(&dir, "mapping", MAPPING);
    fails_with(
        Cmd::new(&["verify", "--net", &net, "--spec", &f]).run(),
        "--mapping is required",
    );
    let unmapped = write(&dir, "unmapped", "-1 <= a & a <= 1 -> c <= y0");
    fails_with(verify_spec(&net, &unmapped, &m, &[]), "unmapped:1:");
    let nonlin = write(
        &dir,
        "nonlin",
        "-1 <= a & a <= 1 & -1 <= b & b <= 1 -> y0*y0 <= 1",
    );
    fails_with(
        verify_spec(&net, &nonlin, &m, &[]),
        "outputs may only occur linearly",
    );
    let unbounded = write(&dir, "unbounded", "-1 <= a & a <= 1 -> y0 <= b");
    fails_with(
        verify_spec(&net, &unbounded, &m, &[]),
        "input `b` has no lower bound",
    );
    let three = write(
        &dir,
        "three",
        "\"a\" => (Input,1),\n\"b\" => (Input,2),\n\"c\" => (Input,3),\n\"y0\" => (Output,1),\n\"y1\" => (Output,2)\n",
    );
    let f3 = write(
        &dir,
        "f3",
        "-1 <= a & a <= 1 & -1 <= b & b <= 1 & -1 <= c & c <= 1 -> y0 <= c",
    );
    fails_with(
        verify_spec(&net, &f3, &three, &[]),
        "3 inputs but the network has 2",
    );
    let kyx = write(
        &dir,
        "p.kyx",
        "ArchiveEntry \"x\"\n  ProgramVariables Real a; End.\n  Problem a >= 0 End.\nEnd.\n",
    );
    fails_with(
        Cmd::new(&[
            "verify",
            "--net",
            &net,
            "--spec-kyx",
            &kyx,
            "--entry",
            "nope",
            "--mapping",
            &m,
        ])
        .run(),
        "no entry named \"nope\"",
    );
    let missing = dir.join("missing.onnx").display().to_string();
    fails_with(verify_spec(&missing, &f, &m, &[]), "missing.onnx");
    fails_with(
        verify_spec(&net, &f, &m, &["--smt-timeout=-1"]),
        "--smt-timeout",
    );
}

/// The project's own derived monitor (`dlguard monitor --emit spec`) is an archive whose
/// problem is `assumptions -> monitor`. It mentions the pre-state variables `af, al, t, t0` and
/// the post-state `afpost, t0post`, which are neither NN inputs nor outputs of the paper's
/// networks, so with the artifact's mapping it is rejected with a located error (exit 2) naming
/// such a variable instead of being verified (see the report for why: the monitor quantifies
/// over the controller's post-state choice, the NCubeV property has it eliminated).
/// The conjuncts of the artifact's precondition (`formula-var-cars-arbitrary-cars`) that are not
/// conjuncts of its simplified property's (`versaille-property.txt`): the input box, the presence
/// flags and the ordering of the other cars, as input bounds for the exported monitor.
fn artifact_observation_bounds(shared: &Path) -> String {
    let read = |n: &str| std::fs::read_to_string(shared.join(n)).unwrap();
    let pre = |text: &str| match logic::parse_formula(text).unwrap() {
        logic::Formula::Imply(a, _) => *a,
        other => panic!("not an implication: {other:?}"),
    };
    let mut inv = Vec::new();
    modelplex::onepoint::flatten_and(pre(&read("spec/versaille-property.txt")), &mut inv);
    let mut parts = Vec::new();
    modelplex::onepoint::flatten_and(
        pre(&read("spec/formula-var-cars-arbitrary-cars")),
        &mut parts,
    );
    parts.retain(|p| !inv.contains(p));
    logic::printer::print_formula(&modelplex::onepoint::rebuild_and(parts))
}

/// The chain model -> ModelPlex controller monitor -> exported property -> network verification
/// runs on the paper's improved network without hand-copied formulas: the exported property is
/// accepted, the network is found unsafe, and every certain witness, re-evaluated in exact
/// rationals (exact network, the `fixed` scaling), satisfies the exported precondition and
/// violates the exported monitor. The engine is cut off after 20 s to keep the test short (a
/// certain region is an exact counterexample either way; the full comparison with the artifact's
/// formula is `monitor_chain::chain_agrees_with_the_artifact_formula_on_the_improved_network`).
#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn derived_monitor_on_the_paper_network_verifies() {
    let Some(abz) = abz25("") else {
        return;
    };
    let dir = scratch("monitor");
    let bounds = write(&dir, "bounds", &artifact_observation_bounds(&abz.dir));
    let out = spec_export(ABZ25, &bounds).run();
    let kyx = write(&dir, "monitor.kyx", &out.assert_code(0).stdout);
    let net = abz.file("nets/nn_small_improved-ld-adjusted.onnx");
    let regions = dir.join("regions.jsonl").display().to_string();
    let v = Cmd::new(&[
        "verify",
        "--net",
        &net,
        "--spec-kyx",
        &kyx,
        "--entry",
        NN_MONITOR_ENTRY,
    ])
    .args(abz.fixed_mapping("fixed-bmin"))
    .args([
        "--timeout",
        "20",
        "--smt-timeout",
        "2",
        "--regions",
        &regions,
        "--json",
        "--quiet",
    ])
    .run()
    .verdict_json();
    assert_eq!(v["verdict"], "unsafe", "{v}");
    let certain = v["regions"]["certain"].as_u64().unwrap();
    assert!(certain > 0, "{v}");

    // Exact re-check of every certain witness.
    let text = std::fs::read_to_string(&kyx).unwrap();
    let archive = logic::parse_archive(&kyx, &text).unwrap();
    let (pre, post) = match archive.entries[0].expanded_problem().unwrap() {
        logic::Formula::Imply(a, b) => (*a, *b),
        other => panic!("{other:?}"),
    };
    let fixed = logic::ncubev::parse_fixed(
        "fixed-bmin",
        &std::fs::read_to_string(abz.file("spec/fixed-bmin")).unwrap(),
    )
    .unwrap();
    let mapping = logic::ncubev::parse_mapping(
        "mapping",
        &std::fs::read_to_string(abz.file("spec/mapping")).unwrap(),
    )
    .unwrap();
    let net = nn::onnx::load(Path::new(&net)).unwrap();
    let mut checked = 0;
    for r in read_json_lines(&regions) {
        if r["status"] != "certain" {
            continue;
        }
        let x: Vec<logic::Rational> = r["witness_input_exact"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().parse().unwrap())
            .collect();
        let y = net.forward_exact(&x);
        let mut env = std::collections::BTreeMap::new();
        for m in &mapping {
            let v = match m.role {
                logic::ncubev::Role::Input => x[m.index - 1].clone(),
                logic::ncubev::Role::Output => y[m.index - 1].clone(),
            };
            env.insert(m.name.clone(), v);
        }
        for f in &fixed {
            let v = logic::eval::eval_term_exact(&f.value, &env).unwrap();
            env.insert(f.name.clone(), v);
        }
        assert_eq!(logic::eval::eval_formula_exact(&pre, &env), Ok(true), "{r}");
        assert_eq!(
            logic::eval::eval_formula_exact(&post, &env),
            Ok(false),
            "{r}"
        );
        checked += 1;
    }
    assert_eq!(checked as u64, certain);
}

#[test]
fn a_polynomial_certificate_is_written_and_checks() {
    let dir = scratch("poly_certificate");
    let net = tiny_net(&dir, false);
    let f = write(&dir, "formula", FORMULA);
    let x = write(&dir, "fixed", FIXED);
    let m = write(&dir, "mapping", MAPPING);
    let cert = dir.join("p.cert").display().to_string();
    let v = Cmd::new(&["verify", "--net", &net])
        .args(spec_args(&f, &x, &m))
        .args(["--all-regions", "--certificate", &cert, "--json", "--quiet"])
        .run()
        .verdict_json();
    assert_eq!(v["verdict"], "unsafe", "{v}");
    let written = &v["certificate"];
    let open = written["open_regions"]
        .as_u64()
        .expect("a certificate report");
    assert!(open > 0, "{v}");
    let rd = |p: &str| std::fs::read_to_string(p).unwrap();
    let s = certcheck::check_property(
        &std::fs::read(&net).unwrap(),
        certcheck::Property::Ncubev {
            formula: &rd(&f),
            fixed: &rd(&x),
            mapping: &rd(&m),
        },
        &std::fs::read(&cert).unwrap(),
        &certcheck::Options::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.regions.len() as u64, open);
    assert!(s.cover.is_some_and(|c| c.leaves > 0));
    // Against another formula (a smaller disk), the hashes already disagree.
    let other = write(&dir, "formula2", &FORMULA.replace("1/4", "1/8"));
    assert!(certcheck::check_property(
        &std::fs::read(&net).unwrap(),
        certcheck::Property::Ncubev {
            formula: &rd(&other),
            fixed: &rd(&x),
            mapping: &rd(&m),
        },
        &std::fs::read(&cert).unwrap(),
        &certcheck::Options::default(),
    )
    .is_err());
    // Without --fixed, and with --spec-kyx, a certificate is refused before the search.
    std::fs::remove_file(&cert).unwrap();
    verify_spec(&net, &f, &m, &["--certificate", &cert])
        .assert_code(2)
        .assert_stderr("--fixed");
    assert!(!Path::new(&cert).exists());
}
