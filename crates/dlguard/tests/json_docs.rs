//! Every JSON output is documented: each command below runs on small inputs and every field of
//! its output (as a path such as `entries[].failure.goal`) must be listed under the output's
//! heading in `docs/json.md`. A field added to an output without its documentation fails here.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch() -> PathBuf {
    let d = std::env::temp_dir().join(format!("dlguard-json-docs-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `dlguard` from the repository root; returns stdout after checking the exit status.
fn run(args: &[&str], codes: &[i32]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .current_dir(repo())
        .args(args)
        .output()
        .unwrap();
    let code = out.status.code().unwrap_or(-1);
    assert!(
        codes.contains(&code),
        "dlguard {}: exit {code}\n{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The documented field paths of each `## heading` of docs/json.md (the first column's
/// backticked names of its tables).
fn documented() -> BTreeMap<String, BTreeSet<String>> {
    let text = std::fs::read_to_string(repo().join("docs/json.md")).unwrap();
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut section = None;
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            section = Some(h.trim().to_string());
            out.entry(h.trim().to_string()).or_default();
        } else if let (Some(s), Some(rest)) = (&section, line.strip_prefix("| `")) {
            if let Some(field) = rest.split('`').next() {
                out.get_mut(s).unwrap().insert(field.to_string());
            }
        }
    }
    out
}

/// Every field path of a JSON value: `a.b` for object fields, `a[]` for arrays and their
/// elements (nested arrays read as one level: `A[]` for a matrix).
fn field_paths(v: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                field_paths(x, &p, out);
            }
        }
        Value::Array(a) => {
            let p = if prefix.ends_with("[]") {
                prefix.to_string()
            } else {
                format!("{prefix}[]")
            };
            out.insert(p.clone());
            for x in a {
                field_paths(x, &p, out);
            }
        }
        Value::Null => {
            out.insert(format!("{prefix}?"));
        }
        _ => {
            out.insert(prefix.to_string());
        }
    }
}

/// Is `path` listed (exactly, or under a `name.*` map entry)? A null (`path?`) stands for an
/// absent value of the listed field, array (`path[]`) or object (`path.field`).
fn is_documented(path: &str, docs: &BTreeSet<String>) -> bool {
    let under_map = |p: &str| {
        docs.iter()
            .any(|d| d.strip_suffix('*').is_some_and(|stem| p.starts_with(stem)))
    };
    match path.strip_suffix('?') {
        Some(p) => {
            under_map(p)
                || docs.iter().any(|d| {
                    d == p
                        || d.strip_prefix(p)
                            .is_some_and(|r| r.starts_with("[]") || r.starts_with('.'))
                })
        }
        None => docs.contains(path) || under_map(path),
    }
}

struct Checker {
    docs: BTreeMap<String, BTreeSet<String>>,
    missing: BTreeSet<String>,
}

impl Checker {
    fn new() -> Checker {
        Checker {
            docs: documented(),
            missing: BTreeSet::new(),
        }
    }

    fn value(&mut self, section: &str, v: &Value) {
        let docs = self
            .docs
            .get(section)
            .unwrap_or_else(|| panic!("docs/json.md has no section `## {section}`"));
        let mut paths = BTreeSet::new();
        field_paths(v, "", &mut paths);
        for p in paths {
            if !is_documented(&p, docs) {
                self.missing.insert(format!("{section}: `{p}`"));
            }
        }
    }

    fn json(&mut self, section: &str, text: &str) {
        let v: Value = serde_json::from_str(text)
            .unwrap_or_else(|e| panic!("{section}: not JSON ({e}): {text}"));
        self.value(section, &v);
    }

    fn lines(&mut self, section: &str, path: &Path) {
        let text = std::fs::read_to_string(path).unwrap();
        assert!(
            !text.trim().is_empty(),
            "{section}: {} is empty",
            path.display()
        );
        for line in text.lines() {
            self.json(section, line);
        }
    }

