//! `dlguard replay` end to end: the summary and JSONL on a fixture, and every bad input an
//! exit-status-2 error that names its line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

fn fixture() -> String {
    std::fs::read_to_string(repo("crates/replay/tests/data/improved-regions.jsonl")).unwrap()
}

fn dlguard(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .args(args)
        .current_dir(repo(""))
        .output()
        .expect("run dlguard")
}

fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dlguard-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn replay(regions: &Path, extra: &[&str]) -> Output {
    let r = regions.display().to_string();
    let mut args = vec!["replay", "--net", "nets/improved.onnx", "--regions", &r];
    args.extend_from_slice(extra);
    dlguard(&args)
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
    let regions = scratch("ok.jsonl", &text);
    let out_path = regions.with_file_name("replays.jsonl");
    let o = out_path.display().to_string();
    let r = replay(
        &regions,
        &["--json", "--out", &o, "--samples-per-region", "3"],
    );
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(s["regions"], 13);
    assert_eq!(s["replayed"], 12);
    assert_eq!(s["skipped"]["uncertain"], 1);
    assert_eq!(s["crashes"], 6, "{s}");
    assert_eq!(s["brake_crashes"], 3, "{s}");
    assert_eq!(s["euler_crashes"], 2, "{s}");
    assert_eq!(s["samples_drawn"], 36, "{s}");
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&out_path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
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
    let regions = scratch(name, text);
    let r = replay(&regions, &[]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{name}: {err}");
    assert!(err.contains(&format!("line {line}:")), "{name}: {err}");
    assert!(err.contains(what), "{name}: `{what}` not in {err}");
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
    let regions = scratch("other.jsonl", &fixture());
    let r = dlguard(&[
        "replay",
        "--net",
        "nets/first.onnx",
        "--regions",
        &regions.display().to_string(),
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("line 1:") && err.contains("another network"),
        "{err}"
    );
}

#[test]
fn bad_flags_are_refused() {
    let regions = scratch("flags.jsonl", &fixture());
    for extra in [
        &["--sim-freq", "0"][..],
        &["--bmin", "7"],
        &["--samples-per-region", "100000"],
    ] {
        let r = replay(&regions, extra);
        assert_eq!(r.status.code(), Some(2), "{extra:?}");
    }
}
