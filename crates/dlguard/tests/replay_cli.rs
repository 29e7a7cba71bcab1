//! `dlguard replay` end to end: the summary and JSONL on a fixture, and every bad input an
//! exit-status-2 error that names its line.

mod common;

use common::{
    dlguard, read_json_lines, repo_text, scratch, write, Cmd, Run, FIRST_NET, IMPROVED_NET,
    REGIONS_FIXTURE,
};

fn fixture() -> String {
    repo_text(REGIONS_FIXTURE)
}

/// `dlguard replay --net nets/improved.onnx --regions REGIONS EXTRA`.
fn replay(regions: &str, extra: &[&str]) -> Run {
    Cmd::new(&["replay", "--net", IMPROVED_NET, "--regions", regions])
        .args(extra)
        .run()
}

#[test]
fn summary_and_lines_account_for_every_region() {
    let mut text = fixture();
    // An uncertain region (no witness) is skipped and counted, never dropped silently.
    let first = text.lines().next().unwrap().to_string();
    let mut v: serde_json::Value = serde_json::from_str(&first).unwrap();
    v["status"] = "uncertain".into();
    v["witness_input_exact"] = serde_json::Value::Null;
    text.push_str(&v.to_string());
    text.push('\n');
    let dir = scratch("summary");
    let regions = write(&dir, "ok.jsonl", &text);
    let o = dir.join("replays.jsonl").display().to_string();
    let s = replay(
        &regions,
        &["--json", "--out", &o, "--samples-per-region", "3"],
    )
    .assert_code(0)
    .json();
    assert_eq!(s["regions"], 13);
    assert_eq!(s["replayed"], 12);
    assert_eq!(s["skipped"]["uncertain"], 1);
    assert_eq!(s["crashes"], 6, "{s}");
    assert_eq!(s["brake_crashes"], 3, "{s}");
    assert_eq!(s["euler_crashes"], 2, "{s}");
    assert_eq!(s["samples_drawn"], 36, "{s}");
    let lines = read_json_lines(&o);
    assert_eq!(lines.len(), 12);
    let crashed = lines.iter().filter(|l| l["crashed"] == true).count();
    assert_eq!(crashed, 6);
    for l in &lines {
        for key in ["region", "crashed", "crash_step", "brake_crashed", "euler"] {
            assert!(l.get(key).is_some(), "{key} missing in {l}");
        }
    }
}

/// Runs replay on `text` and expects exit 2 with a message naming `line` and containing `what`.
fn refused(name: &str, text: &str, line: usize, what: &str) {
    let regions = write(&scratch(name), name, text);
    let r = replay(&regions, &[]);
    r.assert_code(2)
        .assert_stderr(&format!("line {line}:"))
        .assert_stderr(what);
    assert!(r.stdout.is_empty(), "{name}: no summary on bad input");
}

fn edit_line(k: usize, f: impl Fn(&mut serde_json::Value)) -> String {
    fixture()
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i + 1 == k {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                f(&mut v);
                v.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn bad_regions_files_are_refused_naming_the_line() {
    let text = fixture();
    // A truncated last line.
    let cut = &text[..text.len() - 200];
    refused("truncated.jsonl", cut, 12, "truncated");
    // Another network's dimensions.
    let wide = edit_line(4, |v| {
        for row in v["A"].as_array_mut().unwrap() {
            row.as_array_mut().unwrap().pop();
        }
    });
    refused("dims.jsonl", &wide, 4, "another network");
    // A witness outside the observation space (presence 1/2).
    let outside = edit_line(5, |v| v["witness_input_exact"][0] = "1/2".into());
    refused("outside.jsonl", &outside, 5, "observation space");
    // A witness beyond the normalised box.
    let far = edit_line(6, |v| v["witness_input_exact"][1] = "3/2".into());
    refused("far.jsonl", &far, 6, "observation space");
    // The activation pattern of another network.
    let flipped = edit_line(2, |v| {
        let p = &mut v["pattern"][0][0];
        *p = (1 - p.as_i64().unwrap()).into();
    });
    refused("pattern.jsonl", &flipped, 2, "activation pattern");
    // A line that is not a region at all, and an empty line in the middle.
    refused(
        "garbage.jsonl",
        &format!("{text}not json\n"),
        13,
        "not a region record",
    );
    let gap = text.replacen('\n', "\n\n", 1);
    refused("empty.jsonl", &gap, 2, "empty line");
    // A certain region without its witness.
    let bare = edit_line(3, |v| v["witness_input_exact"] = serde_json::Value::Null);
    refused("bare.jsonl", &bare, 3, "without witness");
}

#[test]
fn regions_of_another_network_are_refused() {
    let regions = write(&scratch("other"), "other.jsonl", &fixture());
    let r = dlguard(&["replay", "--net", FIRST_NET, "--regions", &regions]);
    let err = &r.assert_code(2).stderr;
    assert!(
        err.contains("line 1:") && err.contains("another network"),
        "{err}"
    );
}

#[test]
fn bad_flags_are_refused() {
    let regions = write(&scratch("flags"), "flags.jsonl", &fixture());
    for extra in [
        &["--sim-freq", "0"][..],
        &["--bmin", "7"],
        &["--samples-per-region", "100000"],
    ] {
        replay(&regions, extra).assert_code(2);
    }
}

/// `replay --shard K/N` parts merged by `dlguard merge`: the single run's summary (times aside)
/// and its `--out` lines byte for byte; a missing part and a bad shard exit 2.
#[test]
fn sharded_replays_merge_into_the_single_run() {
    let dir = scratch("replay_shard");
    let regions = write(&dir, "r.jsonl", &fixture());
    let path = |f: &str| dir.join(f).display().to_string();
    let common = ["--json", "--samples-per-region", "2"];
    let single = replay(
        &regions,
        &[&common[..], &["--out", &path("single.jsonl")]].concat(),
    )
    .assert_code(0)
    .json();
    for n in [2usize, 3, 5] {
        let mut parts = Vec::new();
        for k in 0..n {
            let (shard, out) = (format!("{k}/{n}"), path(&format!("n{n}-{k}.jsonl")));
            let run = replay(
                &regions,
                &[&common[..], &["--out", &out, "--shard", &shard]].concat(),
            );
            run.assert_code(0);
            parts.push(write(&dir, &format!("n{n}-{k}.json"), &run.stdout));
        }
        let merged = Cmd::new(&["merge", "--json", &path(&format!("m{n}"))])
            .args(&parts)
            .run()
            .assert_code(0)
            .json();
        for (k, v) in single.as_object().unwrap() {
            if k != "time_s" {
                assert_eq!(&merged[k], v, "{n} parts: `{k}`");
            }
        }
        assert_eq!(
            std::fs::read(path(&format!("m{n}/replays.jsonl"))).unwrap(),
            std::fs::read(path("single.jsonl")).unwrap(),
            "{n} parts"
        );
        Cmd::new(&["merge", &path("missing")])
            .args(&parts[1..])
            .run()
            .assert_code(2)
            .assert_stderr(&format!("shard 0/{n} missing"));
    }
    replay(&regions, &["--shard", "2/2"])
        .assert_code(2)
        .assert_stderr("--shard");
    replay(&regions, &["--shard", "0/2", "--figures", &path("figs")]).assert_code(2);
}
