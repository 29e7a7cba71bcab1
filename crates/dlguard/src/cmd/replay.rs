//! `dlguard replay`: every certain counterexample region of a verification run replayed in the
//! simulator (the paper's crash counts and Euler crashes).

use super::{load_model, CmdResult, Failure};
use rayon::prelude::*;
use replay::input::{check_line, Line};
use replay::{ReplayConfig, ReplayController, Replayer, Summary};
use shield::EvalEnv;
use std::io::{BufRead, Write};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EnvArg {
    /// IDM traffic, the ego's actions -5 / 0 / +5 (the artifact's default).
    Default,
    /// The artifact's weak ego brake: IDM traffic, the ego's actions -3 / 0 / +5.
    WeakBrake,
    /// The artifact's braking traffic: every other car brakes at -5 m/s² down to 1 m/s, the
    /// ego's brake is -Bmin.
    Braking,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    /// The network alone.
    Nn,
    /// Always brake.
    Brake,
    /// The VeriPhy-style monitor with braking fallback.
    Monitor,
    /// The JSC shield.
    Shield,
}

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard verify --net NET.onnx --spec ../shared/abz25/spec/formula-var-cars-arbitrary-cars \\\n      --fixed ../shared/abz25/spec/fixed-bmin --mapping ../shared/abz25/spec/mapping --all-regions --regions R.jsonl\n  dlguard replay --net NET.onnx --regions R.jsonl --env braking --json\n  dlguard replay --net NET.onnx --regions R.jsonl --samples-per-region 10 --out replays.jsonl\n\nEvery line of the regions file is checked first (dimensions, the witness's exact activation\npattern on this network, the simulator's observation space); a bad line is an error naming it\n(exit 2). Regions that are not certain are skipped and counted by status in the summary."
)]
pub struct Args {
    /// The network the regions were computed for (ONNX, 25 inputs, 3 Q-values).
    #[arg(long)]
    pub net: PathBuf,
    /// Regions JSONL of `dlguard verify --regions` (linear or polynomial specification).
    #[arg(long)]
    pub regions: PathBuf,
    /// The environment the scenes are seeded into.
    #[arg(long, value_enum, default_value = "default")]
    pub env: EnvArg,
    /// Who drives the ego car (always-brake runs as well, for the Euler check).
    #[arg(long, value_enum, default_value = "nn")]
    pub controller: ControllerArg,
    /// Simulation frequency in Hz.
    #[arg(long, default_value_t = 15)]
    pub sim_freq: u32,
    /// Extra points per region, drawn inside its exact polytope (hit-and-run, each exactly
    /// checked) and replayed: a crash fraction per region.
    #[arg(long, default_value_t = 0)]
    pub samples_per_region: usize,
    /// Monitor and shield with the margin for the simulator's Euler integration.
    #[arg(long)]
    pub euler_margin: bool,
    /// Run in the ABZ-spec physics with the exact integrator and the car ahead braking at Bmax
    /// (the dL model's dynamics) instead of highway-env's; witnesses with speeds outside
    /// [0, V] are skipped (counted).
    #[arg(long)]
    pub spec_physics: bool,
    /// Bmin: the ego's brake in braking traffic, and the monitors' constant.
    #[arg(long, default_value_t = 5.0)]
    pub bmin: f64,
    /// Seed of the scenes' random streams and of the sampling walks (each region adds a hash of
    /// its witness, so results do not depend on the order of the file).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Per-region results as JSON lines.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Draw the figures into DIR (PNG and SVG): the first crash's trajectory, the first Euler
    /// crash at the simulation frequency and at 100 Hz, and maps of the regions by the action the
    /// network takes.
    #[arg(long, value_name = "DIR")]
    pub figures: Option<PathBuf>,
    /// The model (default: the bundled models/highway/abz25.kyx).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Replay only part K of N (0-based) of the regions file: the lines whose index (0-based)
    /// is K modulo N (every line is still checked). A region's seed and samples depend on its
    /// witness, not on its place in the run, so the parts' results are the whole run's;
    /// `dlguard merge OUT PARTS...` sums the summaries and puts the `--out` lines back in file
    /// order. Not with --figures.
    #[arg(long, value_name = "K/N", conflicts_with = "figures")]
    pub shard: Option<String>,
}

