//! Network verification against specifications by exact star-set enumeration.
//!
//! * [`spec`]: the specification type (unsafe set over inputs/outputs, linear atoms).
//! * [`vnnlib`]: VNN-LIB 1.0 reader.
//! * [`attack`]: gradient-sign falsification before the search (candidates checked exactly).
//! * [`certify`]: exact checks of LP certificates before an LP answer prunes.
//! * [`engine`]: the star-set search (see its module comment for where floats enter).
//! * [`exact`]: exact phase rows and affine map of a leaf region from its activation pattern.
//! * [`lp`]: the LP trait and the `good_lp`/`microlp` backend.
//! * [`simplex`]: the dense dual simplex used by default (the library backend cross-checks it).
//! * [`verify`]: the entry point tying them together, with rayon parallelism and timeouts;
//!   [`verify_part`] searches one [`shard::Shard`] of its input groups (the unit of sharding).

pub mod attack;
pub mod cert;
pub mod certify;
pub mod engine;
pub mod exact;
pub mod lp;
pub mod lp_project;
pub mod merge;
mod next_bounds;
pub mod poly;
pub mod query;
pub mod region;
pub mod report;
pub mod settings;
pub mod shard;
pub mod simplex;
pub mod spec;
pub mod vnnlib;

pub use engine::{Found, Mode, Progress};
pub use region::{Region, RegionStatus};
pub use settings::Settings;
pub use spec::Spec;

/// Exact rationals (same type as `logic::ast::Rational`).
pub type Rational = num_rational::BigRational;

use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Run options (not optimisations: those are in [`Settings`]).
#[derive(Clone, Debug)]
pub struct Options {
    pub mode: Mode,
    /// Worker threads (0: one per core).
    pub threads: usize,
    pub timeout: Option<Duration>,
    pub settings: Settings,
    /// Record a proof certificate ([`cert`]; `Outcome::proof` for an `unsat` verdict). Needs
    /// `settings.certify` and turns off `settings.contract_box` (see [`certificate_settings`]).
    pub certificate: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            mode: Mode::FirstCounterexample,
            threads: 0,
            timeout: None,
            settings: Settings::default(),
            certificate: false,
        }
    }
}

/// The answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// A counterexample exists (exactly checked).
    Sat,
    /// No input satisfies the unsafe set.
    Unsat,
    /// Timeout, or feasible regions without an exactly checked witness.
    Unknown(String),
    /// The unsafe set is empty before the network is looked at (every disjunct's input box is
    /// empty, or the formula is false): the property holds, but says nothing about the network.
    Vacuous(String),
}

impl Verdict {
    pub fn as_str(&self) -> &'static str {
        match self {
            Verdict::Sat => "sat",
            Verdict::Unsat => "unsat",
            Verdict::Unknown(_) => "unknown",
            Verdict::Vacuous(_) => "vacuous",
        }
    }
}

/// Result of [`verify`].
#[derive(Clone, Debug)]
pub struct Outcome {
    pub verdict: Verdict,
    pub counterexample: Option<Found>,
    pub branches: u64,
    pub lps: u64,
    /// LP answers that would have pruned but whose certificate failed (branch kept).
    pub certificate_failures: u64,
    pub regions_certain: u64,
    pub regions_uncertain: u64,
    /// The run's input groups ([`query::groups`]), all parts together: a sharded run's work
    /// items.
    pub groups: usize,
    pub time_s: f64,
    /// Every pruning step was certified exactly (`Settings::certify`). Without it an `unsat`
    /// rests on float LP answers and is reported as uncertified.
    pub certified: bool,
    /// The proof certificate's body, for an `unsat` verdict with [`Options::certificate`], or
    /// for a finished all-regions run (then its open ends are the reported regions).
    pub proof: Option<cert::Body>,
}

/// The settings a certificate run uses: `settings` with box contraction off (its bounds are not
/// certificate steps); `Err` where the settings cannot give a certificate (`certify=false`).
pub fn certificate_settings(settings: &Settings) -> Result<Settings, String> {
    if !settings.certify {
        return Err("a certificate needs certified prunes (certify=true)".into());
    }
    Ok(Settings {
        contract_box: false,
        ..settings.clone()
    })
}

/// Errors that are the user's input's fault.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error(transparent)]
    Query(#[from] query::QueryError),
    #[error("cannot start worker threads: {0}")]
    Threads(String),
    #[error("cannot write a certificate: {0}")]
    Certificate(String),
}

