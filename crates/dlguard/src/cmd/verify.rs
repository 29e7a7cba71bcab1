//! `dlguard verify`: network verification.
//!
//! Reads an ONNX network and a VNN-LIB property (the unsafe set), runs the exact star-set
//! search (`nnv`) and prints `sat` with a counterexample in VNN-COMP's format, `unsat`, or
//! `unknown`; with `--spec`/`--spec-kyx` a polynomial property (`nnv::poly`) answered `safe`,
//! `unsafe` or `unknown`. Exit status: 0 holds (`unsat`/`safe`), 1 counterexample
//! (`sat`/`unsafe`), 3 undecided, 2 bad input.

use super::{read_file, seconds, CmdResult, Failure};
use nnv::{Mode, Options, Outcome, Progress, Region, Verdict};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering::Relaxed;
use std::sync::Mutex;
use std::time::Duration;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard verify --net ../shared/vnncomp/rl_benchmarks/onnx/cartpole.onnx \\\n      --vnnlib ../shared/vnncomp/rl_benchmarks/vnnlib/cartpole_case_safe_14.vnnlib\n  dlguard verify --net ../shared/abz25/nets/nn_small_improved-ld-adjusted.onnx \\\n      --spec ../shared/abz25/spec/formula-var-cars-2cars --fixed ../shared/abz25/spec/fixed \\\n      --mapping ../shared/abz25/spec/mapping --all-regions --regions regions.jsonl --json\n  dlguard verify --net NET.onnx --spec-kyx monitor.kyx --entry \"ABZ/NN controller step monitor\" \\\n      --fixed ../shared/abz25/spec/fixed-bmin --mapping ../shared/abz25/spec/mapping\n  dlguard verify --net NET.onnx --vnnlib P.vnnlib --setting overapprox=false --lp microlp\n\nExit status: 0 safe (unsat), 1 unsafe (sat: a counterexample re-checked exactly), 3 unknown,\nvacuous (the property's unsafe set is empty) or uncertified (certify=false), 2 bad input."
)]
pub struct Args {
    /// The network (ONNX).
    #[arg(long, value_name = "NET.onnx")]
    pub net: PathBuf,
    /// The property in VNN-LIB 1.0 (its assertions describe the unsafe set).
    #[arg(long, value_name = "PROP.vnnlib")]
    pub vnnlib: Option<PathBuf>,
    /// Give up after this many seconds and answer `unknown` (default one hour; the paper's
    /// first network takes about 3 minutes with all regions). With a polynomial spec it bounds
    /// the whole run: the region enumeration stops at 75 % of it so that the leaves found so far
    /// are still decided, leaves still undecided then are written as `uncertain` (`"decided_by":
    /// "timeout"`, with the pattern but without the polytope it determines:
    /// `"polytope_omitted": true`), and the verdict is `unknown`, or `unsafe` if a certain
    /// region was found.
    #[arg(long, value_name = "S", default_value_t = 3600.0)]
    pub timeout: f64,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Enumerate every region containing a counterexample instead of stopping at the first.
    #[arg(long)]
    pub all_regions: bool,
    /// Write regions as JSON lines to this file (streamed while searching; a region of a
    /// 25-input network takes about 100 KB with its polytope, so all-regions runs on the paper's
    /// networks write hundreds of MB; the size is reported at the end).
    #[arg(long, value_name = "OUT.jsonl")]
    pub regions: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// LP backend: `dense` (the warm-started dense dual simplex, fastest), `microlp` (the library
    /// solver, cross-check) or `good-lp` (microlp through good_lp, the reference).
    #[arg(long, value_enum, default_value_t = LpBackend::Dense)]
    pub lp: LpBackend,
    /// Search setting overrides, e.g. `overapprox=false,sample_first=0` (see nnv::Settings).
    /// Polynomial properties start from `exact_leaves=false` unless `--certificate` is given:
    /// their exact decisions refute thin leaves anyway, and in the engine it costs more
    /// (improved ABZ network, all regions, with a certificate: 21.8 s instead of 18.8 s), but
    /// only a refutation in the engine goes into the certificate (there it leaves 4,919 open
    /// regions instead of 5,339, and none on a safe network).
    #[arg(long, value_name = "NAME=VALUE,...")]
    pub setting: Option<String>,
    /// A polynomial property in NCubeV's formula format (`pre -> post`; needs --fixed and
    /// --mapping). Every counterexample region is enumerated and decided exactly.
    #[arg(long, value_name = "FORMULA", conflicts_with_all = ["vnnlib", "spec_kyx"])]
    pub spec: Option<PathBuf>,
    /// The property as the problem of a KeYmaera X archive entry (needs --entry and --mapping).
    #[arg(
        long,
        value_name = "FILE.kyx",
        conflicts_with = "vnnlib",
        requires = "entry"
    )]
    pub spec_kyx: Option<PathBuf>,
    /// The archive entry of --spec-kyx.
    #[arg(long, value_name = "NAME")]
    pub entry: Option<String>,
    /// NCubeV `fixed` file: constants and physical variables as expressions over NN inputs.
    #[arg(long, value_name = "FIXED")]
    pub fixed: Option<PathBuf>,
    /// NCubeV `mapping` file: which names are NN inputs and outputs.
    #[arg(long, value_name = "MAPPING")]
    pub mapping: Option<PathBuf>,
    /// Z3 limit per region, seconds (polynomial properties).
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub smt_timeout: f64,
    /// Relative relaxation gap at which tiles stop being refined (polynomial properties).
    #[arg(long, value_name = "FRACTION", default_value_t = 0.02)]
    pub max_gap: f64,
    /// Do not call Z3 (regions not decided cheaply stay uncertain).
    #[arg(long)]
    pub no_smt: bool,
    /// Verify the scores that a graph's trailing ArgMax ranks, instead of refusing the graph.
    /// A graph ending in ArgMax outputs an action index, not scores; its outputs `Y_j` (and the
    /// mapping's output names) mean the scores only with this flag, and the JSON then says
    /// `"network_output": "scores"`.
    #[arg(long)]
    pub scores: bool,
    /// Also write VNN-COMP's result file (VNN-LIB properties): `sat` with the witness as
    /// `((X_0 v) ... (Y_0 v) ...)`, `unsat` (certified only), `timeout` or `unknown`. The
    /// competition scripts in `vnncomp/` use it.
    // `requires` alone lets `--spec` through (clap skips the requirement when a conflicting
    // argument is present), so the polynomial properties are excluded by name too.
    #[arg(
        long,
        value_name = "RESULTS",
        requires = "vnnlib",
        conflicts_with_all = ["spec", "spec_kyx"]
    )]
    pub vnncomp_result: Option<PathBuf>,
    /// Write a proof certificate of an `unsat` verdict to this file (format in
    /// docs/certificate.md), to be checked by the independent `dlguard-certcheck NET PROP
    /// CERT`; with --all-regions, of a finished run whatever its verdict: every counterexample
    /// lies in one of its reported regions. Nothing is written for another verdict. Box
    /// contraction is off for such a run. With --spec (needs --fixed): of the finished run
    /// (`dlguard-certcheck NET FORMULA CERT --fixed F --mapping M`); its open regions are the
    /// leaves the engine did not refute (none for a `safe` the engine proved alone).
    #[arg(long, value_name = "CERT", conflicts_with = "spec_kyx")]
    pub certificate: Option<PathBuf>,
    /// Verify only part K of N (0-based, `0/4` .. `3/4`) of the run's work items (the engine's
    /// input groups: the skeleton's cubes, fixed by the network, the property and the settings,
    /// never by timing), for `dlguard merge` to combine (polynomial properties; docs/cluster.md).
    /// The JSON summary (`--json`) then has a `shard` object that the merge reads, naming the
    /// regions file and the certificate; a certificate of a part is not a proof of the whole.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
}

