//! `dlguard train`: DQN training of a highway Q-network (crate `rl`) and its ONNX export.

use super::{load_model, read_file, CmdResult, Failure};
use rl::TrainConfig;
use shield::{ActionMonitor, MonitorConstants};
use std::path::{Path, PathBuf};

mod sweep;
pub use sweep::best_run;
mod verify_loop;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard train --config configs/train/improved.toml --out nets/improved.onnx\n  dlguard train --config configs/train/verified.toml --verify-loop --out nets/verified.onnx\n  dlguard train --config configs/train/improved.toml --out /tmp/s.onnx --shielded --json\n\nBeside OUT it writes OUT-stem.csv (log: one row per periodic evaluation), OUT-stem.png\n(learning curve: eval reward on top; eval crash rate thick, training crash rate thin) and\nOUT-stem.toml (the configuration actually used, seed and steps included)."
)]
pub struct Args {
    /// The training configuration (TOML; see configs/train/).
    #[arg(long)]
    pub config: PathBuf,
    /// Where the best network goes (ONNX: input [1,25], Gemm/Relu, 3 Q-values).
    #[arg(long)]
    pub out: PathBuf,
    /// Overrides the configuration's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Overrides the configuration's number of environment steps.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Train through the JSC shield: the agent's actions pass through the ModelPlex monitor.
    #[arg(long)]
    pub shielded: bool,
    /// Another run's CSV log to draw beside this one in the PNG (e.g. shielded vs unshielded).
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// The model whose "ABZ/NN controller step" entry gives the monitor (default: bundled).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Verification-guided training: alternate training, all-regions verification against the
    /// configuration's `[verify_loop]` property and learning from the regions, until the
    /// verdict is `safe` (exit 0, with OUT.cert) or the rounds run out (exit 1, OUT.regions.jsonl).
    #[arg(long, conflicts_with_all = ["shielded", "compare"])]
    pub verify_loop: bool,
    /// With --verify-loop: overrides the configuration's `max_rounds`.
    #[arg(long, requires = "verify_loop")]
    pub rounds: Option<usize>,
    /// A seed sweep: one training run per seed (`A..B`, half-open, or `A,B,C`), each writing
    /// OUT-stem-seedS.onnx and its log, plot and configuration beside it; overrides --seed.
    #[arg(long, value_name = "SEEDS", conflicts_with_all = ["verify_loop", "seed", "compare"])]
    pub seeds: Option<String>,
    /// With --seeds: run only the K-th of N parts of the sweep (seed number i when
    /// i mod N = K, 0-based); `dlguard merge` combines the parts' `--json` summaries.
    #[arg(long, value_name = "K/N", requires = "seeds")]
    pub shard: Option<String>,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `OUT` with its extension replaced (nets/improved.onnx -> nets/improved.csv).
/// `--out` names a file whose directory exists (it is created) and takes new files: checked by
/// writing and removing a probe file there, so that a bad path fails in a second, not after the
/// training run.
fn check_writable(out: &Path) -> Result<(), Failure> {
    if out.is_dir() {
        return Err(Failure::input(format!(
            "error: --out {} is a directory; name the .onnx file to write",
            out.display()
        )));
    }
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| {
        Failure::input(format!(
            "error: --out: cannot create {}: {e}",
            dir.display()
        ))
    })?;
    let probe = dir.join(format!(".dlguard-write-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| {
        Failure::input(format!(
            "error: --out: cannot write in {}: {e}",
            dir.display()
        ))
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn beside(out: &Path, ext: &str) -> PathBuf {
    out.with_extension(ext)
}

fn failure(e: rl::TrainError) -> Failure {
    match e {
        rl::TrainError::Config(_) => Failure::input(format!("error: {e}")),
        _ => Failure {
            code: 1,
            message: format!("error: {e}"),
        },
    }
}

pub fn run(args: Args) -> CmdResult {
    let src = read_file(&args.config)?;
    let mut cfg = TrainConfig::parse(&args.config.display().to_string(), &src)
        .map_err(|d| Failure::input(d.render()))?;
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(n) = args.steps {
        if n == 0 {
            return Err(Failure::input("error: --steps must be positive"));
        }
        cfg.steps = n;
    }
    if args.out.extension().and_then(|e| e.to_str()) != Some("onnx") {
        return Err(Failure::input(format!(
            "error: --out must name an .onnx file, got {}",
            args.out.display()
        )));
    }
    // Before training (which takes minutes): the output must be writable.
    check_writable(&args.out)?;
    let compare = match &args.compare {
        Some(p) => Some(rl::log::read_csv(p).map_err(|e| Failure::input(format!("error: {e}")))?),
        None => None,
    };
    let archive = load_model(args.model.as_deref())?;
    let entry = super::nn_controller_entry(&archive)?;
    // The speed bounds of `dlguard evaluate`'s default (the simulator's soft clip overshoots).
    let monitor =
        ActionMonitor::from_entry(entry, MonitorConstants::paper(cfg.eval.b_min), (-0.5, 40.5))
            .map_err(|e| Failure::input(format!("error: {e}")))?;
    if args.verify_loop {
        return verify_loop::run(&args, &cfg, &monitor);
    }
    if let Some(list) = &args.seeds {
        return sweep::run(&args, &cfg, &monitor, list);
    }
    let summary = train_one(&args, &cfg, &monitor, &args.out, compare.as_deref())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary).expect("json"));
    }
    Ok(0)
}

