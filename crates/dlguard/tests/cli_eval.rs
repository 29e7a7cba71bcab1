//! `dlguard eval FILE.kyx --entry NAME --formula NAME --at ... [--exact|--interval] [--json]`.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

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

/// Writes the archive to a file of its own (tests run in parallel).
fn archive() -> String {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!("dlguard-cli-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let p: PathBuf = dir.join(format!("thirds-{n}.kyx"));
    std::fs::write(&p, ARCHIVE).unwrap();
    p.display().to_string()
}

fn eval(extra: &[&str]) -> Output {
    let file = archive();
    let mut args = vec!["eval", file.as_str(), "--entry", "Thirds"];
    args.extend_from_slice(extra);
    Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .args(&args)
        .output()
        .expect("run dlguard")
}

fn json_value(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    v["value"].as_str().unwrap().to_string()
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
    let out = eval(&["--formula", "inv", "--at", "x=0", "--exact"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("division by zero"));
    let out = eval(&["--formula", "below", "--at", "x=1", "--exact"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs values for y"));
    let out = eval(&["--formula", "nope", "--at", "x=1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("below"));
    let out = eval(&["--formula", "below", "--at", "x=1,y=abc+", "--exact"]);
    assert_eq!(out.status.code(), Some(2));
}
