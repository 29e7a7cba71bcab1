//! `dlguard check --spec F --fixed X --mapping M [--json]`, run as a binary.

mod common;

use common::{abz25, scratch, spec_args, write, Cmd, Run};
use std::path::Path;

/// Writes the three files of a property (`formula`, `fixed`, `mapping`) into `dir`.
fn spec_files(dir: &Path, formula: &str, fixed: &str, mapping: &str) -> [String; 3] {
    [
        write(dir, "formula", formula),
        write(dir, "fixed", fixed),
        write(dir, "mapping", mapping),
    ]
}

/// `dlguard check --spec F --fixed X --mapping M EXTRA`.
fn check_spec([f, x, m]: &[String; 3], extra: &[&str]) -> Run {
    Cmd::new(&["check"])
        .args(spec_args(f, x, m))
        .args(extra)
        .run()
}

#[test]
fn artifact_spec_as_json() {
    let Some(abz) = abz25("spec/mapping") else {
        return;
    };
    let v = Cmd::new(&["check"])
        .args(abz.spec_args("formula-var-cars-2cars", "fixed"))
        .arg("--json")
        .run()
        .assert_code(0)
        .json();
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
    let files = spec_files(
        &scratch("small"),
        "0 <= x & x <= 1 -> isMax(y1, y1, y2) | c*x^2 < y2",
        "\"c\" => \"1/3\",\n",
        "\"x\" => (Input, 1),\n\"y1\" => (Output, 1),\n\"y2\" => (Output, 2)\n",
    );
    let out = check_spec(&files, &[]);
    let text = &out.assert_code(0).stdout;
    assert!(text.contains("c = 1/3"), "{text}");
    assert!(text.contains("1 y1, 2 y2"), "{text}");
    assert!(text.contains("atoms:       4"), "{text}");
    let v = check_spec(&files, &["--json"]).json();
    assert_eq!(v["atoms"], 4);
    assert_eq!(v["max_degree"], 2);
    assert_eq!(v["inputs"], serde_json::json!(["x"]));
}

#[test]
fn malformed_formula_exits_2_with_location() {
    let files = spec_files(
        &scratch("malformed"),
        "x <= 1 &\n  (y > 2",
        "",
        "\"x\" => (Input, 1),\n\"y\" => (Output, 1)",
    );
    let out = check_spec(&files, &[]);
    out.assert_code(2);
    let err = &out.stderr;
    assert!(err.contains(&format!("{}:2:9", files[0])), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn unmapped_variable_and_missing_file_exit_2() {
    let dir = scratch("unmapped");
    let files = spec_files(&dir, "x <= z", "", "\"x\" => (Input, 1)");
    let out = check_spec(&files, &[]);
    out.assert_code(2);
    let err = &out.stderr;
    assert!(
        err.contains(&format!("{}:1:6", files[0])) && err.contains("`z`"),
        "{err}"
    );
    let [_, fixed, mapping] = files;
    let missing = dir.join("nope").display().to_string();
    check_spec(&[missing, fixed, mapping], &[])
        .assert_code(2)
        .assert_stderr("cannot read");
}
