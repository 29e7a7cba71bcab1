//! `dlguard reproduce`: the paper's tables and figures on a fresh clone, as an HTML report.

use super::{CmdResult, Failure};
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard reproduce --quick\n  dlguard reproduce --out paper --paper-nets ../shared/abz25/nets\n\nRun from the repository root. Every number in DIR/index.html names the dlguard command that\nproduced it; DIR/results.json has them all, DIR/report.md the same as Markdown. Exit status 0\nwhen every step reproduced, 3 when one failed (the report says which)."
)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "reproduce-out")]
    pub out: PathBuf,
    /// Only the improved network (about a minute; the first network's verification takes
    /// minutes).
    #[arg(long)]
    pub quick: bool,
    /// The artifact's networks (highspeed-rew-1-adjusted.onnx, nn_small_improved-ld-adjusted.onnx)
    /// instead of the project's own nets/first.onnx and nets/improved.onnx.
    #[arg(long, value_name = "DIR")]
    pub paper_nets: Option<PathBuf>,
    /// Print the results as JSON instead of the summary.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> CmdResult {
    let root = std::env::current_dir()
        .map_err(|e| Failure::input(format!("error: no working directory: {e}")))?;
    if !root.join("models/highway/abz25.kyx").is_file() {
        return Err(Failure::input(
            "error: run dlguard reproduce from the repository root (models/highway/abz25.kyx not found)",
        ));
    }
    let exe = std::env::current_exe()
        .map_err(|e| Failure::input(format!("error: cannot find the dlguard binary: {e}")))?;
    let out = if args.out.is_absolute() {
        args.out.clone()
    } else {
        root.join(&args.out)
    };
    let opts = reproduce::Options {
        exe,
        root,
        out: out.clone(),
        quick: args.quick,
        paper_nets: args.paper_nets.clone(),
    };
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    if args.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let started = std::time::Instant::now();
    let progress = |m: &str| {
        bar.set_message(format!("[{:>5.1} s] {m}", started.elapsed().as_secs_f64()));
    };
    let run =
        reproduce::run(&opts, &progress).map_err(|e| Failure::input(format!("error: {e}")))?;
    bar.finish_and_clear();
    reproduce::report::write(&run, &out).map_err(|e| Failure::input(format!("error: {e}")))?;
    let failed: Vec<&str> = run
        .steps
        .iter()
        .filter(|s| !s.ok)
        .map(|s| s.title.as_str())
        .collect();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&run).expect("json"));
    } else {
        println!(
            "{} steps in {:.1} s, {} failed{}",
            run.steps.len(),
            run.total_s,
            failed.len(),
            if failed.is_empty() {
                String::new()
            } else {
                format!(": {}", failed.join("; "))
            }
        );
        println!("report: {}", out.join("index.html").display());
    }
    Ok(if failed.is_empty() { 0 } else { 3 })
}