pub(crate) mod certificate;

/// The network file's bytes (read once: a certificate hashes the bytes that were verified).
fn read_network(args: &Args) -> Result<Vec<u8>, Failure> {
    std::fs::read(&args.net).map_err(|source| {
        let e = nn::onnx::OnnxError::Io {
            path: args.net.display().to_string(),
            source,
        };
        Failure::input(format!("error: {}: {e}", args.net.display()))
    })
}

/// The network as the property must read it: a graph ending in ArgMax is refused unless
/// `--scores` says that the property is about the scores before it (never silently).
fn network_from(args: &Args, bytes: &[u8]) -> Result<nn::Network, Failure> {
    let net = nn::onnx::from_bytes(bytes)
        .map_err(|e| Failure::input(format!("error: {}: {e}", args.net.display())))?;
    if let Some(why) =
        nnv::report::argmax_refusal(&net, &args.net.display().to_string(), args.scores)
    {
        return Err(Failure::input(format!("error: {why}")));
    }
    if net.argmax_stripped && !args.quiet && !args.json {
        eprintln!(
            "note: {}: verifying the {} scores before the graph's ArgMax (--scores)",
            args.net.display(),
            net.output_dim()
        );
    }
    Ok(net)
}

/// What the property's outputs refer to (for the JSON report).
fn network_output(net: &nn::Network) -> &'static str {
    nnv::report::network_output(net)
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum LpBackend {
    Dense,
    Microlp,
    GoodLp,
}

