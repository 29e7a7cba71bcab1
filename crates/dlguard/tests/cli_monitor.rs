//! `dlguard monitor` end to end: synthesis from the bundled model, the paper's Lemma against the
//! artifact's simplified property (when ../shared is present), refutation of a wrong property,
//! and exit status 2 on bad input.

mod common;

use common::{abz25, dlguard, monitor_nn, scratch, spec_export, write, Cmd, ABZ25, NN_RENAME};
use std::process::Command;

/// `dlguard monitor` on the model's NN controller step, its outputs renamed.
fn nn() -> Cmd {
    monitor_nn(ABZ25).args(["--rename", NN_RENAME])
}

#[test]
fn synthesises_the_nn_monitor_as_json() {
    let v = nn().arg("--json").run().assert_code(0).json();
    assert_eq!(
        v["monitored"],
        serde_json::json!(["af", "t0", "y1", "y2", "y3"])
    );
    let mon = v["monitor"].as_str().unwrap();
    assert!(mon.contains("x1post") && mon.contains("afpost") && !mon.contains("exists"));
}

#[test]
fn proves_the_papers_simplification_lemma() {
    let Some(abz) = abz25("spec/versaille-property.txt") else {
        return;
    };
    nn().args(["--check-against", &abz.file("spec/versaille-property.txt")])
        .run()
        .assert_code(0)
        .assert_stderr("proved");
}

#[test]
fn refutes_a_too_permissive_property_with_a_counterexample() {
    // Idle is always allowed: wrong, idling can be unsafe close behind a braking car.
    let f = write(
        &scratch("too_permissive"),
        "loose.txt",
        "Bmin > 0 & Bmax >= Bmin & Amax >= Amin & Amin > 0 & T > 0 & L > 0 & V > 0 & vf >= 0 & vl >= 0 & vf <= V & vl <= V & xf + L <= xl & xf + vf^2/(2*Bmin) + L < xl + vl^2/(2*Bmax) -> x1post >= x2post & x1post >= x3post | x2post > x1post & x2post >= x3post",
    );
    nn().args(["--check-against", &f])
        .run()
        .assert_code(1)
        .assert_stderr("counterexample");
}

#[test]
fn bad_input_exits_2() {
    dlguard(&["monitor", ABZ25, "--entry", "nope"])
        .assert_code(2)
        .assert_stderr("no entry");
    dlguard(&["monitor", "does-not-exist.kyx", "--entry", "x"]).assert_code(2);
}

#[test]
fn emitted_rust_compiles_and_agrees_with_exact_evaluation() {
    let run = nn().args(["--emit", "rust"]).run();
    let src = &run.assert_code(0).stdout;
    let dir = scratch("emitted_rust");
    // A driver: brake is allowed whenever the ego car is behind (x1 maximal); accelerating right
    // behind a slow car is not.
    let driver = format!(
        "{src}\nfn main() {{\n  let mut i = Inputs::default();\n  i.Amax = 5.0; i.Amin = 5.0; i.Bmax = 5.0; i.Bmin = 5.0; i.T = 1.0; i.L = 5.0; i.V = 40.0;\n  i.xf = 0.0; i.vf = 20.0; i.xl = 30.0; i.vl = 5.0; i.t = 3.0; i.t0post = 3.0;\n  i.x1post = 1.0; i.x2post = 0.0; i.x3post = 0.0; i.afpost = -5.0;\n  let brake = check(&i);\n  i.x1post = 0.0; i.x3post = 1.0; i.afpost = 5.0;\n  let accel = check(&i);\n  println!(\"{{brake}} {{accel}}\");\n}}\n"
    );
    let path = write(&dir, "m.rs", &driver);
    let exe = dir.join("m");
    let st = Command::new("rustc")
        .args(["--edition", "2021", "-O", "-o"])
        .arg(&exe)
        .arg(&path)
        .status()
        .expect("rustc");
    assert!(st.success(), "generated monitor does not compile");
    let out = Command::new(&exe).output().unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "true false");
}

/// Contradictory input bounds would make every exported property vacuous: refused.
#[test]
fn contradictory_input_bounds_are_refused() {
    let dir = scratch("contradictory_bounds");
    let bounds = write(&dir, "bounds.txt", "0 <= xf & xf <= -1");
    spec_export(ABZ25, &bounds)
        .run()
        .assert_code(2)
        .assert_stderr("contradictory");
    let _ = std::fs::remove_dir_all(dir);
}