    fn finish(self) {
        assert!(
            self.missing.is_empty(),
            "fields missing from docs/json.md:\n{}",
            self.missing.iter().cloned().collect::<Vec<_>>().join("\n")
        );
    }
}

fn shared() -> Option<PathBuf> {
    let p = repo().join("../shared");
    if p.join("vnncomp/test").is_dir() && p.join("abz25/spec").is_dir() {
        Some(p)
    } else {
        eprintln!("SKIP: ../shared is absent (VNN-LIB and NCubeV outputs not checked)");
        None
    }
}

const MODEL: &str = "models/highway/abz25.kyx";
const STEP: &str = "ABZ/NN controller step";
const RENAME: &str = "y1post=x1post,y2post=x2post,y3post=x3post";

#[test]
fn the_tools_and_the_proof_outputs_are_documented() {
    let mut c = Checker::new();
    c.json("`check --json`", &run(&["check", MODEL, "--json"], &[0]));
    let at = "xf=0,vf=20,xl=60,vl=20,L=5,Bmin=3,Bmax=5";
    for mode in ["--exact", "--interval"] {
        let args = [
            "eval",
            MODEL,
            "--entry",
            "ABZ/Safety - Back",
            "--formula",
            "Hback",
            "--at",
            at,
            mode,
            "--json",
        ];
        c.json("`eval --json`", &run(&args, &[0]));
    }
    let prop = "models/highway/abz25-nn-property.kyx";
    c.json("`prove --json`", &run(&["prove", prop, "--json"], &[1]));
    let args = [
        "prove",
        MODEL,
        "--entry",
        "ABZ/Safety - Back",
        "--profile",
        "--json",
    ];
    c.json("`prove --json`", &run(&args, &[0]));
    let args = [
        "monitor",
        MODEL,
        "--entry",
        STEP,
        "--kind",
        "ctrl",
        "--rename",
        RENAME,
        "--check-against",
        prop,
        "--json",
    ];
    c.json("`monitor --json`", &run(&args, &[0]));
    let args = [
        "monitor",
        MODEL,
        "--entry",
        STEP,
        "--kind",
        "ctrl",
        "--emit",
        "spec",
        "--invariant",
        "invariantSimplified",
        "--input-bounds",
        "models/highway/nn-interface/all-cars-bounds.txt",
        "--rename",
        RENAME,
        "--json",
    ];
    c.json("`monitor --json`", &run(&args, &[0]));
    if let Some(shared) = shared() {
        let s = |f: &str| shared.join("abz25/spec").join(f).display().to_string();
        let args = [
            "check",
            "--spec",
            &s("formula-var-cars-2cars"),
            "--fixed",
            &s("fixed"),
            "--mapping",
            &s("mapping"),
            "--json",
        ];
        c.json("`check --spec --json`", &run(&args, &[0]));
    }
    c.finish();
}