impl LpBackend {
    /// The solver behind the `--lp` choice.
    fn solver(self) -> &'static dyn nnv::lp::LpSolver {
        match self {
            LpBackend::Dense => &nnv::simplex::DenseSimplex,
            LpBackend::Microlp => &nnv::lp::MicroLp,
            LpBackend::GoodLp => &nnv::lp::GoodLp,
        }
    }
}

/// Where the specification comes from.
enum SpecSource<'a> {
    VnnLib(&'a Path),
}

/// The property and its text (which a certificate hashes).
fn load_spec(src: SpecSource) -> Result<(nnv::Spec, String), Failure> {
    match src {
        SpecSource::VnnLib(path) => {
            let text = read_file(path)?;
            let spec = nnv::vnnlib::parse(&path.display().to_string(), &text)?;
            Ok((spec, text))
        }
    }
}

fn format_f64(v: f64) -> String {
    // Rust's shortest round-trip representation; exact for the dyadic witness inputs.
    format!("{v:?}")
}

pub fn run(args: Args) -> CmdResult {
    let poly = args.spec.is_some() || args.spec_kyx.is_some();
    let mut settings = nnv::report::default_settings(poly, args.certificate.is_some());
    if let Some(s) = &args.setting {
        settings
            .apply_overrides(s)
            .map_err(|e| Failure::input(format!("error: --setting: {e}")))?;
    }
    let timeout = Some(seconds("--timeout", args.timeout)?);
    if poly {
        return verify_poly::run(&args, settings, timeout);
    }
    if args.shard.is_some() {
        return Err(Failure::input(
            "error: --shard: sharding is implemented for polynomial properties (--spec, --spec-kyx); a VNN-LIB run is one part",
        ));
    }
    let onnx = read_network(&args)?;
    let net = network_from(&args, &onnx)?;
    let source = match &args.vnnlib {
        Some(p) => SpecSource::VnnLib(p),
        None => {
            return Err(Failure::input(
                "error: a property is required (--vnnlib PROP.vnnlib, --spec FORMULA or --spec-kyx FILE.kyx)",
            ))
        }
    };
    let (spec, spec_text) = load_spec(source)?;
    let options = Options {
        mode: if args.all_regions {
            Mode::AllRegions
        } else {
            Mode::FirstCounterexample
        },
        threads: args.threads,
        timeout,
        settings,
        certificate: args.certificate.is_some(),
    };
    if args.certificate.is_some() {
        certificate::refuse_unless_supported(&net, &options.settings, &args.net)?;
    }
    let writer = RegionWriter::create(args.regions.as_deref())?;
    let on_region = |r: Region| writer.write(&r);
    let progress = Progress::default();
    let show_bar = !args.quiet && !args.json;
    let done = std::sync::atomic::AtomicBool::new(false);
    let outcome = std::thread::scope(|scope| {
        if show_bar {
            scope.spawn(|| draw_progress(&progress, &done));
        }
        let r = nnv::verify(
            &net,
            &spec,
            &options,
            args.lp.solver(),
            &progress,
            &on_region,
        );
        done.store(true, Relaxed);
        r
    })
    .map_err(|e| Failure::input(format!("error: {e}")))?;
    writer.finish(args.quiet || args.json)?;
    let written = match &args.certificate {
        Some(path) => certificate::write(
            &outcome,
            &net,
            (&onnx, spec_text.as_bytes()),
            path,
            !args.quiet && !args.json,
        )?,
        None => None,
    };
    print_outcome(&outcome, args.json, network_output(&net), written.as_ref());
    if let Some(path) = &args.vnncomp_result {
        std::fs::write(path, vnncomp_result(&outcome))
            .map_err(|e| Failure::input(format!("error: cannot write {}: {e}", path.display())))?;
    }
    Ok(verdict_exit_code(
        outcome.verdict.as_str(),
        outcome.certified,
    ))
}

