//! `dlguard verify --shard K/N` and `dlguard merge OUT PARTS...`: merged parts are what one
//! process writes (verdict, counts, regions in canonical order, the certificate byte for byte),
//! and a set of parts that is incomplete or inconsistent is refused (exit 2, naming the part) or,
//! for a part cut by its limit, never merged into `safe`.

mod common;

use common::{scratch, spec_args, tiny_net, write, Cmd, Run, FIXED, FORMULA, MAPPING};
use serde_json::Value;
use std::path::{Path, PathBuf};

struct Case {
    dir: PathBuf,
    net: String,
    files: [String; 3],
}

impl Case {
    fn new(test: &str, safe: bool) -> Case {
        let dir = scratch(test);
        let net = tiny_net(&dir, safe);
        let files = [
            write(&dir, "formula", FORMULA),
            write(&dir, "fixed", FIXED),
            write(&dir, "mapping", MAPPING),
        ];
        Case { dir, net, files }
    }

    fn path(&self, name: &str) -> String {
        self.dir.join(name).display().to_string()
    }

    /// `verify --all-regions --json` with regions and certificate under `stem`, plus `extra`.
    fn verify(&self, stem: &str, extra: &[&str]) -> Run {
        let [f, x, m] = &self.files;
        Cmd::new(&["verify", "--net", &self.net])
            .args(spec_args(f, x, m))
            .args(["--all-regions", "--json", "--quiet", "--regions"])
            .arg(self.path(&format!("{stem}.jsonl")))
            .arg("--certificate")
            .arg(self.path(&format!("{stem}.cert")))
            .args(extra)
            .run()
    }

    /// Runs part `k/n` and saves its summary to `stem.json`; returns the summary's path.
    fn part(&self, k: usize, n: usize, extra: &[&str]) -> String {
        let stem = format!("n{n}-part{k}");
        let shard = format!("{k}/{n}");
        let mut args = vec!["--shard", &shard];
        args.extend(extra);
        let run = self.verify(&stem, &args);
        assert!(matches!(run.code, Some(0 | 1 | 3)), "{}", run.describe());
        write(&self.dir, &format!("{stem}.json"), &run.stdout)
    }

    fn merge(&self, out: &str, parts: &[String]) -> Run {
        Cmd::new(&["merge", "--json"])
            .arg(self.path(out))
            .args(parts)
            .run()
    }

    fn certcheck(&self, cert: &str) -> Result<certcheck::Summary, String> {
        let rd = |p: &str| std::fs::read_to_string(p).unwrap();
        let [f, x, m] = &self.files;
        certcheck::check_property(
            &std::fs::read(&self.net).unwrap(),
            certcheck::Property::Ncubev {
                formula: &rd(f),
                fixed: &rd(x),
                mapping: &rd(m),
            },
            &std::fs::read(cert).unwrap(),
            &certcheck::Options::default(),
        )
        .map_err(|e| e.to_string())
    }
}

/// A regions file in canonical order, written independently of the merge's code: the timing
/// field dropped, records sorted by cube, then pattern, then text.
fn canonical(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut rows: Vec<(u64, String, String)> = text
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("decide_s");
            (
                v["cube"].as_u64().unwrap(),
                v["pattern"].to_string(),
                v.to_string(),
            )
        })
        .collect();
    rows.sort();
    rows.into_iter().map(|r| r.2).collect()
}

/// What must agree between one process and the merge of its parts.
fn counts(v: &Value) -> Value {
    serde_json::json!({
        "verdict": v["verdict"], "regions": v["regions"], "tiles": v["tiles"], "cubes": v["cubes"],
        "engine_disjuncts": v["engine_disjuncts"], "skeleton": v["skeleton"], "certified": v["certified"],
        "engine_branches": v["engine_branches"], "smt_calls": v["smt_calls"],
    })
}