#[test]
fn the_verifier_simulator_and_training_outputs_are_documented() {
    let dir = scratch();
    let p = |f: &str| dir.join(f).display().to_string();
    let mut c = Checker::new();
    // A polynomial property exported from the model, verified on the committed improved
    // network with a short limit: a cut run (`reason`, undecided leaves without polytopes) that
    // still finds certain regions.
    let spec = run(
        &[
            "monitor",
            MODEL,
            "--entry",
            STEP,
            "--kind",
            "ctrl",
            "--emit",
            "spec",
            "--invariant",
            "invariantSimplified",
            "--input-bounds",
            "models/highway/nn-interface/all-cars-bounds.txt",
            "--rename",
            RENAME,
        ],
        &[0],
    );
    std::fs::write(dir.join("spec.kyx"), spec).unwrap();
    let args = [
        "verify",
        "--net",
        "nets/improved.onnx",
        "--spec-kyx",
        &p("spec.kyx"),
        "--entry",
        "ABZ/NN controller step monitor",
        "--fixed",
        "models/highway/nn-interface/fixed-bmin",
        "--mapping",
        "models/highway/nn-interface/mapping",
        "--all-regions",
        "--timeout",
        "4",
        "--quiet",
        "--json",
        "--regions",
        &p("poly.jsonl"),
    ];
    let cut = run(&args, &[1, 3]);
    c.json("`verify --json` (polynomial properties)", &cut);
    c.lines(
        "`verify --regions` lines (polynomial properties)",
        &dir.join("poly.jsonl"),
    );
    let args = [
        "replay",
        "--net",
        "nets/improved.onnx",
        "--regions",
        &p("poly.jsonl"),
        "--out",
        &p("replay.jsonl"),
        "--samples-per-region",
        "1",
        "--json",
    ];
    c.json("`replay --json`", &run(&args, &[0]));
    c.lines("`replay --out` lines", &dir.join("replay.jsonl"));

    let args = [
        "evaluate",
        "--net",
        "nets/improved.onnx",
        "--episodes",
        "3",
        "--json",
    ];
    c.json("`evaluate --json`", &run(&args, &[0]));
    let args = [
        "evaluate",
        "--net",
        "nets/improved.onnx",
        "--table",
        "--episodes",
        "2",
        "--json",
    ];
    c.json("`evaluate --json`", &run(&args, &[0]));
    let args = [
        "sim",
        "trace",
        "--seed",
        "1",
        "--actions",
        "0,1,2",
        "--format",
        "json",
    ];
    c.json("`sim trace --format json`", &run(&args, &[0]));
    let states = run(&["sim", "initial-states", "--n", "2"], &[0]);
    std::fs::write(dir.join("states.jsonl"), states).unwrap();
    c.lines("`sim initial-states` lines", &dir.join("states.jsonl"));
    let args = ["sim", "euler-crash", "--out", &p("euler"), "--json"];
    c.json("`sim euler-crash --json`", &run(&args, &[0]));
    let args = [
        "train",
        "--config",
        "configs/train/improved.toml",
        "--steps",
        "300",
        "--out",
        &p("t.onnx"),
        "--json",
    ];
    c.json("`train --json`", &run(&args, &[0]));

    if let Some(shared) = shared() {
        let t = |f: &str| shared.join("vnncomp/test").join(f).display().to_string();
        let args = [
            "verify",
            "--net",
            &t("test_small.onnx"),
            "--vnnlib",
            &t("test_small.vnnlib"),
            "--json",
        ];
        c.json(
            "`verify --json` (VNN-LIB and linear properties)",
            &run(&args, &[0]),
        );
        let args = [
            "verify",
            "--net",
            &t("test_sat.onnx"),
            "--vnnlib",
            &t("test_prop.vnnlib"),
            "--all-regions",
            "--timeout",
            "2",
            "--json",
            "--regions",
            &p("lin.jsonl"),
        ];
        c.json(
            "`verify --json` (VNN-LIB and linear properties)",
            &run(&args, &[1, 3]),
        );
        c.lines(
            "`verify --regions` lines (linear properties)",
            &dir.join("lin.jsonl"),
        );
    }
    c.finish();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn undocumented_fields_are_found() {
    let mut c = Checker::new();
    let v = serde_json::json!({
        "entries": [{"name": "x", "surprise": 1, "failure": {"counterexample": {"v": "1"}}}]
    });
    c.value("`prove --json`", &v);
    let missing: Vec<&String> = c.missing.iter().collect();
    assert_eq!(missing, vec!["`prove --json`: `entries[].surprise`"]);
    assert!(is_documented(
        "entries[].failure?",
        &c.docs["`prove --json`"]
    ));
    assert!(!is_documented(
        "entries[].nothing?",
        &c.docs["`prove --json`"]
    ));
    let mut paths = BTreeSet::new();
    field_paths(
        &serde_json::json!({"A": [[1.0, 2.0]], "e": []}),
        "",
        &mut paths,
    );
    assert_eq!(
        paths.into_iter().collect::<Vec<_>>(),
        vec!["A[]".to_string(), "e[]".to_string()]
    );
}