/// The regions JSONL file (when asked for), shared by the worker threads: each region is one
/// line; the first write error is kept and reported by [`RegionWriter::finish`] (exit 2), so
/// no region is lost silently.
pub(crate) struct RegionWriter {
    out: Option<Mutex<std::io::BufWriter<std::fs::File>>>,
    error: Mutex<Option<String>>,
    /// Lines and bytes written (reported at the end: the file can get large).
    written: std::sync::atomic::AtomicU64,
    bytes: std::sync::atomic::AtomicU64,
    path: Option<PathBuf>,
}

impl RegionWriter {
    pub(crate) fn create(path: Option<&Path>) -> Result<RegionWriter, Failure> {
        let out = match path {
            Some(p) => Some(Mutex::new(std::io::BufWriter::new(
                std::fs::File::create(p).map_err(|e| {
                    Failure::input(format!("error: cannot create {}: {e}", p.display()))
                })?,
            ))),
            None => None,
        };
        Ok(RegionWriter {
            out,
            error: Mutex::new(None),
            written: Default::default(),
            bytes: Default::default(),
            path: path.map(Path::to_path_buf),
        })
    }

    pub(crate) fn write<T: serde::Serialize>(&self, region: &T) {
        if let Some(w) = &self.out {
            let line = serde_json::to_string(region).expect("regions serialise");
            let mut w = w.lock().expect("lock");
            self.written.fetch_add(1, Relaxed);
            self.bytes.fetch_add(line.len() as u64 + 1, Relaxed);
            if let Err(e) = writeln!(w, "{line}") {
                self.error
                    .lock()
                    .expect("lock")
                    .get_or_insert(e.to_string());
            }
        }
    }

    /// Lines written so far.
    pub(crate) fn lines(&self) -> u64 {
        self.written.load(Relaxed)
    }

    /// Flushes the file and, unless `quiet`, says how much was written.
    pub(crate) fn finish(self, quiet: bool) -> Result<(), Failure> {
        if let (Some(p), false) = (&self.path, quiet) {
            eprintln!(
                "regions: {} lines, {:.1} MB written to {}",
                self.written.load(Relaxed),
                self.bytes.load(Relaxed) as f64 / 1e6,
                p.display()
            );
        }
        if let Some(w) = self.out {
            w.into_inner()
                .expect("lock")
                .flush()
                .map_err(|e| Failure::input(format!("error: writing regions: {e}")))?;
        }
        match self.error.into_inner().expect("lock") {
            Some(e) => Err(Failure::input(format!("error: writing regions: {e}"))),
            None => Ok(()),
        }
    }
}

/// The exit status of a verdict (`nnv::report::verdict_exit_code`).
fn verdict_exit_code(verdict: &str, certified: bool) -> i32 {
    nnv::report::verdict_exit_code(verdict, certified)
}

/// Shows `message()` until `done`: a spinner on a terminal, else (logs, CI) a plain line every
/// [`PROGRESS_LINE_EVERY`], so that long runs are never silent.
fn report_progress(message: &dyn Fn() -> String, done: &std::sync::atomic::AtomicBool) {
    let start = std::time::Instant::now();
    if !std::io::stderr().is_terminal() {
        let mut next = PROGRESS_LINE_EVERY;
        while !done.load(Relaxed) {
            std::thread::sleep(Duration::from_millis(100));
            if start.elapsed() >= next {
                eprintln!("[{:.0} s] {}", start.elapsed().as_secs_f64(), message());
                next += PROGRESS_LINE_EVERY;
            }
        }
        return;
    }
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
            .expect("valid template"),
    );
    while !done.load(Relaxed) {
        bar.set_message(message());
        bar.tick();
        std::thread::sleep(Duration::from_millis(100));
    }
    bar.finish_and_clear();
}