#[test]
fn merged_parts_are_the_single_run() {
    let c = Case::new("shard_identical", false);
    let single = c.verify("single", &[]).verdict_json();
    assert_eq!(single["verdict"], "unsafe", "{single}");
    let want_regions = canonical(&c.dir.join("single.jsonl"));
    assert!(!want_regions.is_empty());
    let want_cert = std::fs::read(c.path("single.cert")).unwrap();
    let mut items = 0;
    for n in [1, 2, 3, 4, 8] {
        let parts: Vec<String> = (0..n).map(|k| c.part(k, n, &[])).collect();
        let out = format!("merged{n}");
        let merged = c.merge(&out, &parts).verdict_json();
        assert_eq!(counts(&merged), counts(&single), "{n} parts");
        items = merged["shards"]["items"].as_u64().unwrap();
        assert_eq!(
            canonical(&c.dir.join(&out).join("regions.jsonl")),
            want_regions,
            "{n} parts"
        );
        let cert = c.path(&format!("{out}/certificate.cert"));
        assert!(
            std::fs::read(&cert).unwrap() == want_cert,
            "{n} parts: the merged certificate is not the single run's"
        );
        let s = c
            .certcheck(&cert)
            .unwrap_or_else(|e| panic!("{n} parts: {e}"));
        assert_eq!(
            s.regions.len() as u64,
            single["certificate"]["open_regions"].as_u64().unwrap()
        );
    }
    // The small case still splits into several work items (else the test shows nothing).
    assert!(items >= 3, "{items} work items");
}

#[test]
fn a_part_certificate_is_not_a_proof_of_the_whole() {
    let c = Case::new("shard_cert_part", false);
    c.part(0, 2, &[]);
    let e = c.certcheck(&c.path("n2-part0.cert")).unwrap_err();
    assert!(e.contains("shard"), "{e}");
}

#[test]
fn incomplete_or_inconsistent_sets_are_refused() {
    let c = Case::new("shard_refused", true);
    let parts: Vec<String> = (0..3).map(|k| c.part(k, 3, &[])).collect();
    let ok = c.merge("ok", &parts).verdict_json();
    assert_eq!(ok["verdict"], "safe", "{ok}");
    // A missing part, a duplicated one.
    c.merge("m", &parts[..2])
        .assert_code(2)
        .assert_stderr("shard 2/3 missing");
    c.merge(
        "d",
        &[
            parts[0].clone(),
            parts[1].clone(),
            parts[1].clone(),
            parts[2].clone(),
        ],
    )
    .assert_code(2)
    .assert_stderr("shard 1/3 is given twice");
    // A part of another run (other settings), and of another split.
    let other = {
        let run = c.verify("other", &["--shard", "2/3", "--max-gap", "0.05"]);
        write(&c.dir, "other.json", &run.stdout)
    };
    c.merge("f", &[parts[0].clone(), parts[1].clone(), other])
        .assert_code(2)
        .assert_stderr("fingerprint");
    let half = c.part(1, 2, &[]);
    c.merge("h", &[parts[0].clone(), half])
        .assert_code(2)
        .assert_stderr("parts");
    // A regions file that is not the part's.
    std::fs::write(c.path("n3-part1.jsonl"), "{\"cube\":0,\"pattern\":[]}\n").unwrap();
    let r = c.merge("r", &parts);
    r.assert_code(2).assert_stderr("lines");
    // A summary that is not one, and one of an unsharded run.
    let junk = write(&c.dir, "junk.json", "{\"verdict\": ");
    c.merge("j", &[junk])
        .assert_code(2)
        .assert_stderr("junk.json:1:");
    let plain = write(&c.dir, "plain.json", &c.verify("plain", &[]).stdout);
    c.merge("p", &[plain])
        .assert_code(2)
        .assert_stderr("--shard K/N");
    assert!(
        !c.dir.join("m").exists(),
        "a refused merge wrote its folder"
    );
}

