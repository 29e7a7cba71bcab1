//! Runs the built `dlguard` binary on good and malformed archives.

mod common;

use common::{dlguard, repo_file, scratch, write};

fn logic_data(name: &str) -> String {
    repo_file(&format!("crates/logic/tests/data/{name}"))
}

#[test]
fn check_good_archive_lists_entries() {
    let v = dlguard(&["check", &logic_data("basic_tutorial.kyx"), "--json"])
        .assert_code(0)
        .json();
    let entries = v["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 3);
    assert_eq!(entries[0]["name"], "Basic Examples/00: Drive forward");
    assert_eq!(entries[0]["kind"], "ArchiveEntry");
    assert_eq!(entries[0]["has_tactic"], true);
    assert_eq!(entries[0]["variables"], serde_json::json!(["x", "v", "a"]));
    assert_eq!(entries[0]["invariants"], serde_json::json!(["v >= 0"]));
    assert_eq!(entries[2]["has_tactic"], false);
    // Text output too.
    let out = dlguard(&["check", &logic_data("bouncing_ball.kyx")]);
    out.assert_code(0);
    let text = &out.stdout;
    assert!(
        text.contains("Theorem \"Bouncing ball stays below its initial height\" (ball)"),
        "{text}"
    );
    assert!(text.contains("2*g*x <= 2*g*H-v^2 & x >= 0"), "{text}");
}

#[test]
fn malformed_archive_exits_2_with_location() {
    let p = write(
        &scratch("malformed_archive"),
        "bad.kyx",
        "ArchiveEntry \"bad\"\nProgramVariables Real x; End.\nProblem\n  x >= 0 -> [x := x + ;] x >= 0\nEnd.\nEnd.\n",
    );
    for cmd in ["check", "parse"] {
        let out = dlguard(&[cmd, &p]);
        out.assert_code(2);
        let err = &out.stderr;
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
    let p = write(
        &scratch("check_error"),
        "sort.kyx",
        "ArchiveEntry \"s\"\nDefinitions Real A; End.\nProgramVariables Real x; End.\nProblem [A := x;] x > 0 End.\nEnd.\n",
    );
    let out = dlguard(&["check", &p]);
    out.assert_code(2);
    let err = &out.stderr;
    assert!(err.contains("sort.kyx:4:10"), "{err}");
    assert!(err.contains("cannot assign to `A`"), "{err}");
}

#[test]
fn missing_file_exits_2() {
    dlguard(&["check", "/nonexistent/x.kyx"])
        .assert_code(2)
        .assert_stderr("cannot read");
}

#[test]
fn parse_prints_normalised_archive_that_parses_again() {
    let out = dlguard(&["parse", &logic_data("shared_unicode.kyx")]);
    out.assert_code(0);
    let printed = out.stdout_utf8();
    let p = write(&scratch("parse_prints"), "norm.kyx", printed);
    let again = dlguard(&["parse", &p]);
    again.assert_code(0);
    assert_eq!(again.stdout_utf8(), printed);
    let json = dlguard(&["parse", "--json", &logic_data("acc_follower.kyx")]);
    let v = json.json();
    assert_eq!(v["entries"][0]["label"], "acc");
    // Numbers are exact text, not num-bigint's serde arrays.
    let text = json.stdout_utf8();
    assert!(text.contains(r#"{"Number":""#), "{text}");
    assert!(!text.contains(r#"{"Number":["#), "{text}");
}

#[test]
fn help_has_examples() {
    for cmd in ["check", "parse"] {
        let out = dlguard(&[cmd, "--help"]);
        assert!(out.stdout.contains("Examples:"), "{cmd}");
    }
}