/// One training run with `cfg` (its seed included), the network written to `out` and the log,
/// plot and used configuration beside it; returns the `--json` summary (and prints the text
/// report unless `--json`).
fn train_one(
    args: &Args,
    cfg: &TrainConfig,
    monitor: &ActionMonitor,
    out: &Path,
    compare: Option<&[rl::LogRow]>,
) -> Result<serde_json::Value, Failure> {
    let opts = rl::TrainOptions {
        shielded: args.shielded,
        progress: !args.json,
    };
    let outcome = rl::train(cfg, monitor, &opts).map_err(failure)?;

    let write_err = |p: &Path, e: std::io::Error| Failure {
        code: 1,
        message: format!("error: cannot write {}: {e}", p.display()),
    };
    nn::onnx::save(&outcome.best.network, out, nn::onnx::ExportPrecision::F32)
        .map_err(|e| write_err(out, e))?;
    let csv = beside(out, "csv");
    rl::log::write_csv(&csv, &outcome.log).map_err(failure)?;
    let png = beside(out, "png");
    let stem = |p: &Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| p.display().to_string())
    };
    let this = stem(out);
    let other = args.compare.as_deref().map(stem).unwrap_or_default();
    let mut runs: Vec<(&str, &[rl::LogRow])> = vec![(&this, &outcome.log)];
    if let Some(c) = compare {
        runs.push((&other, c));
    }
    rl::plot::learning_curve(&png, &runs).map_err(failure)?;
    let used = beside(out, "toml");
    let header = format!(
        "# The configuration of {} (from {}{}).\n",
        out.display(),
        args.config.display(),
        if args.shielded { ", --shielded" } else { "" }
    );
    std::fs::write(&used, header + &cfg.to_toml()).map_err(|e| write_err(&used, e))?;

    let b = &outcome.best;
    let steps_per_s = outcome.steps as f64 / outcome.time_s;
    let train_crash_rate = if outcome.train_episodes == 0 {
        0.0
    } else {
        outcome.train_crashes as f64 / outcome.train_episodes as f64
    };
    let j = serde_json::json!({
        "steps": outcome.steps,
        "time_s": outcome.time_s,
        "steps_per_s": steps_per_s,
        "best_step": b.step,
        "best_eval_reward": b.eval.reward_mean,
        "best_eval_crash_rate": b.eval.crash_rate,
        "last_eval_reward": outcome.last.eval.reward_mean,
        "last_eval_crash_rate": outcome.last.eval.crash_rate,
        "train_episodes": outcome.train_episodes,
        "train_crash_rate": train_crash_rate,
        "shield_interventions": outcome.shield_interventions,
        "shielded": args.shielded,
        "eval_controller": if args.shielded { "shield" } else { "nn" },
        "seed": cfg.seed,
        "hidden": cfg.network.hidden,
        "out": out,
        "log": csv,
        "plot": png,
        "config_used": used,
    });
    if !args.json {
        println!(
            "trained {} steps in {:.1}s ({:.0} steps/s), seed {}{}",
            outcome.steps,
            outcome.time_s,
            steps_per_s,
            cfg.seed,
            if args.shielded { ", shielded" } else { "" }
        );
        println!(
            "best at step {}: eval reward {:.2} ± {:.2}, crash rate {:.1}% ({} episodes)",
            b.step,
            b.eval.reward_mean,
            b.eval.reward_std,
            100.0 * b.eval.crash_rate,
            b.eval.episodes
        );
        println!(
            "training episodes: {}, crash rate {:.1}%, shield interventions {}",
            outcome.train_episodes,
            100.0 * train_crash_rate,
            outcome.shield_interventions
        );
        println!(
            "wrote {}, {}, {}, {}",
            out.display(),
            csv.display(),
            png.display(),
            used.display()
        );
    }
    Ok(j)
}
