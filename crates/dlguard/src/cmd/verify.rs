//! `dlguard verify`: network verification.
//!
//! Reads an ONNX network and a VNN-LIB property (the unsafe set), runs the exact star-set
//! search (`nnv`) and prints `sat` with a counterexample in VNN-COMP's format, `unsat`, or
//! `unknown`. The specification source is one enum so further formats (NCubeV's
//! formula/fixed/mapping, dL formulas) can be added as more variants.

use super::{read_file, CmdResult, Failure};
use nnv::{Mode, Options, Outcome, Progress, Region, Settings, Verdict};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering::Relaxed;
use std::sync::Mutex;
use std::time::Duration;

#[derive(clap::Args)]
pub struct Args {
    /// The network (ONNX).
    #[arg(long, value_name = "NET.onnx")]
    pub net: PathBuf,
    /// The property in VNN-LIB 1.0 (its assertions describe the unsafe set).
    #[arg(long, value_name = "PROP.vnnlib")]
    pub vnnlib: Option<PathBuf>,
    /// Give up after this many seconds and answer `unknown`.
    #[arg(long, value_name = "S")]
    pub timeout: Option<f64>,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Enumerate every region containing a counterexample instead of stopping at the first.
    #[arg(long)]
    pub all_regions: bool,
    /// Write regions as JSON lines to this file (streamed while searching).
    #[arg(long, value_name = "OUT.jsonl")]
    pub regions: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// LP backend: `microlp` (direct) or `good_lp` (microlp through good_lp, the reference).
    #[arg(long, value_enum, default_value_t = LpBackend::Microlp)]
    pub lp: LpBackend,
    /// Search setting overrides, e.g. `overapprox=false,sample_first=0` (see nnv::Settings).
    #[arg(long, value_name = "NAME=VALUE,...")]
    pub setting: Option<String>,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum LpBackend {
    Microlp,
    GoodLp,
}

/// Where the specification comes from.
enum SpecSource<'a> {
    VnnLib(&'a Path),
}

fn load_spec(src: SpecSource) -> Result<nnv::Spec, Failure> {
    match src {
        SpecSource::VnnLib(path) => {
            let text = read_file(path)?;
            Ok(nnv::vnnlib::parse(&path.display().to_string(), &text)?)
        }
    }
}

fn format_f64(v: f64) -> String {
    // Rust's shortest round-trip representation; exact for the dyadic witness inputs.
    format!("{v:?}")
}

pub fn run(args: Args) -> CmdResult {
    let mut settings = Settings::default();
    if let Some(s) = &args.setting {
        settings
            .apply_overrides(s)
            .map_err(|e| Failure::input(format!("error: --setting: {e}")))?;
    }
    let timeout = match args.timeout {
        Some(t) if t.is_finite() && t >= 0.0 => Some(Duration::from_secs_f64(t)),
        Some(t) => {
            return Err(Failure::input(format!(
                "error: --timeout {t}: need seconds >= 0"
            )))
        }
        None => None,
    };
    let net = nn::onnx::load(&args.net)
        .map_err(|e| Failure::input(format!("error: {}: {e}", args.net.display())))?;
    let source = match &args.vnnlib {
        Some(p) => SpecSource::VnnLib(p),
        None => {
            return Err(Failure::input(
                "error: a property is required (--vnnlib PROP.vnnlib)",
            ))
        }
    };
    let spec = load_spec(source)?;
    let options = Options {
        mode: if args.all_regions {
            Mode::AllRegions
        } else {
            Mode::FirstCounterexample
        },
        threads: args.threads,
        timeout,
        settings,
    };
    let writer = match &args.regions {
        Some(p) => Some(Mutex::new(std::io::BufWriter::new(
            std::fs::File::create(p).map_err(|e| {
                Failure::input(format!("error: cannot create {}: {e}", p.display()))
            })?,
        ))),
        None => None,
    };
    let write_error = Mutex::new(None::<String>);
    let on_region = |r: Region| {
        if let Some(w) = &writer {
            let line = serde_json::to_string(&r).expect("regions serialise");
            let mut w = w.lock().expect("lock");
            if let Err(e) = writeln!(w, "{line}") {
                write_error
                    .lock()
                    .expect("lock")
                    .get_or_insert(e.to_string());
            }
        }
    };
    let progress = Progress::default();
    let show_bar = !args.quiet && std::io::stderr().is_terminal();
    let done = std::sync::atomic::AtomicBool::new(false);
    let outcome = std::thread::scope(|scope| {
        if show_bar {
            scope.spawn(|| draw_progress(&progress, &done));
        }
        let r = nnv::verify(
            &net,
            &spec,
            &options,
            match args.lp {
                LpBackend::Microlp => &nnv::lp::MicroLp as &dyn nnv::lp::LpSolver,
                LpBackend::GoodLp => &nnv::lp::GoodLp,
            },
            &progress,
            &on_region,
        );
        done.store(true, Relaxed);
        r
    })
    .map_err(|e| Failure::input(format!("error: {e}")))?;
    if let Some(w) = writer {
        w.into_inner()
            .expect("lock")
            .flush()
            .map_err(|e| Failure::input(format!("error: writing regions: {e}")))?;
    }
    if let Some(e) = write_error.into_inner().expect("lock") {
        return Err(Failure::input(format!("error: writing regions: {e}")));
    }
    print_outcome(&outcome, args.json);
    Ok(0)
}

fn draw_progress(progress: &Progress, done: &std::sync::atomic::AtomicBool) {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
            .expect("valid template"),
    );
    while !done.load(Relaxed) {
        bar.set_message(format!(
            "regions {} (+{} uncertain) | branches open {} | branches {} | LPs {}",
            progress.regions_certain.load(Relaxed),
            progress.regions_uncertain.load(Relaxed),
            progress.open.load(Relaxed),
            progress.branches.load(Relaxed),
            progress.lps.load(Relaxed),
        ));
        bar.tick();
        std::thread::sleep(Duration::from_millis(100));
    }
    bar.finish_and_clear();
}

fn print_outcome(o: &Outcome, json: bool) {
    let cex = o.counterexample.as_ref().map(|c| {
        (
            c.input
                .iter()
                .map(nnv::region::to_f64)
                .collect::<Vec<f64>>(),
            c.output
                .iter()
                .map(nnv::region::to_f64)
                .collect::<Vec<f64>>(),
        )
    });
    if json {
        let mut obj = serde_json::json!({
            "verdict": o.verdict.as_str(),
            "time_s": o.time_s,
            "branches": o.branches,
            "lps": o.lps,
            "regions": {"certain": o.regions_certain, "uncertain": o.regions_uncertain},
            "counterexample": cex.as_ref().map(|(x, y)| serde_json::json!({"input": x, "output": y})),
        });
        if let Verdict::Unknown(reason) = &o.verdict {
            obj["reason"] = serde_json::Value::String(reason.clone());
        }
        println!("{obj}");
        return;
    }
    println!("{}", o.verdict.as_str());
    if let Some((x, y)) = cex {
        let mut parts: Vec<String> = x
            .iter()
            .enumerate()
            .map(|(i, v)| format!("(X_{i} {})", format_f64(*v)))
            .collect();
        parts.extend(
            y.iter()
                .enumerate()
                .map(|(j, v)| format!("(Y_{j} {})", format_f64(*v))),
        );
        println!("({})", parts.join("\n "));
    }
    if let Verdict::Unknown(reason) = &o.verdict {
        eprintln!("unknown: {reason}");
    }
}