#[test]
fn a_part_cut_by_its_limit_is_never_merged_into_safe() {
    let c = Case::new("shard_incomplete", false);
    let mut parts: Vec<String> = (0..2).map(|k| c.part(k, 2, &[])).collect();
    // Part 1 cut by its limit (the search and the decisions stop at once): it is not a proof of
    // its part, and the merge says so.
    parts[1] = c.part(1, 2, &["--timeout", "0.000001"]);
    let cut: Value = serde_json::from_str(&std::fs::read_to_string(&parts[1]).unwrap()).unwrap();
    assert_eq!(cut["shard"]["complete"], false, "{cut}");
    assert_ne!(cut["verdict"], "safe", "{cut}");
    let m = c.merge("cut", &parts).verdict_json();
    assert_ne!(m["verdict"], "safe", "{m}");
    assert!(m["reason"].as_str().unwrap().contains("1/2"), "{m}");
    // Summaries edited to say `safe` without regions: the completion flag still counts.
    let edit = |path: &str, name: &str| {
        let mut v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        v["verdict"] = "safe".into();
        v["regions"]["certain"] = 0.into();
        v["regions"]["uncertain"] = 0.into();
        write(&c.dir, name, &v.to_string())
    };
    let edited = [edit(&parts[0], "e0.json"), edit(&parts[1], "e1.json")];
    let m = c.merge("edited", &edited).verdict_json();
    assert_eq!(m["verdict"], "unknown", "{m}");
}

#[test]
fn bad_shard_arguments_exit_2() {
    let c = Case::new("shard_args", false);
    for bad in ["2/2", "1/0", "x/2", "1", "-1/2", "1/2/3"] {
        c.verify("bad", &[&format!("--shard={bad}")])
            .assert_code(2)
            .assert_stderr("error: --shard: shard");
    }
    let vnnlib = write(&c.dir, "p.vnnlib", "(declare-const X_0 Real)\n(declare-const X_1 Real)\n(declare-const Y_0 Real)\n(declare-const Y_1 Real)\n(assert (<= X_0 1))\n(assert (>= X_0 0))\n(assert (<= X_1 1))\n(assert (>= X_1 0))\n(assert (<= Y_0 0))\n");
    Cmd::new(&[
        "verify", "--net", &c.net, "--vnnlib", &vnnlib, "--shard", "0/2",
    ])
    .run()
    .assert_code(2)
    .assert_stderr("--shard");
    Cmd::new(&["merge", &c.path("out")]).run().assert_code(2);
}

/// `tools/shards-local.sh`: the batch scheduler examples' commands as background processes.
#[test]
fn the_local_shards_script_runs_the_parts_and_merges() {
    let c = Case::new("shard_script", false);
    let single = c.verify("single", &[]).verdict_json();
    let [f, x, m] = &c.files;
    let script = common::repo_file("tools/shards-local.sh");
    let run = |args: &[&str]| {
        let out = std::process::Command::new("bash")
            .arg(&script)
            .args(args)
            .env("DLGUARD", env!("CARGO_BIN_EXE_dlguard"))
            .output()
            .expect("bash runs");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let out = c.path("script");
    let (code, err) = run(&[
        "--jobs",
        "2",
        "--certificate",
        "4",
        &out,
        "--net",
        &c.net,
        "--spec",
        f,
        "--fixed",
        x,
        "--mapping",
        m,
        "--all-regions",
    ]);
    assert_eq!(code, Some(1), "{err}");
    let merged: Value = serde_json::from_str(
        &std::fs::read_to_string(c.dir.join("script/merged/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(counts(&merged), counts(&single));
    assert_eq!(
        canonical(&c.dir.join("script/merged/regions.jsonl")),
        canonical(&c.dir.join("single.jsonl"))
    );
    c.certcheck(&c.path("script/merged/certificate.cert"))
        .unwrap();
    // A part that fails with bad input stops the script with its status, before any merge.
    let (code, err) = run(&["2", &c.path("bad"), "--net", &c.net, "--spec", f]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("part 0/2") && err.contains("--mapping"),
        "{err}"
    );
    assert!(!c.dir.join("bad/merged").exists());
}
