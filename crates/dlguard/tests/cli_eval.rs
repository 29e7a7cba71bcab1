//! `dlguard eval FILE.kyx --entry NAME --formula NAME --at ... [--exact|--interval] [--json]`.

mod common;

use common::{scratch, write, Cmd, Run};
use std::sync::OnceLock;

const ARCHIVE: &str = r#"
ArchiveEntry "Thirds"
Definitions
  Real c() = 1/3;
  Bool below(Real x, Real y) <-> x*c() < y & y != 0;
  Bool inv(Real x) <-> 1/x > 0;
End.
ProgramVariables Real x; Real y; End.
Problem below(x, y) End.
End.
"#;

/// The archive, written once for all tests here.
fn archive() -> &'static str {
    static FILE: OnceLock<String> = OnceLock::new();
    FILE.get_or_init(|| write(&scratch("eval"), "thirds.kyx", ARCHIVE))
}

fn eval(extra: &[&str]) -> Run {
    Cmd::new(&["eval", archive(), "--entry", "Thirds"])
        .args(extra)
        .run()
}

fn json_value(out: &Run) -> String {
    out.assert_code(0).json()["value"]
        .as_str()
        .unwrap()
        .to_string()
}

#[test]
fn three_modes_agree_on_a_clear_case() {
    for mode in ["--exact", "--interval"] {
        let out = eval(&["--formula", "below", "--at", "x=1,y=0.34", mode, "--json"]);
        assert_eq!(json_value(&out), "true", "{mode}");
    }
    let out = eval(&["--formula", "below", "--at", "x=1,y=0.34", "--json"]);
    assert_eq!(json_value(&out), "true");
    let out = eval(&[
        "--formula",
        "problem",
        "--at",
        "x=3,y=-1",
        "--exact",
        "--json",
    ]);
    assert_eq!(json_value(&out), "false");
}

#[test]
fn boundary_case_exact_false_and_interval_never_true() {
    // x*c = 1/3 = y exactly: `<` is false. Intervals may be unsure but must not claim true.
    let out = eval(&[
        "--formula",
        "below",
        "--at",
        "x=1,y=1/3",
        "--exact",
        "--json",
    ]);
    assert_eq!(json_value(&out), "false");
    let out = eval(&[
        "--formula",
        "below",
        "--at",
        "x=1,y=1/3",
        "--interval",
        "--json",
    ]);
    assert_ne!(json_value(&out), "true");
}

#[test]
fn errors_exit_2() {
    eval(&["--formula", "inv", "--at", "x=0", "--exact"])
        .assert_code(2)
        .assert_stderr("division by zero");
    eval(&["--formula", "below", "--at", "x=1", "--exact"])
        .assert_code(2)
        .assert_stderr("needs values for y");
    eval(&["--formula", "nope", "--at", "x=1"])
        .assert_code(2)
        .assert_stderr("below");
    eval(&["--formula", "below", "--at", "x=1,y=abc+", "--exact"]).assert_code(2);
}