/// The Euler-crash figure's search when no witness gives one: sampled points of the first regions.
const EULER_SEARCH_REGIONS: usize = 400;
const EULER_SEARCH_POINTS: usize = 5;

/// The most sampled points per region a run accepts.
const MAX_SAMPLES: usize = 10_000;

pub fn run(args: Args) -> CmdResult {
    if !(args.bmin.is_finite() && args.bmin > 0.0 && args.bmin <= 5.0) {
        return Err(Failure::input(format!(
            "error: --bmin must be in (0, 5] (Bmin <= Bmax = 5), got {}",
            args.bmin
        )));
    }
    if args.sim_freq == 0 || args.sim_freq > 10_000 {
        return Err(Failure::input(format!(
            "error: --sim-freq {}: need 1 to 10000 Hz",
            args.sim_freq
        )));
    }
    if args.samples_per_region > MAX_SAMPLES {
        return Err(Failure::input(format!(
            "error: --samples-per-region {}: at most {MAX_SAMPLES}",
            args.samples_per_region
        )));
    }
    let shard = nnv::shard::Shard::parse_flag(args.shard.as_deref())
        .map_err(|e| Failure::input(format!("error: {e}")))?;
    let started = std::time::Instant::now();
    let archive = load_model(args.model.as_deref())?;
    let entry = super::nn_controller_entry(&archive)?;
    let net = nn::onnx::load(&args.net)
        .map_err(|e| Failure::input(format!("error: {}: {e}", args.net.display())))?;
    let out = match &args.out {
        Some(p) => Some(std::io::BufWriter::new(std::fs::File::create(p).map_err(
            |e| Failure::input(format!("error: cannot write {}: {e}", p.display())),
        )?)),
        None => None,
    };
    let cfg = ReplayConfig {
        env: match args.env {
            EnvArg::Default => EvalEnv::Idm,
            EnvArg::WeakBrake => EvalEnv::WeakBrake,
            EnvArg::Braking => EvalEnv::Braking,
        },
        controller: match args.controller {
            ControllerArg::Nn => ReplayController::Nn,
            ControllerArg::Brake => ReplayController::Brake,
            ControllerArg::Monitor => ReplayController::Monitor,
            ControllerArg::Shield => ReplayController::Shield,
        },
        sim_freq: args.sim_freq,
        samples_per_region: args.samples_per_region,
        seed: args.seed,
        b_min: args.bmin,
        euler_margin: args.euler_margin,
        invariant_speeds: (-0.5, 40.5),
        spec_physics: args.spec_physics,
    };
    let replayer =
        Replayer::new(&net, entry, cfg).map_err(|e| Failure::input(format!("error: {e}")))?;

    // Pass 1: every line checked before anything is replayed.
    let regions_path = args.regions.display().to_string();
    let file = std::fs::File::open(&args.regions)
        .map_err(|e| Failure::input(format!("error: cannot read {regions_path}: {e}")))?;
    let mut texts = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line
            .map_err(|e| Failure::input(format!("error: {regions_path}: line {}: {e}", i + 1)))?;
        texts.push(line);
    }
    let checked: Vec<Result<Line, replay::input::InputError>> = texts
        .par_iter()
        .enumerate()
        .map(|(i, t)| check_line(&net, i + 1, t))
        .collect();
    let fingerprint = shard.map(|_| fingerprint(&args, &texts)).transpose()?;
    let items = texts.len();
    drop(texts);
    let part = shard.unwrap_or(nnv::shard::Shard::WHOLE);
    let mut summary = Summary::default();
    let mut todo = Vec::new();
    for (i, c) in checked.into_iter().enumerate() {
        let c = c.map_err(|e| Failure::input(format!("error: {regions_path}: {e}")))?;
        if !part.covers(i) {
            continue;
        }
        summary.regions += 1;
        match c {
            Line::Replay(r) => todo.push(*r),
            Line::Skip(status) => summary.skip(status),
        }
    }

    // Pass 2: the replays, in parallel; the results are in file order.
    let bar = indicatif::ProgressBar::new(todo.len() as u64);
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    if args.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let results: Vec<_> = todo
        .par_iter()
        .map(|r| {
            let res = replayer.replay(r);
            bar.inc(1);
            res
        })
        .collect();
    bar.finish_and_clear();
    let mut out = out;
    let mut out_lines = 0u64;
    let mut reports = Vec::with_capacity(todo.len());
    for (r, res) in todo.iter().zip(results) {
        let rep = res
            .map_err(|e| Failure::input(format!("error: {regions_path}: line {}: {e}", r.line)))?;
        let Some(rep) = rep else {
            summary.skip_because(replay::SKIP_SPEED_OUTSIDE_SPEC);
            continue;
        };
        summary.add(&rep);
        if let Some(w) = out.as_mut() {
            let line = serde_json::to_string(&rep).expect("json");
            writeln!(w, "{line}").map_err(|e| Failure::input(format!("error: writing: {e}")))?;
            out_lines += 1;
        }
        reports.push((r, rep));
    }
    if let Some(mut w) = out {
        w.flush()
            .map_err(|e| Failure::input(format!("error: writing: {e}")))?;
    }
    let drawn = match &args.figures {
        Some(dir) => draw_figures(dir, &net, &replayer, &todo, &reports, &args)?,
        None => Vec::new(),
    };
    summary.time_s = started.elapsed().as_secs_f64();
    if args.json {
        let mut v = serde_json::to_value(&summary).expect("json");
        v["env"] = serde_json::to_value(replayer.config().env).expect("json");
        v["controller"] = serde_json::to_value(replayer.config().controller).expect("json");
        v["sim_freq"] = serde_json::json!(args.sim_freq);
        v["euler_margin"] = serde_json::json!(args.euler_margin);
        v["spec_physics"] = serde_json::json!(args.spec_physics);
        v["figures"] = serde_json::json!(drawn);
        if let (Some(shard), Some(fp)) = (shard, &fingerprint) {
            v["shard"] = serde_json::json!({
                "kind": "replay",
                "index": shard.index,
                "count": shard.count,
                "items": items,
                "covered": shard.covered(items),
                "complete": true,
                "certain_patterns": [],
                "fingerprint": fp,
                "out": args.out.as_ref().map(|p| serde_json::json!({"path": p.display().to_string(), "lines": out_lines})),
            });
        }
        println!("{}", serde_json::to_string_pretty(&v).expect("json"));
    } else {
        let pct = |k: usize| {
            if summary.replayed == 0 {
                0.0
            } else {
                100.0 * k as f64 / summary.replayed as f64
            }
        };
        println!(
            "{} regions: {} replayed, skipped {:?}",
            summary.regions, summary.replayed, summary.skipped
        );
        println!(
            "{:?} crashes: {} ({:.1} %), of which {} remain at 1000 Hz",
            replayer.config().controller,
            summary.crashes,
            pct(summary.crashes),
            summary.nn_crash_persists_1000hz
        );
        println!(
            "always-brake crashes: {} ({:.1} %), Euler crashes (gone at 1000 Hz): {}",
            summary.brake_crashes,
            pct(summary.brake_crashes),
            summary.euler_crashes
        );
        println!(
            "inside the Euler-margin invariant: {} regions, always-brake crashes there: {}",
            summary.inside_euler_invariant, summary.brake_crashes_inside_euler_invariant
        );
        if args.samples_per_region > 0 {
            println!(
                "samples: {} drawn ({} rejected by the exact check), {} crashed",
                summary.samples_drawn, summary.samples_rejected, summary.samples_crashed
            );
        }
        for f in &drawn {
            println!("figure {f}");
        }
        println!("time {:.2} s", summary.time_s);
    }
    Ok(0)
}

