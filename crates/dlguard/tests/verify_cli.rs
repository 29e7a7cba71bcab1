//! `dlguard verify --net N --vnnlib P`: verdicts and exit status, the VNN-COMP counterexample
//! format, `--json`, the regions JSONL, and bad input (exit 2), on a network the test exports.

mod common;

use common::{
    dlguard, read_json_lines, repo_file, scratch, spec_args, write, Cmd, Run, IMPROVED_NET,
};
use std::path::Path;

/// `dlguard verify --net NET --vnnlib PROP EXTRA`.
fn verify(net: &str, prop: &str, extra: &[&str]) -> Run {
    Cmd::new(&["verify", "--net", net, "--vnnlib", prop])
        .args(extra)
        .run()
}

/// y0 = relu(x0) - relu(x1) + relu(x0 + x1) / 4 (exported as float32 ONNX); its maximum over
/// the input box is found by `max_y0`, independently of the verifier.
fn tiny_net(dir: &Path) -> (nn::Network, String) {
    let l1 =
        nn::Layer::from_f64(2, 3, vec![1.0, 0.0, 0.0, 1.0, 1.0, 1.0], vec![0.0; 3], true).unwrap();
    let l2 = nn::Layer::from_f64(3, 1, vec![1.0, -1.0, 0.25], vec![0.0], false).unwrap();
    let net = nn::Network::new(vec![l1, l2]).unwrap();
    let p = dir.join("tiny.onnx");
    nn::onnx::save(&net, &p, nn::onnx::ExportPrecision::F32).unwrap();
    (net, p.display().to_string())
}

/// Dense-grid maximum of y0 over [-1, 1]^2 (the function is piecewise linear with breakpoints
/// on the grid's lines, so the grid attains the maximum).
fn max_y0(net: &nn::Network) -> f64 {
    let mut best = f64::NEG_INFINITY;
    for i in 0..=40 {
        for j in 0..=40 {
            let x = [-1.0 + i as f64 / 20.0, -1.0 + j as f64 / 20.0];
            best = best.max(net.forward_f64(&x)[0]);
        }
    }
    best
}

fn property(dir: &Path, name: &str, threshold: f64) -> String {
    let text = format!(
        "; unsafe: y0 >= {threshold}\n(declare-const X_0 Real)\n(declare-const X_1 Real)\n(declare-const Y_0 Real)\n\
         (assert (<= X_0 1.0))\n(assert (>= X_0 -1.0))\n(assert (<= X_1 1.0))\n(assert (>= X_1 -1.0))\n\
         (assert (>= Y_0 {threshold}))\n"
    );
    write(dir, name, &text)
}

#[test]
fn sat_prints_a_counterexample_that_violates_the_property() {
    let dir = scratch("sat");
    let (net, onnx) = tiny_net(&dir);
    let threshold = max_y0(&net) - 0.1;
    let prop = property(&dir, "sat.vnnlib", threshold);
    let out = verify(&onnx, &prop, &["--quiet"]);
    let mut lines = out.assert_code(1).stdout.lines();
    assert_eq!(lines.next(), Some("sat"));
    // ((X_0 v)\n (X_1 v)\n (Y_0 v)): parse the values back and re-evaluate the network.
    let rest: String = lines.collect::<Vec<_>>().join(" ");
    let values: Vec<(String, f64)> = rest
        .trim()
        .trim_start_matches('(')
        .trim_end_matches(')')
        .split(')')
        .filter_map(|p| {
            let p = p.trim().trim_start_matches('(');
            let (k, v) = p.split_once(' ')?;
            Some((k.to_string(), v.trim().parse().ok()?))
        })
        .collect();
    let names: Vec<&str> = values.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(names, ["X_0", "X_1", "Y_0"], "{rest}");
    let x = [values[0].1, values[1].1];
    assert!(x.iter().all(|v| (-1.0..=1.0).contains(v)));
    let y = net.forward_f64(&x)[0];
    assert!(y >= threshold - 1e-9, "y0({x:?}) = {y} < {threshold}");
    assert!((y - values[2].1).abs() < 1e-6);
}