/// Verifies `net` against `spec`: searches for an input in the unsafe set.
/// Regions (in [`Mode::AllRegions`], and certain/uncertain leaves in either mode) are passed
/// to `on_region` as they are found, from worker threads.
pub fn verify(
    net: &nn::Network,
    spec: &Spec,
    options: &Options,
    lp: &dyn lp::LpSolver,
    progress: &Progress,
    on_region: &(dyn Fn(Region) + Sync),
) -> Result<Outcome, VerifyError> {
    verify_part(
        net,
        spec,
        options,
        shard::Shard::WHOLE,
        lp,
        progress,
        on_region,
    )
}

/// [`verify`] restricted to one shard: only the input groups that `part` covers
/// ([`shard::Shard::covers`], by the group's index in [`query::groups`]' order, which the
/// specification alone fixes) are searched, each exactly as the whole run searches it (groups
/// are searched one after another and share nothing but the deadline and, in
/// first-counterexample mode, the stop flag), so the regions and proof trees of a group do not
/// depend on the sharding. The certificate body then holds the covered groups only, in order.
pub fn verify_part(
    net: &nn::Network,
    spec: &Spec,
    options: &Options,
    part: shard::Shard,
    lp: &dyn lp::LpSolver,
    progress: &Progress,
    on_region: &(dyn Fn(Region) + Sync),
) -> Result<Outcome, VerifyError> {
    let start = Instant::now();
    let groups = query::groups(net, spec, options.settings.dnf_limit)?;
    if groups.is_empty() {
        return Ok(Outcome {
            verdict: Verdict::Vacuous(
                "the unsafe set is empty without the network: every disjunct's input box is empty, or the formula is false"
                    .into(),
            ),
            counterexample: None,
            branches: 0,
            lps: 0,
            certificate_failures: 0,
            regions_certain: 0,
            regions_uncertain: 0,
            groups: 0,
            time_s: start.elapsed().as_secs_f64(),
            certified: true,
            proof: options.certificate.then(|| cert::Body {
                groups: Vec::new(),
                cover: None,
            }),
        });
    }
    let deadline = options.timeout.map(|t| start + t);
    let stop = AtomicBool::new(false);
    let timed_out = AtomicBool::new(false);
    let found = Mutex::new(None);
    let mut builder = rayon::ThreadPoolBuilder::new().stack_size(64 << 20);
    if options.threads > 0 {
        builder = builder.num_threads(options.threads);
    }
    let split_weights = engine::split_weights(net);
    let weights_t = engine::transposed_weights(net);
    let pool = builder
        .build()
        .map_err(|e| VerifyError::Threads(e.to_string()))?;
    let settings = if options.certificate {
        certificate_settings(&options.settings).map_err(VerifyError::Certificate)?
    } else {
        options.settings.clone()
    };
    let mut proof = Vec::new();
    pool.install(|| {
        for (index, g) in groups.iter().enumerate() {
            if !part.covers(index) {
                continue;
            }
            if stop.load(Relaxed) {
                break;
            }
            let root = engine::Search {
                net,
                group: g,
                settings: &settings,
                lp,
                mode: options.mode,
                deadline,
                progress,
                stop: &stop,
                timed_out: &timed_out,
                found: &found,
                on_region,
                split_weights: split_weights.clone(),
                weights_t: weights_t.clone(),
                record: options.certificate,
            }
            .run();
            if options.certificate {
                proof.push(cert::Group::of(g, root));
            }
        }
    });
    let counterexample = found.into_inner().expect("lock");
    let uncertain = progress.regions_uncertain.load(Relaxed);
    let verdict = if counterexample.is_some() {
        Verdict::Sat
    } else if timed_out.load(Relaxed) {
        Verdict::Unknown("timeout".into())
    } else if uncertain > 0 {
        Verdict::Unknown(format!(
            "{uncertain} feasible region(s) without an exactly checked witness"
        ))
    } else {
        Verdict::Unsat
    };
    // An all-regions run that finished has a certificate too: every counterexample lies in
    // its reported regions (open ends of the tree).
    let finished = options.mode == Mode::AllRegions && !timed_out.load(Relaxed);
    let proof =
        (options.certificate && (verdict == Verdict::Unsat || finished)).then_some(cert::Body {
            groups: proof,
            cover: None,
        });
    Ok(Outcome {
        verdict,
        counterexample,
        branches: progress.branches.load(Relaxed),
        lps: progress.lps.load(Relaxed),
        certificate_failures: progress.certificate_failures.load(Relaxed),
        regions_certain: progress.regions_certain.load(Relaxed),
        regions_uncertain: uncertain,
        groups: groups.len(),
        time_s: start.elapsed().as_secs_f64(),
        certified: options.settings.certify,
        proof,
    })
}