/// How often a run whose stderr is not a terminal prints a progress line.
const PROGRESS_LINE_EVERY: Duration = Duration::from_secs(10);

/// VNN-COMP's result file for an outcome. `unsat` only when every prune was certified (an
/// uncertified one is `unknown`, never a claim); a vacuous property (no input satisfies the
/// input constraints) has no counterexample, so it is `unsat` too. The witness is the exact
/// counterexample rounded to the nearest `f64` per coordinate (the competition checks it in
/// floating point with its own tolerance), its outputs the exact outputs rounded.
fn vnncomp_result(o: &Outcome) -> String {
    match (&o.verdict, &o.counterexample) {
        (Verdict::Sat, Some(c)) => {
            let x = c.input.iter().enumerate().map(|(i, v)| ("X", i, v));
            let y = c.output.iter().enumerate().map(|(i, v)| ("Y", i, v));
            let rows: Vec<String> = x
                .chain(y)
                .map(|(n, i, v)| format!("({n}_{i} {})", format_f64(nnv::region::to_f64(v))))
                .collect();
            format!("sat\n({})\n", rows.join("\n "))
        }
        (Verdict::Unsat, _) if o.certified => "unsat\n".into(),
        (Verdict::Vacuous(_), _) => "unsat\n".into(),
        (Verdict::Unknown(r), _) if r == "timeout" => "timeout\n".into(),
        _ => "unknown\n".into(),
    }
}

fn draw_progress(progress: &Progress, done: &std::sync::atomic::AtomicBool) {
    report_progress(
        &|| {
            format!(
                "regions {} (+{} uncertain) | branches open {} | branches {} | LPs {}",
                progress.regions_certain.load(Relaxed),
                progress.regions_uncertain.load(Relaxed),
                progress.open.load(Relaxed),
                progress.branches.load(Relaxed),
                progress.lps.load(Relaxed),
            )
        },
        done,
    );
}

fn print_outcome(
    o: &Outcome,
    json: bool,
    network_output: &str,
    written: Option<&certificate::Written>,
) {
    let cex = nnv::report::counterexample_f64(o);
    if json {
        let mut obj = nnv::report::outcome_json(o, network_output);
        if let Some(w) = written {
            obj["certificate"] = serde_json::to_value(w).expect("serialises");
        }
        println!("{obj}");
        return;
    }
    if let Some(w) = written {
        eprintln!(
            "certificate: {} ({} bytes; {} nodes, {} leaves; written in {:.3} s)",
            w.path, w.bytes, w.nodes, w.leaves, w.write_s
        );
    }
    if o.verdict == Verdict::Unsat && !o.certified {
        println!("unsat (uncertified)");
        eprintln!(
            "note: certify=false: the prunes rest on float LP answers, not on checked certificates"
        );
    } else {
        println!("{}", o.verdict.as_str());
    }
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
    if let Verdict::Unknown(reason) | Verdict::Vacuous(reason) = &o.verdict {
        eprintln!("{}: {reason}", o.verdict.as_str());
    }
}

/// `verify --spec` / `--spec-kyx`: polynomial properties, every counterexample region.
pub(crate) mod verify_poly {
    use super::{network_output, read_file, Args, CmdResult, Failure};
    use nnv::poly::{PolyOptions, PolyProgress, PolyRegion, PolySpec};
    use nnv::report::PropertyError;
    use std::path::Path;
    use std::sync::atomic::Ordering::Relaxed;
    use std::time::Duration;

