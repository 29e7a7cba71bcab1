//! `dlguard check --spec F --fixed X --mapping M [--json]`, run as a binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dlguard(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .args(args)
        .output()
        .expect("run dlguard")
}

/// A fresh directory for this test's input files.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dlguard-cli-spec-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn spec_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/abz25/spec");
    if dir.join("mapping").is_file() {
        Some(dir)
    } else {
        eprintln!("SKIP: {} is absent", dir.display());
        None
    }
}

#[test]
fn artifact_spec_as_json() {
    let Some(dir) = spec_dir() else { return };
    let p = |n: &str| dir.join(n).display().to_string();
    let out = dlguard(&[
        "check",
        "--spec",
        &p("formula-var-cars-2cars"),
        "--fixed",
        &p("fixed"),
        "--mapping",
        &p("mapping"),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let inputs = v["inputs"].as_array().unwrap();
    assert_eq!(inputs.len(), 25);
    assert_eq!(inputs[3], "vfNet");
    assert_eq!(
        v["outputs"],
        serde_json::json!(["x1post", "x2post", "x3post"])
    );
    let bmin = v["constants"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "Bmin")
        .expect("Bmin is a constant");
    assert_eq!(bmin["value"], "3");
    assert_eq!(v["max_degree"], 2);
    assert!(v["atoms"].as_u64().unwrap() > 80);
}

#[test]
fn small_spec_in_text_and_json() {
    let dir = scratch("small");
    let f = write(
        &dir,
        "formula",
        "0 <= x & x <= 1 -> isMax(y1, y1, y2) | c*x^2 < y2",
    );
    let x = write(&dir, "fixed", "\"c\" => \"1/3\",\n");
    let m = write(
        &dir,
        "mapping",
        "\"x\" => (Input, 1),\n\"y1\" => (Output, 1),\n\"y2\" => (Output, 2)\n",
    );
    let out = dlguard(&["check", "--spec", &f, "--fixed", &x, "--mapping", &m]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("c = 1/3"), "{text}");
    assert!(text.contains("1 y1, 2 y2"), "{text}");
    assert!(text.contains("atoms:       4"), "{text}");
    let out = dlguard(&[
        "check",
        "--spec",
        &f,
        "--fixed",
        &x,
        "--mapping",
        &m,
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["atoms"], 4);
    assert_eq!(v["max_degree"], 2);
    assert_eq!(v["inputs"], serde_json::json!(["x"]));
}

#[test]
fn malformed_formula_exits_2_with_location() {
    let dir = scratch("malformed");
    let f = write(&dir, "formula", "x <= 1 &\n  (y > 2");
    let x = write(&dir, "fixed", "");
    let m = write(
        &dir,
        "mapping",
        "\"x\" => (Input, 1),\n\"y\" => (Output, 1)",
    );
    let out = dlguard(&["check", "--spec", &f, "--fixed", &x, "--mapping", &m]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("{f}:2:9")), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn unmapped_variable_and_missing_file_exit_2() {
    let dir = scratch("unmapped");
    let f = write(&dir, "formula", "x <= z");
    let x = write(&dir, "fixed", "");
    let m = write(&dir, "mapping", "\"x\" => (Input, 1)");
    let out = dlguard(&["check", "--spec", &f, "--fixed", &x, "--mapping", &m]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("{f}:1:6")) && err.contains("`z`"),
        "{err}"
    );
    let missing = dir.join("nope").display().to_string();
    let out = dlguard(&["check", "--spec", &missing, "--fixed", &x, "--mapping", &m]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
}
