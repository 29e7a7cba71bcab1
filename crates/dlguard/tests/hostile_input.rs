//! Hostile input through the front door: long chains, deep nesting, huge output and typos end in
//! a verdict or a located exit-2 error, within the time and memory bounds each test states,
//! never in an abort (a stack overflow used to kill `check` on generated archives).

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

struct Run {
    code: Option<i32>,
    stdout_len: usize,
    stderr: String,
    wall: Duration,
}

fn dlguard(args: &[&str]) -> Run {
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .current_dir(repo())
        .args(args)
        .output()
        .expect("run dlguard");
    Run {
        code: out.status.code(),
        stdout_len: out.stdout.len(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        wall: start.elapsed(),
    }
}

fn scratch(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("dlguard-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn entry(problem: &str) -> String {
    format!("ArchiveEntry \"e\"\n ProgramVariables Real x; End.\n Problem {problem} End.\nEnd.\n")
}

/// Chains as long as the review's (5,000 `->`, 10,000 `;`, 20,000 `+`) are checked, parsed to
/// compact JSON and printed; each run under 10 s, the JSON linear in the input.
#[test]
fn long_chains_are_processed() {
    let chains = [
        ("imp.kyx", entry(&vec!["x > 0"; 5_000].join(" -> "))),
        (
            "seq.kyx",
            entry(&format!(
                "[{}] x > 0",
                vec!["x := x + 1;"; 10_000].join(" ")
            )),
        ),
        (
            "plus.kyx",
            entry(&format!("{} > 0", vec!["x"; 20_000].join(" + "))),
        ),
    ];
    for (name, text) in &chains {
        let f = scratch(name, text);
        for args in [&["check", &f][..], &["parse", &f], &["parse", &f, "--json"]] {
            let r = dlguard(args);
            assert_eq!(r.code, Some(0), "{args:?}: {}", r.stderr);
            assert!(r.wall < Duration::from_secs(10), "{args:?}: {:?}", r.wall);
            // Compact JSON: at most a few hundred bytes per input byte, whatever the depth.
            assert!(
                r.stdout_len < 100 * text.len(),
                "{args:?}: {} bytes",
                r.stdout_len
            );
        }
    }
}

/// Deeper than the documented limit: a located error (exit 2), not an abort.
#[test]
fn trees_beyond_the_depth_limit_are_located_errors() {
    let n = logic::parser::MAX_TREE_DEPTH + 10;
    let f = scratch(
        "deep.kyx",
        &entry(&format!("{} > 0", vec!["x"; n].join(" + "))),
    );
    let r = dlguard(&["check", &f]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("nested more than"),
        "{}",
        &r.stderr[..r.stderr.len().min(500)]
    );
    assert!(
        r.stderr.contains(":3:"),
        "located: {}",
        &r.stderr[..r.stderr.len().min(500)]
    );
    // The message shows an excerpt, not the megabyte-long line.
    assert!(r.stderr.len() < 2_000, "{} bytes of error", r.stderr.len());
    // VNN-LIB nesting.
    let v = scratch(
        "deep.vnnlib",
        &format!(
            "(declare-const X_0 Real)\n(declare-const Y_0 Real)\n(assert {}(>= X_0 0.0){})\n",
            "(and ".repeat(10_000),
            ")".repeat(10_000)
        ),
    );
    let r = dlguard(&["verify", "--net", "nets/improved.onnx", "--vnnlib", &v]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("nested parentheses"), "{}", r.stderr);
    // The legacy reader, on the same chains.
    let legacy = format!(
        "Lemma \"l\".\nProgramVariables. R x. End.\nProblem. {} End.\nEnd.\n",
        vec!["x > 0"; 5_000].join(" -> ")
    );
    let l = scratch("legacy.kyx", &legacy);
    let r = dlguard(&["check", "--legacy", &l]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
}

/// Names that the command does not know are typos: refused, not silently ignored.
#[test]
fn unknown_names_are_refused() {
    let r = dlguard(&[
        "monitor",
        "models/highway/abz25.kyx",
        "--entry",
        "ABZ/NN controller step",
        "--rename",
        "y9post=x1post",
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("no variable `y9post`"), "{}", r.stderr);
    let f = scratch("eval.kyx", &entry("x > 0"));
    let r = dlguard(&[
        "eval",
        &f,
        "--entry",
        "e",
        "--formula",
        "problem",
        "--at",
        "x=1,y=2",
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("does not mention `y`"), "{}", r.stderr);
}