#[test]
fn unsat_and_json_fields() {
    let dir = scratch("unsat");
    let (net, onnx) = tiny_net(&dir);
    let prop = property(&dir, "unsat.vnnlib", max_y0(&net) + 0.1);
    let v = verify(&onnx, &prop, &["--json"]).assert_code(0).json();
    assert_eq!(v["verdict"], "unsat");
    assert!(v["counterexample"].is_null());
    assert!(v["time_s"].as_f64().unwrap() >= 0.0);
    assert!(v["branches"].as_u64().is_some() && v["lps"].as_u64().is_some());
    // Every LP backend gives the same verdict.
    for lp in ["microlp", "good-lp", "dense"] {
        let v = verify(&onnx, &prop, &["--json", "--lp", lp]).json();
        assert_eq!(v["verdict"], "unsat", "--lp {lp}");
    }
}

#[test]
fn all_regions_jsonl_is_consistent() {
    let dir = scratch("regions");
    let (net, onnx) = tiny_net(&dir);
    let prop = property(&dir, "regions.vnnlib", 0.5);
    let regions = dir.join("regions.jsonl").display().to_string();
    verify(
        &onnx,
        &prop,
        &["--all-regions", "--regions", &regions, "--json"],
    )
    .assert_code(1);
    let rows = read_json_lines(&regions);
    assert!(!rows.is_empty());
    for r in &rows {
        for key in [
            "A",
            "b",
            "M",
            "c",
            "witness_input",
            "witness_input_exact",
            "witness_output",
            "disjunct",
            "status",
            "pattern",
        ] {
            assert!(!r[key].is_null(), "region without {key}: {r}");
        }
        let w: Vec<f64> = serde_json::from_value(r["witness_input"].clone()).unwrap();
        let a: Vec<Vec<f64>> = serde_json::from_value(r["A"].clone()).unwrap();
        let b: Vec<f64> = serde_json::from_value(r["b"].clone()).unwrap();
        for (row, bi) in a.iter().zip(&b) {
            let lhs: f64 = row.iter().zip(&w).map(|(p, q)| p * q).sum();
            assert!(lhs <= bi + 1e-6, "witness outside its region: {r}");
        }
        let m: Vec<Vec<f64>> = serde_json::from_value(r["M"].clone()).unwrap();
        let c: Vec<f64> = serde_json::from_value(r["c"].clone()).unwrap();
        let y = net.forward_f64(&w);
        let affine: f64 = m[0].iter().zip(&w).map(|(p, q)| p * q).sum::<f64>() + c[0];
        assert!(
            (affine - y[0]).abs() < 1e-6,
            "M x + c != network at the witness"
        );
        if r["status"] == "certain" {
            assert!(y[0] >= 0.5 - 1e-9);
        }
    }
    // Sampled unsafe points all lie in some reported region.
    for i in 0..=20 {
        for j in 0..=20 {
            let x = [-1.0 + i as f64 / 10.0, -1.0 + j as f64 / 10.0];
            if net.forward_f64(&x)[0] < 0.5 + 1e-6 {
                continue;
            }
            let inside = rows.iter().any(|r| {
                let a: Vec<Vec<f64>> = serde_json::from_value(r["A"].clone()).unwrap();
                let b: Vec<f64> = serde_json::from_value(r["b"].clone()).unwrap();
                a.iter().zip(&b).all(|(row, bi)| {
                    row.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() <= bi + 1e-6
                })
            });
            assert!(inside, "unsafe point {x:?} in no region");
        }
    }
}

