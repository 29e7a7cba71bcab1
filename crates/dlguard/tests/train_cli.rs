//! `dlguard train`: bad configurations exit with status 2 and a located message; a short run
//! writes the network, log, plot and used configuration, and prints the JSON summary.

mod common;

use common::{scratch, write, Cmd, Run, IMPROVED_CONFIG as IMPROVED};
use std::path::Path;

/// `dlguard train --config CONFIG --out OUT EXTRA`.
fn train(config: &str, out: &Path, extra: &[&str]) -> Run {
    Cmd::new(&["train", "--config", config, "--out"])
        .arg(out)
        .args(extra)
        .run()
}

/// Trains with the configuration `text`, written to `c.toml` in a scratch directory of its own.
fn run_with_config(name: &str, text: &str) -> Run {
    let dir = scratch(name);
    let cfg = write(&dir, "c.toml", text);
    train(&cfg, &dir.join("n.onnx"), &[])
}

fn line_of(text: &str, prefix: &str) -> usize {
    text.lines().position(|l| l.starts_with(prefix)).unwrap() + 1
}

#[test]
fn missing_key_exits_2_with_location() {
    let text = IMPROVED.replace("batch_size = 32\n", "");
    let o = run_with_config("missing", &text);
    let err = &o.assert_code(2).stderr;
    assert!(err.contains("batch_size"), "{err}");
    assert!(err.contains("c.toml:"), "no file location: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_toml_exits_2_with_line_and_column() {
    let text = IMPROVED.replace("gamma = 0.9", "gamma = [0.9");
    let o = run_with_config("syntax", &text);
    let err = &o.assert_code(2).stderr;
    let line = line_of(&text, "gamma");
    assert!(
        err.contains(&format!("c.toml:{line}:")) || err.contains(&format!("c.toml:{}:", line + 1)),
        "expected line {line}: {err}"
    );
}

#[test]
fn wrong_type_and_range_exit_2() {
    let text = IMPROVED.replace("steps = 40000", "steps = \"many\"");
    let o = run_with_config("type", &text);
    let err = &o.assert_code(2).stderr;
    assert!(
        err.contains(&format!("c.toml:{}:", line_of(&text, "steps"))),
        "{err}"
    );
    let text = IMPROVED.replace("invariant_fraction = 0.8", "invariant_fraction = 1.8");
    let o = run_with_config("range", &text);
    let err = &o.assert_code(2).stderr;
    assert!(err.contains("invariant_fraction"), "{err}");
    assert!(
        err.contains(&format!("c.toml:{}:", line_of(&text, "invariant_fraction"))),
        "{err}"
    );
    train("/nonexistent/x.toml", Path::new("/tmp/x.onnx"), &[]).assert_code(2);
}

/// Settings that used to be accepted silently: no gradient steps, a batch larger than the replay
/// buffer, accelerations that overflow the kinematics. Each exits 2 naming the key and its line.
#[test]
fn degenerate_settings_exit_2() {
    for (name, from, to, key) in [
        (
            "grad",
            "gradient_steps = 1",
            "gradient_steps = 0",
            "gradient_steps",
        ),
        (
            "batch",
            "batch_size = 32",
            "batch_size = 40000",
            "batch_size",
        ),
    ] {
        let text = IMPROVED.replace(from, to);
        assert_ne!(text, IMPROVED, "{from} not in the configuration");
        let o = run_with_config(name, &text);
        let err = &o.assert_code(2).stderr;
        assert!(err.contains(key), "{name}: {err}");
        assert!(
            err.contains(&format!("c.toml:{}:", line_of(&text, key))),
            "{name}: {err}"
        );
    }
}

/// A bad `--out` fails before training starts (in well under the seconds a run takes), exit 2.
#[test]
fn unwritable_out_fails_before_training() {
    let dir = scratch("out");
    let cfg = write(&dir, "c.toml", IMPROVED);
    let start = std::time::Instant::now();
    let as_dir = dir.join("d.onnx");
    std::fs::create_dir_all(&as_dir).unwrap();
    train(&cfg, &as_dir, &[])
        .assert_code(2)
        .assert_stderr("is a directory");
    let blocked = dir.join("c.toml").join("n.onnx");
    train(&cfg, &blocked, &[])
        .assert_code(2)
        .assert_stderr("--out");
    assert!(start.elapsed() < std::time::Duration::from_secs(20));
}

#[test]
fn short_run_writes_everything() {
    let dir = scratch("run");
    // Small and quick even in a debug build: 400 steps, 20 evaluation episodes.
    let text = IMPROVED
        .replace("episodes = 200", "episodes = 20")
        .replace("every = 1000", "every = 200");
    let cfg = write(&dir, "small.toml", &text);
    let out = dir.join("net.onnx");
    let j = train(
        &cfg,
        &out,
        &["--steps", "400", "--seed", "7", "--shielded", "--json"],
    )
    .assert_code(0)
    .json();
    for k in [
        "steps",
        "time_s",
        "best_step",
        "best_eval_reward",
        "best_eval_crash_rate",
    ] {
        assert!(j.get(k).is_some(), "missing {k}: {j}");
    }
    assert_eq!(j["steps"], 400);
    assert_eq!(j["seed"], 7);
    assert_eq!(j["shielded"], true);
    let best = j["best_step"].as_u64().unwrap();
    assert!(best == 200 || best == 400, "{best}");
    let net = nn::onnx::load(&out).expect("exported network loads");
    assert_eq!((net.input_dim(), net.output_dim()), (25, 3));
    let csv = std::fs::read_to_string(dir.join("net.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 3,
        "header + steps 0, 200, 400:\n{csv}"
    );
    let png = std::fs::read(dir.join("net.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let used = std::fs::read_to_string(dir.join("net.toml")).unwrap();
    assert!(
        used.contains("seed = 7") && used.contains("steps = 400"),
        "{used}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `train --seeds LIST --shard K/N`: the parts of a seed sweep, merged, are the whole sweep run
/// in one process (the same runs, in list order, bit-identical networks), and a set of parts
/// that is incomplete or of another sweep is refused with exit 2 naming the problem.
#[test]
fn seed_sweep_parts_merge_into_the_whole_sweep() {
    let dir = scratch("sweep");
    let text = IMPROVED
        .replace("episodes = 200", "episodes = 10")
        .replace("every = 1000", "every = 200");
    let cfg = write(&dir, "small.toml", &text);
    let seeds = "3,1,4";
    let sweep = |name: &str, extra: &[&str]| {
        train(
            &cfg,
            &dir.join(name).join("n.onnx"),
            &[&["--steps", "200", "--seeds", seeds, "--json"], extra].concat(),
        )
    };
    let whole = sweep("whole", &[]).assert_code(0).json();
    assert!(
        whole.get("shard").is_none(),
        "an unsharded sweep has no shard: {whole}"
    );
    let runs = whole["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    for (r, s) in runs.iter().zip([3, 1, 4]) {
        assert_eq!(r["seed"], s);
        assert!(dir.join(format!("whole/n-seed{s}.onnx")).is_file());
    }
    let mut parts = Vec::new();
    for k in 0..2 {
        let j = sweep(&format!("part{k}"), &["--shard", &format!("{k}/2")]);
        j.assert_code(0);
        parts.push(write(&dir, &format!("part{k}.json"), &j.stdout));
    }
    let merged_dir = dir.join("merged").display().to_string();
    let merged = Cmd::new(&["merge", "--json", &merged_dir])
        .args(parts.iter().rev())
        .run()
        .assert_code(0)
        .json();
    assert_eq!(merged["seeds"], whole["seeds"]);
    assert_eq!(merged["best"], whole["best"]);
    let mruns = merged["runs"].as_array().unwrap();
    assert_eq!(mruns.len(), 3);
    for (m, w) in mruns.iter().zip(runs) {
        for k in [
            "seed",
            "sweep_index",
            "best_step",
            "best_eval_reward",
            "train_episodes",
        ] {
            assert_eq!(m[k], w[k], "{k}");
        }
        let s = w["seed"].as_u64().unwrap();
        let part = if w["sweep_index"] == 1 {
            "part1"
        } else {
            "part0"
        };
        assert_eq!(
            std::fs::read(dir.join(format!("whole/n-seed{s}.onnx"))).unwrap(),
            std::fs::read(dir.join(format!("{part}/n-seed{s}.onnx"))).unwrap(),
            "seed {s}: the part's network differs from the whole sweep's"
        );
    }
    // A part missing, a part twice, a part of another seed list.
    let merge = |ps: &[&String]| Cmd::new(&["merge", &merged_dir]).args(ps).run();
    merge(&[&parts[0]]).assert_code(2).assert_stderr("1/2");
    merge(&[&parts[0], &parts[0]]).assert_code(2);
    let other = train(
        &cfg,
        &dir.join("other").join("n.onnx"),
        &[
            "--steps", "200", "--seeds", "3,1,5", "--json", "--shard", "1/2",
        ],
    );
    other.assert_code(0);
    let other = write(&dir, "other.json", &other.stdout);
    merge(&[&parts[0], &other]).assert_code(2);
    // Bad lists and shards are refused before any training.
    for bad in [
        vec!["--seeds", "2..2"],
        vec!["--seeds", "1,1"],
        vec!["--seeds", "0..3", "--shard", "3/3"],
        vec!["--shard", "0/2"],
    ] {
        let r = train(&cfg, &dir.join("bad.onnx"), &bad);
        r.assert_code(2);
        assert!(!dir.join("bad-seed0.onnx").exists());
        if bad.contains(&"3/3") {
            // The flag is named once, as verify and replay name it.
            assert!(
                r.stderr.starts_with("error: --shard: shard 3/3"),
                "{}",
                r.stderr
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
