//! Runs the built `dlguard` binary on good and malformed archives.

use std::path::PathBuf;
use std::process::Command;

fn dlguard() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dlguard"))
}

fn logic_data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../logic/tests/data")
        .join(name)
}

#[test]
fn check_good_archive_lists_entries() {
    let out = dlguard()
        .arg("check")
        .arg(logic_data("basic_tutorial.kyx"))
        .arg("--json")
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let entries = v["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 3);
    assert_eq!(entries[0]["name"], "Basic Examples/00: Drive forward");
    assert_eq!(entries[0]["kind"], "ArchiveEntry");
    assert_eq!(entries[0]["has_tactic"], true);
    assert_eq!(entries[0]["variables"], serde_json::json!(["x", "v", "a"]));
    assert_eq!(entries[0]["invariants"], serde_json::json!(["v >= 0"]));
    assert_eq!(entries[2]["has_tactic"], false);
    // Text output too.
    let out = dlguard()
        .arg("check")
        .arg(logic_data("bouncing_ball.kyx"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("Theorem \"Bouncing ball stays below its initial height\" (ball)"),
        "{text}"
    );
    assert!(text.contains("2*g*x <= 2*g*H-v^2 & x >= 0"), "{text}");
}

fn write_tmp(name: &str, content: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dlguard-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, content).unwrap();
    p
}

#[test]
fn malformed_archive_exits_2_with_location() {
    let p = write_tmp(
        "bad.kyx",
        "ArchiveEntry \"bad\"\nProgramVariables Real x; End.\nProblem\n  x >= 0 -> [x := x + ;] x >= 0\nEnd.\nEnd.\n",
    );
    for cmd in ["check", "parse"] {
        let out = dlguard().arg(cmd).arg(&p).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{cmd}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("bad.kyx:4:23"), "{cmd}: {err}");
        assert!(err.contains("expected a term"), "{cmd}: {err}");
        // The offending line is shown.
        assert!(
            err.contains("x >= 0 -> [x := x + ;] x >= 0"),
            "{cmd}: {err}"
        );
    }
}

#[test]
fn check_error_exits_2_with_location() {
    let p = write_tmp(
        "sort.kyx",
        "ArchiveEntry \"s\"\nDefinitions Real A; End.\nProgramVariables Real x; End.\nProblem [A := x;] x > 0 End.\nEnd.\n",
    );
    let out = dlguard().arg("check").arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sort.kyx:4:10"), "{err}");
    assert!(err.contains("cannot assign to `A`"), "{err}");
}

#[test]
fn missing_file_exits_2() {
    let out = dlguard()
        .args(["check", "/nonexistent/x.kyx"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
}

#[test]
fn parse_prints_normalised_archive_that_parses_again() {
    let out = dlguard()
        .arg("parse")
        .arg(logic_data("shared_unicode.kyx"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let printed = String::from_utf8(out.stdout).unwrap();
    let p = write_tmp("norm.kyx", &printed);
    let again = dlguard().arg("parse").arg(&p).output().unwrap();
    assert_eq!(again.status.code(), Some(0));
    assert_eq!(String::from_utf8(again.stdout).unwrap(), printed);
    let json = dlguard()
        .args(["parse", "--json"])
        .arg(logic_data("acc_follower.kyx"))
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["entries"][0]["label"], "acc");
    // Numbers are exact text, not num-bigint's serde arrays.
    let text = String::from_utf8(json.stdout).unwrap();
    assert!(text.contains(r#"{"Number":""#), "{text}");
    assert!(!text.contains(r#"{"Number":["#), "{text}");
}

#[test]
fn help_has_examples() {
    for cmd in ["check", "parse"] {
        let out = dlguard().args([cmd, "--help"]).output().unwrap();
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("Examples:"),
            "{cmd}"
        );
    }
}
