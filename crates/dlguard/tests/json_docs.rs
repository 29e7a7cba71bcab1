//! Every JSON output is documented: each command below runs on small inputs and every field of
//! its output (as a path such as `entries[].failure.goal`) must be listed under the output's
//! heading in `docs/json.md`. A field added to an output without its documentation fails here.

mod common;

use common::json_docs::{field_paths, is_documented, Checker};
use common::{
    scratch, spec_export, ABZ25 as MODEL, IMPROVED_NET, NN_ENTRY as STEP, NN_RENAME as RENAME,
};
use std::collections::BTreeSet;

/// Runs `dlguard` from the repository root; returns stdout after checking the exit status.
fn run(args: &[&str], codes: &[i32]) -> String {
    let r = common::dlguard(args);
    assert!(
        r.code.is_some_and(|c| codes.contains(&c)),
        "{}",
        r.describe()
    );
    r.stdout
}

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
    if let Some(a) = common::abz25("spec") {
        let mut args = vec!["check".to_string()];
        args.extend(a.spec_args("formula-var-cars-2cars", "fixed"));
        args.push("--json".to_string());
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        c.json("`check --spec --json`", &run(&args, &[0]));
    }
    c.finish();
}

#[test]
fn the_verifier_simulator_and_training_outputs_are_documented() {
    let dir = scratch("json_docs");
    let p = |f: &str| dir.join(f).display().to_string();
    let mut c = Checker::new();
    // A polynomial property exported from the model, verified on the committed improved
    // network with a short limit: a cut run (`reason`, undecided leaves without polytopes) that
    // still finds certain regions.
    let bounds = "models/highway/nn-interface/all-cars-bounds.txt";
    let export = spec_export(MODEL, bounds).arg("--json").run();
    export.assert_code(0);
    c.json("`monitor --json`", &export.stdout);
    let spec = export.json()["emitted"].as_str().unwrap().to_string();
    std::fs::write(dir.join("spec.kyx"), spec).unwrap();
    let args = [
        "verify",
        "--net",
        IMPROVED_NET,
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
    // The parts of a sharded run on a small network, and their merge.
    let tiny = common::tiny_net(&dir, false);
    let files = [
        common::write(&dir, "formula", common::FORMULA),
        common::write(&dir, "fixed", common::FIXED),
        common::write(&dir, "mapping", common::MAPPING),
    ];
    let mut parts = Vec::new();
    for k in 0..2 {
        let shard = format!("{k}/2");
        let (r, cert) = (p(&format!("part{k}.jsonl")), p(&format!("part{k}.cert")));
        let mut args = vec![
            "verify",
            "--net",
            &tiny,
            "--all-regions",
            "--quiet",
            "--json",
        ];
        args.extend(common::spec_args(&files[0], &files[1], &files[2]));
        args.extend(["--shard", &shard, "--regions", &r, "--certificate", &cert]);
        let out = run(&args, &[1, 0]);
        c.json("`verify --json` (polynomial properties)", &out);
        let part = p(&format!("part{k}.json"));
        std::fs::write(&part, out).unwrap();
        parts.push(part);
    }
    let merged = p("merged");
    let mut args = vec!["merge", "--json", &merged];
    args.extend(parts.iter().map(String::as_str));
    c.json("`merge --json`", &run(&args, &[1]));
    let args = [
        "replay",
        "--net",
        IMPROVED_NET,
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
        IMPROVED_NET,
        "--episodes",
        "3",
        "--json",
    ];
    c.json("`evaluate --json`", &run(&args, &[0]));
    let args = [
        "evaluate",
        "--net",
        IMPROVED_NET,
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
    let args = [
        "sim",
        "bench",
        "--steps",
        "200",
        "--rounds",
        "1",
        "--threads",
        "1",
        "--json",
    ];
    c.json("`sim bench --json`", &run(&args, &[0]));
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
    let args = [
        "train",
        "--config",
        "configs/train/improved.toml",
        "--steps",
        "200",
        "--seeds",
        "0,1",
        "--shard",
        "1/2",
        "--out",
        &p("sweep.onnx"),
        "--json",
    ];
    c.json("`train --seeds --json`", &run(&args, &[0]));
    // One round of the loop from the committed improved network: `unsafe`, with regions.
    let cfg = include_str!("../../../configs/train/verified.toml").replace(
        "method = \"margin\"",
        "method = \"margin\"\ninit = \"nets/improved.onnx\"",
    );
    std::fs::write(dir.join("loop.toml"), cfg).unwrap();
    let args = [
        "train",
        "--config",
        &p("loop.toml"),
        "--verify-loop",
        "--rounds",
        "1",
        "--out",
        &p("v.onnx"),
        "--json",
    ];
    c.json("`train --verify-loop --json`", &run(&args, &[1]));
    c.lines(
        "`verify --regions` lines (polynomial properties)",
        &dir.join("v.regions.jsonl"),
    );

    if let Some(shared) = common::shared("vnncomp/test") {
        let t = |f: &str| shared.join("vnncomp/test").join(f).display().to_string();
        let args = [
            "verify",
            "--net",
            &t("test_small.onnx"),
            "--vnnlib",
            &t("test_small.vnnlib"),
            "--json",
            "--certificate",
            &p("small.cert"),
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