    fn required<'a>(p: &'a Option<std::path::PathBuf>, flag: &str) -> Result<&'a Path, Failure> {
        p.as_deref().ok_or_else(|| {
            Failure::input(format!("error: {flag} is required with --spec/--spec-kyx"))
        })
    }

    /// The property text and a display name: the NCubeV file, or the printed problem of the
    /// archive entry (KeYmaera X syntax is accepted by the NCubeV formula grammar).
    fn property(args: &Args) -> Result<(String, String), Failure> {
        if let Some(p) = &args.spec {
            return Ok((p.display().to_string(), read_file(p)?));
        }
        let path = args.spec_kyx.as_ref().expect("spec or spec_kyx");
        let name = args.entry.as_deref().expect("clap requires --entry");
        let text = read_file(path)?;
        let archive = logic::parse_archive(&path.display().to_string(), &text)?;
        let Some(entry) = archive.entries.iter().find(|e| e.name == name) else {
            let names: Vec<&str> = archive.entries.iter().map(|e| e.name.as_str()).collect();
            return Err(Failure::input(format!(
                "error: {}: no entry named \"{name}\" (entries: {})",
                path.display(),
                names.join(", ")
            )));
        };
        let problem = entry.expanded_problem().map_err(Failure::from)?;
        Ok((
            format!("{} (entry \"{name}\", problem as printed)", path.display()),
            logic::printer::print_formula(&problem),
        ))
    }

    /// The polynomial specification of NCubeV-style files (the formula given as text, so that
    /// an archive entry's printed problem reads the same way) and the bytes a certificate
    /// hashes (formula, fixed, mapping, NUL-separated). Warnings go to stderr unless `quiet`.
    pub fn load(
        formula_name: &str,
        formula_text: &str,
        fixed: Option<&Path>,
        mapping_path: &Path,
        quiet: bool,
    ) -> Result<(PolySpec, Vec<u8>), Failure> {
        let fixed_text = fixed.map(read_file).transpose()?;
        let fixed_name = fixed.map(|p| p.display().to_string());
        let mapping_text = read_file(mapping_path)?;
        let property = nnv::report::ncubev_property(
            (formula_name, formula_text),
            fixed_name.as_deref().zip(fixed_text.as_deref()),
            (&mapping_path.display().to_string(), &mapping_text),
        )
        .map_err(|e| match e {
            PropertyError::Parse(d) => Failure::from(d),
            PropertyError::Unsupported(why) => Failure::input(format!("error: {why}")),
        })?;
        for w in &property.warnings {
            if !quiet {
                eprintln!("{w}");
            }
        }
        Ok((property.spec, property.bytes))
    }

    pub fn run(args: &Args, settings: nnv::Settings, timeout: Option<Duration>) -> CmdResult {
        let mapping_path = required(&args.mapping, "--mapping")?;
        let (formula_name, formula_text) = property(args)?;
        let (poly, spec_bytes) = load(
            &formula_name,
            &formula_text,
            args.fixed.as_deref(),
            mapping_path,
            args.quiet,
        )?;
        let onnx = super::read_network(args)?;
        let net = super::network_from(args, &onnx)?;
        if args.certificate.is_some() {
            super::certificate::refuse_unless_supported(&net, &settings, &args.net)?;
            if args.fixed.is_none() {
                return Err(Failure::input(
                    "error: --certificate with --spec needs --fixed (the checker reads the three NCubeV files)",
                ));
            }
        }
        let smt_timeout = super::super::seconds("--smt-timeout", args.smt_timeout)?;
        let max_gap = nnv::report::check_max_gap(args.max_gap)
            .map_err(|why| Failure::input(format!("error: {why}")))?;
        let shard = nnv::shard::Shard::parse_flag(args.shard.as_deref())
            .map_err(|e| Failure::input(format!("error: {e}")))?;
        let opts = PolyOptions {
            shard,
            threads: args.threads,
            timeout,
            smt_timeout,
            max_gap,
            settings,
            no_smt: args.no_smt,
            certificate: args.certificate.is_some(),
            ..PolyOptions::default()
        };
        let writer = super::RegionWriter::create(args.regions.as_deref())?;
        // Refuted leaves are counted, not written: they hold no counterexample.
        let on_region = |r: &PolyRegion| {
            if r.status != nnv::poly::Status::Refuted {
                writer.write(r);
            }
        };
        let progress = PolyProgress::default();
        let show_bar = !args.quiet && !args.json;
        let done = std::sync::atomic::AtomicBool::new(false);
        let lp = args.lp.solver();
        let outcome = std::thread::scope(|scope| {
            if show_bar {
                scope.spawn(|| draw(&progress, &done));
            }
            let r = nnv::poly::verify_poly(&net, &poly, &opts, lp, &progress, &on_region);
            done.store(true, Relaxed);
            r
        })
        .map_err(|e| Failure::input(format!("error: {e}")))?;
        let region_lines = writer.lines();
        writer.finish(args.quiet || args.json)?;
        let fingerprint = shard.map(|_| {
            nnv::merge::poly_fingerprint(
                &onnx,
                &spec_bytes,
                &opts,
                &format!("{:?}", args.lp),
                args.scores,
            )
        });
        let part = outcome
            .shard
            .as_ref()
            .zip(fingerprint.as_ref())
            .map(|(p, fp)| nnv::cert::PartHeader {
                shard: p.shard,
                items: p.items,
                fingerprint: fp.clone(),
            });
        let written = match (&args.certificate, &outcome.proof) {
            (Some(path), Some(Ok(body))) => Some(super::certificate::write_body_part(
                body,
                &net,
                (&onnx, &spec_bytes),
                path,
                part.as_ref(),
            )?),
            (Some(_), Some(Err(e))) => {
                if !args.quiet {
                    eprintln!("note: no certificate written: {e}");
                }
                None
            }
            _ => None,
        };
        if args.json {
            let mut obj = nnv::report::poly_outcome_json(&outcome, network_output(&net));
            if let Some(w) = &written {
                obj["certificate"] = serde_json::to_value(w).expect("serialises");
            }
            if let (Some(p), Some(fp)) = (&outcome.shard, &fingerprint) {
                let files = nnv::merge::PartFiles {
                    regions: args
                        .regions
                        .as_ref()
                        .map(|r| (r.display().to_string(), region_lines)),
                    certificate: written.as_ref().map(|w| w.path.clone()),
                };
                obj["shard"] = nnv::merge::part_json(p, fp, &files);
            }
            println!("{obj}");
        } else {
            if let Some(p) = &outcome.shard {
                println!(
                    "shard {}: {} of {} work items{}",
                    p.shard,
                    p.covered,
                    p.items,
                    if p.complete {
                        ""
                    } else {
                        " (incomplete: the limit cut the run)"
                    }
                );
            }
            if outcome.verdict == "safe" && !outcome.certified {
                println!("safe (uncertified)");
            } else {
                println!("{}", outcome.verdict);
            }
            let t = &outcome.time_breakdown;
            println!(
                "regions: {} certain, {} uncertain, {} refuted ({} leaves from {} engine pieces, {} activation patterns with a certain counterexample)",
                outcome.certain, outcome.uncertain, outcome.refuted, outcome.leaf_regions, outcome.engine_pieces, outcome.patterns
            );
            println!(
                "tiles {}, cubes {}, engine disjuncts {}, smt calls {}",
                outcome.tiles, outcome.cubes, outcome.engine_disjuncts, outcome.smt_calls
            );
            println!(
                "time {:.2} s: prepare {:.2}, tiling {:.2}, skeleton {:.2}, engine {:.2}, decide {:.2} (cpu: points {:.2}, relaxation {:.2}, smt {:.2})",
                outcome.time_s, t.prepare, t.tiling, t.skeleton, t.engine, t.decide_wall,
                t.decide_points_cpu, t.decide_relax_cpu, t.decide_smt_cpu
            );
            if let Some(r) = &outcome.reason {
                eprintln!("{}: {r}", outcome.verdict);
            }
            if let Some(w) = &written {
                println!(
                    "certificate: {} ({} bytes; {} groups, {} open regions; written in {:.3} s)",
                    w.path, w.bytes, w.groups, w.open_regions, w.write_s
                );
            }
        }
        Ok(super::verdict_exit_code(
            &outcome.verdict,
            outcome.certified,
        ))
    }

    fn draw(p: &PolyProgress, done: &std::sync::atomic::AtomicBool) {
        super::report_progress(
            &|| {
                let phase = p.phase.lock().expect("lock").clone();
                format!(
                    "{phase} | engine regions {} | branches {} | decided {}/{} | certain {}",
                    p.engine.regions_certain.load(Relaxed)
                        + p.engine.regions_uncertain.load(Relaxed),
                    p.engine.branches.load(Relaxed),
                    p.decided.load(Relaxed),
                    p.to_decide.load(Relaxed),
                    p.certain.load(Relaxed),
                )
            },
            done,
        );
    }
}