/// A replay part's fingerprint: the network's and the regions file's bytes, the model, and
/// every option that changes a result.
fn fingerprint(args: &Args, lines: &[String]) -> Result<String, Failure> {
    let net = std::fs::read(&args.net)
        .map_err(|e| Failure::input(format!("error: cannot read {}: {e}", args.net.display())))?;
    let model = match &args.model {
        Some(p) => super::read_file(p)?,
        None => super::BUNDLED_MODEL.to_string(),
    };
    let options = format!(
        "{:?}|{:?}|{}|{}|{}|{}|{}|{}",
        args.env,
        args.controller,
        args.sim_freq,
        args.samples_per_region,
        args.euler_margin,
        args.spec_physics,
        args.bmin.to_bits(),
        args.seed
    );
    let regions = lines.join("\n");
    Ok(nnv::merge::fingerprint(&[
        b"dlguard-replay-1",
        &net,
        regions.as_bytes(),
        model.as_bytes(),
        options.as_bytes(),
    ]))
}

/// The replay's figures; returns the files written.
fn draw_figures(
    dir: &std::path::Path,
    net: &nn::Network,
    replayer: &Replayer,
    todo: &[replay::input::CheckedRegion],
    reports: &[(&replay::input::CheckedRegion, replay::RegionReplay)],
    args: &Args,
) -> Result<Vec<String>, Failure> {
    use replay::plots;
    std::fs::create_dir_all(dir)
        .map_err(|e| Failure::input(format!("error: cannot create {}: {e}", dir.display())))?;
    let fail = |e: String| Failure::input(format!("error: {e}"));
    let mut written = Vec::new();
    let mut save = |figs: &[figures::Figure], name: &str| -> Result<(), Failure> {
        let (png, svg) = figures::save_stacked(figs, dir, name).map_err(|e| fail(e.to_string()))?;
        written.push(png.display().to_string());
        written.push(svg.display().to_string());
        Ok(())
    };
    let controller = replayer.config().controller;
    let f = args.sim_freq;
    if let Some((r, rep)) = reports.iter().find(|(_, rep)| rep.crashed) {
        let frames = replayer
            .trajectory(controller, f, replayer.seed_of(r), &r.seed_observation)
            .map_err(|e| fail(e.to_string()))?;
        let who = match controller {
            ReplayController::Nn => "the network",
            ReplayController::Brake => "always-brake",
            ReplayController::Monitor => "the monitored network",
            ReplayController::Shield => "the shielded network",
        };
        let title = format!(
            "Crash of {who} from region {} (line {}), {f} Hz",
            rep.region, r.line
        );
        save(
            &[plots::crash_trajectory(&frames, &title)],
            "crash-trajectory",
        )?;
    } else {
        eprintln!("note: no crash to draw");
    }
    // An Euler crash: at a witness if there is one, else at points sampled inside the regions.
    let mut euler: Option<(usize, u64, [f64; 25], &str)> = reports
        .iter()
        .find(|(_, rep)| rep.euler.as_ref().is_some_and(|e| e.euler_crash))
        .map(|(r, _)| (r.line, replayer.seed_of(r), r.seed_observation, "witness"));
    if euler.is_none() {
        let brake_crash = |seed: u64, obs: &[f64; 25], freq: u32| {
            replayer
                .episode(ReplayController::Brake, freq, seed, obs)
                .map(|c| c.is_some())
                .unwrap_or(false)
        };
        'search: for r in todo.iter().take(EULER_SEARCH_REGIONS) {
            let seed = replayer.seed_of(r);
            for p in replay::sample::hit_and_run(net, r, EULER_SEARCH_POINTS, seed).points {
                if brake_crash(seed, &p, f) && !brake_crash(seed, &p, 100) {
                    euler = Some((r.line, seed, p, "sampled point"));
                    break 'search;
                }
            }
        }
    }
    if let Some((line, seed, obs, what)) = euler {
        let coarse = replayer
            .trajectory(ReplayController::Brake, f, seed, &obs)
            .map_err(|e| fail(e.to_string()))?;
        let fine = replayer
            .trajectory(ReplayController::Brake, 100, seed, &obs)
            .map_err(|e| fail(e.to_string()))?;
        let a = format!("{f} Hz");
        let figs = plots::euler_crash(
            &[(a.as_str(), &coarse), ("100 Hz", &fine)],
            &format!("Euler crash: always-brake from the region of line {line} ({what})"),
        );
        save(&figs, "euler-crash")?;
    } else {
        eprintln!("note: no Euler crash to draw (none at the witnesses or at sampled points)");
    }
    if !todo.is_empty() {
        let what = args
            .net
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "the network".into());
        let [gap, speeds] = plots::region_maps(net, todo, &what);
        save(&[gap], "region-map-gap")?;
        save(&[speeds], "region-map-speeds")?;
    }
    Ok(written)
}