#[test]
fn bad_input_exits_2_with_location() {
    let dir = scratch("bad");
    let (_, onnx) = tiny_net(&dir);
    let bad = write(
        &dir,
        "bad.vnnlib",
        "(declare-const X_0 Real)\n(assert (<= X_0 1.0)\n",
    );
    verify(&onnx, &bad, &[])
        .assert_code(2)
        .assert_stderr("bad.vnnlib");
    let garbage = write(&dir, "garbage.onnx", "not a protobuf");
    let prop = property(&dir, "p.vnnlib", 0.5);
    verify(&garbage, &prop, &[]).assert_code(2);
    verify(&onnx, &prop, &["--timeout", "-1"]).assert_code(2);
}

/// A graph ending in ArgMax outputs an action index: its scores are verified only on request,
/// and the report says so.
#[test]
fn argmax_graphs_need_scores_and_say_so() {
    let dir = scratch("argmax");
    let net = repo_file("crates/nn/tests/data/sb3_argmax.onnx");
    let mut text = String::new();
    for i in 0..6 {
        text.push_str(&format!("(declare-const X_{i} Real)\n"));
    }
    for j in 0..3 {
        text.push_str(&format!("(declare-const Y_{j} Real)\n"));
    }
    for i in 0..6 {
        text.push_str(&format!(
            "(assert (<= X_{i} 1.0))\n(assert (>= X_{i} -1.0))\n"
        ));
    }
    text.push_str("(assert (>= Y_0 1000000.0))\n");
    let prop = write(&dir, "scores.vnnlib", &text);
    verify(&net, &prop, &[])
        .assert_code(2)
        .assert_stderr("ArgMax")
        .assert_stderr("--scores");
    let v = verify(&net, &prop, &["--scores", "--json"])
        .assert_code(0)
        .json();
    assert_eq!(v["verdict"], "unsat");
    assert_eq!(v["network_output"], "scores");
    assert_eq!(v["certified"], true);
}

/// The property's variables are the network's, exactly, in both directions.
#[test]
fn dimension_mismatches_are_refused() {
    let dir = scratch("dims");
    let (_, onnx) = tiny_net(&dir);
    let box2 = "(assert (<= X_0 1.0))\n(assert (>= X_0 -1.0))\n(assert (<= X_1 1.0))\n(assert (>= X_1 -1.0))\n";
    let cases = [
        (
            "(declare-const X_0 Real)\n(declare-const Y_0 Real)\n(assert (<= X_0 1.0))\n(assert (>= X_0 -1.0))\n(assert (>= Y_0 5.0))\n".to_string(),
            "the specification has 1 inputs (X_0 .. X_0) but the network has 2",
        ),
        (
            format!("(declare-const X_0 Real)\n(declare-const X_1 Real)\n(declare-const Y_0 Real)\n(declare-const Y_1 Real)\n{box2}(assert (>= Y_1 5.0))\n"),
            "the specification has 2 outputs (Y_0 .. Y_1) but the network has 1",
        ),
    ];
    for (i, (text, expect)) in cases.iter().enumerate() {
        let prop = write(&dir, &format!("d{i}.vnnlib"), text);
        verify(&onnx, &prop, &[])
            .assert_code(2)
            .assert_stderr(expect);
    }
}

/// An unsafe set that is empty before the network is looked at is reported as vacuous (exit 3),
/// not as `unsat`.
#[test]
fn vacuous_properties_are_not_unsat() {
    let dir = scratch("vacuous");
    let (_, onnx) = tiny_net(&dir);
    let text = "(declare-const X_0 Real)\n(declare-const X_1 Real)\n(declare-const Y_0 Real)\n\
                (assert (>= X_0 1.0))\n(assert (<= X_0 0.0))\n(assert (<= X_1 1.0))\n(assert (>= X_1 -1.0))\n\
                (assert (>= Y_0 -100.0))\n";
    let prop = write(&dir, "empty-box.vnnlib", text);
    let v = verify(&onnx, &prop, &["--json"]).assert_code(3).json();
    assert_eq!(v["verdict"], "vacuous", "{v}");
    assert!(v["reason"].as_str().unwrap().contains("empty"), "{v}");
    // A box that is empty in one disjunct only: the other disjunct is still searched.
    let text = "(declare-const X_0 Real)\n(declare-const X_1 Real)\n(declare-const Y_0 Real)\n\
                (assert (or (and (>= X_0 1.0) (<= X_0 0.0) (<= X_1 1.0) (>= X_1 -1.0))\n\
                            (and (>= X_0 -1.0) (<= X_0 1.0) (<= X_1 1.0) (>= X_1 -1.0))))\n\
                (assert (>= Y_0 -100.0))\n";
    let prop = write(&dir, "half.vnnlib", text);
    verify(&onnx, &prop, &[]).assert_code(1);
}

