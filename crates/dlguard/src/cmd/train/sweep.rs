//! `dlguard train --seeds LIST [--shard K/N]`: a seed sweep, one training run per seed, and its
//! parts. Seed number `i` of the list belongs to part `i mod N` (`nnv::shard::Shard`, the one
//! definition of a part), so the parts are fixed by the list, not by timing; `dlguard merge`
//! puts the parts' runs back in list order.

use super::{train_one, Args};
use crate::cmd::{CmdResult, Failure};
use nnv::shard::Shard;
use rl::TrainConfig;
use shield::ActionMonitor;
use std::path::PathBuf;

/// The most seeds one sweep takes (a typo like `0..10000000` is refused, not started).
pub const MAX_SEEDS: usize = 100_000;

/// The seeds of `--seeds`: `A..B` (half-open, as Rust ranges) or a comma-separated list; no
/// seed twice, at least one.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    let bad = |why: &str| format!("--seeds {text:?}: {why} (expected A..B or A,B,C)");
    let num = |t: &str| {
        t.trim()
            .parse::<u64>()
            .map_err(|_| bad(&format!("{:?} is not a non-negative integer", t.trim())))
    };
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        let (a, b) = (num(a)?, num(b)?);
        if a >= b {
            return Err(bad("the range is empty"));
        }
        if b - a > MAX_SEEDS as u64 {
            return Err(bad(&format!("more than {MAX_SEEDS} seeds")));
        }
        (a..b).collect()
    } else {
        text.split(',').map(num).collect::<Result<_, _>>()?
    };
    if seeds.len() > MAX_SEEDS {
        return Err(bad(&format!("more than {MAX_SEEDS} seeds")));
    }
    let mut seen = std::collections::HashSet::new();
    if let Some(d) = seeds.iter().find(|s| !seen.insert(**s)) {
        return Err(bad(&format!("seed {d} is given twice")));
    }
    Ok(seeds)
}

/// Where seed `seed`'s network goes: `OUT-stem-seedS.onnx` beside `out` (whose folder
/// `train` has checked is writable).
fn seed_out(out: &std::path::Path, seed: u64) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    out.with_file_name(format!("{stem}-seed{seed}.onnx"))
}

/// What makes two sweeps the same run: the configuration as used (its seed cleared), the
/// options that change training, the model text and the seed list.
fn fingerprint(args: &Args, cfg: &TrainConfig, seeds: &[u64]) -> Result<String, Failure> {
    let mut c = cfg.clone();
    c.seed = 0;
    let model = match &args.model {
        Some(p) => crate::cmd::read_file(p)?,
        None => crate::cmd::BUNDLED_MODEL.to_string(),
    };
    let seeds: Vec<String> = seeds.iter().map(u64::to_string).collect();
    Ok(nnv::merge::fingerprint(&[
        b"dlguard-train-sweep-1",
        c.to_toml().as_bytes(),
        format!("shielded={}", args.shielded).as_bytes(),
        model.as_bytes(),
        seeds.join(",").as_bytes(),
    ]))
}

pub fn run(args: &Args, cfg: &TrainConfig, monitor: &ActionMonitor, list: &str) -> CmdResult {
    let seeds = parse_seeds(list).map_err(|e| Failure::input(format!("error: {e}")))?;
    let shard = Shard::parse_flag(args.shard.as_deref())
        .map_err(|e| Failure::input(format!("error: {e}")))?;
    let part = shard.unwrap_or(Shard::WHOLE);
    let fingerprint = fingerprint(args, cfg, &seeds)?;
    let mine: Vec<(usize, u64)> = seeds
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| part.covers(*i))
        .collect();
    let mut runs = Vec::with_capacity(mine.len());
    for &(i, seed) in &mine {
        let mut c = cfg.clone();
        c.seed = seed;
        let mut j = train_one(args, &c, monitor, &seed_out(&args.out, seed), None)?;
        j["sweep_index"] = serde_json::json!(i);
        runs.push(j);
    }
    if args.json {
        let mut v = serde_json::json!({
            "seeds": seeds,
            "runs": runs,
            "best": best_run(&runs),
        });
        if let Some(shard) = shard {
            v["shard"] = serde_json::json!({
                "kind": "train",
                "index": shard.index,
                "count": shard.count,
                "items": seeds.len(),
                "covered": shard.covered(seeds.len()),
                "complete": true,
                "certain_patterns": [],
                "fingerprint": fingerprint,
            });
        }
        println!("{}", serde_json::to_string_pretty(&v).expect("json"));
    }
    Ok(0)
}

/// The index (into `runs`) of the best run as the training's own selection ranks checkpoints:
/// the lowest evaluation crash rate, then the highest evaluation reward, then the earliest in
/// the list. `None` for no run.
pub fn best_run(runs: &[serde_json::Value]) -> Option<usize> {
    let key = |r: &serde_json::Value| {
        (
            r["best_eval_crash_rate"].as_f64().unwrap_or(f64::INFINITY),
            r["best_eval_reward"].as_f64().unwrap_or(f64::NEG_INFINITY),
        )
    };
    (0..runs.len()).reduce(|b, i| {
        let (cb, rb) = key(&runs[b]);
        let (ci, ri) = key(&runs[i]);
        if ci < cb || (ci == cb && ri > rb) {
            i
        } else {
            b
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_as_ranges_and_lists() {
        assert_eq!(parse_seeds("0..4"), Ok(vec![0, 1, 2, 3]));
        assert_eq!(parse_seeds("7, 3,5"), Ok(vec![7, 3, 5]));
        assert_eq!(parse_seeds("9"), Ok(vec![9]));
        for bad in [
            "",
            "4..4",
            "5..2",
            "a..3",
            "1,,2",
            "1,2,1",
            "-1",
            "0..1000001",
        ] {
            assert!(parse_seeds(bad).is_err(), "{bad:?} accepted");
        }
        assert!(parse_seeds("1,2,1")
            .unwrap_err()
            .contains("seed 1 is given twice"));
    }

    #[test]
    fn the_best_run_is_safest_then_best_rewarded_then_first() {
        let r =
            |c: f64, w: f64| serde_json::json!({"best_eval_crash_rate": c, "best_eval_reward": w});
        assert_eq!(best_run(&[]), None);
        assert_eq!(
            best_run(&[r(0.1, 30.0), r(0.0, 20.0), r(0.0, 25.0)]),
            Some(2)
        );
        assert_eq!(best_run(&[r(0.0, 25.0), r(0.0, 25.0)]), Some(0));
    }
}