/// `tolerance=0` keeps the answers (the interval decisions have a rounding floor), and an
/// uncertified run says so and does not exit 0.
#[test]
fn settings_cannot_remove_the_soundness_margin() {
    let dir = scratch("settings");
    let (net, onnx) = tiny_net(&dir);
    let top = max_y0(&net);
    let unsat = property(&dir, "unsat.vnnlib", top + 0.05);
    let sat = property(&dir, "sat.vnnlib", top - 0.05);
    let with_setting = |prop: &str, setting: &str, extra: &[&str]| {
        Cmd::new(&[
            "verify",
            "--net",
            &onnx,
            "--vnnlib",
            prop,
            "--setting",
            setting,
        ])
        .args(extra)
        .run()
    };
    for (prop, code) in [(&unsat, 0), (&sat, 1)] {
        with_setting(prop, "tolerance=0", &[]).assert_code(code);
    }
    let out = with_setting(&unsat, "certify=false", &[]);
    assert!(out.assert_code(3).stdout.starts_with("unsat (uncertified)"));
    let v = with_setting(&unsat, "certify=false", &["--json"]).json();
    assert_eq!(v["certified"], false, "{v}");
}

/// The polynomial path: a contradictory precondition or a postcondition that always holds is
/// vacuous (exit 3), and a fixed network variable is refused (exit 2).
#[test]
fn polynomial_front_door() {
    let dir = scratch("poly");
    let (_, onnx) = tiny_net(&dir);
    let mapping = write(
        &dir,
        "mapping",
        "\"x0\" => (Input, 1),\n\"x1\" => (Input, 2),\n\"y0\" => (Output, 1)\n",
    );
    let fixed = write(&dir, "fixed", "\"c\" => 1\n");
    let in_box = "-1 <= x0 & x0 <= 1 & -1 <= x1 & x1 <= 1";
    let run = |formula: &str, fixed: &str, extra: &[&str]| {
        Cmd::new(&["verify", "--net", &onnx])
            .args(spec_args(formula, fixed, &mapping))
            .arg("--quiet")
            .args(extra)
            .run()
    };
    for (i, formula) in [
        "1 <= x0 & x0 <= 0 & -1 <= x1 & x1 <= 1 -> y0 <= c".to_string(),
        format!("{in_box} -> 0 <= c"),
    ]
    .iter()
    .enumerate()
    {
        let f = write(&dir, &format!("f{i}"), formula);
        let v = run(&f, &fixed, &["--json"]).assert_code(3).json();
        assert_eq!(v["verdict"], "vacuous", "{formula}: {v}");
    }
    // A real property on the same files is decided as before.
    let f = write(&dir, "real", &format!("{in_box} -> y0 <= 100"));
    run(&f, &fixed, &[]).assert_code(0);
    // Fixing the output.
    let bad = write(&dir, "bad-fixed", "\"c\" => 1,\n\"y0\" => 10000\n");
    run(&f, &bad, &[])
        .assert_code(2)
        .assert_stderr("`y0` is a network output");
}

#[test]
fn empty_shield_speed_interval_is_refused() {
    dlguard(&[
        "evaluate",
        "--net",
        IMPROVED_NET,
        "--episodes",
        "1",
        "--invariant-speeds",
        "40",
        "0",
    ])
    .assert_code(2)
    .assert_stderr("lo <= hi");
}
