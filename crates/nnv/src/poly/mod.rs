//! Polynomial specifications with arbitrary propositional structure, checked for *every*
//! counterexample region (the paper's NN verification step; NCubeV's pipeline with sound
//! relaxations and exact per-region decisions).
//!
//! Pipeline ([`verify_poly`]):
//! 1. [`formula`]: the unsafe set `pre & !post` in negation normal form over exact polynomial
//!    atoms (Boolean structure kept).
//! 2. [`tile`]: adaptive tiles over the inputs and the square forms of the quadratic parts,
//!    refined only where an undecided nonlinear atom's relaxation gap is large.
//! 3. [`skeleton`]: per tile, a DPLL over the input-only atoms (interval decisions, bound
//!    propagation and LP pruning) yields disjoint cubes, each paired with the DNF of its
//!    residual mixed (output) formula.
//! 4. [`relax`]: every nonlinear literal becomes exact-rational linear rows implied by it on the
//!    cube (tangents/secants of squares, McCormick for products, intervals for the rest).
//! 5. One all-regions run of the linear engine over the whole relaxed (over-approximating)
//!    unsafe set: one input group per cube.
//! 6. [`decide`]: each leaf region (per cube and activation pattern) is decided against the
//!    *original* constraints: exact evaluation at the witness and interior points, refutation by
//!    interval/relaxation bounds on the region, then Z3 (`qfnra-nlsat`) with a timeout, in
//!    parallel. Certain / refuted / uncertain; nothing is dropped silently.

pub mod certificate;
pub mod decide;
pub mod exact_lp;
pub mod exact_simplex;
pub mod formula;
pub mod relax;
pub mod search;
pub mod skeleton;
pub mod tile;
pub mod tiling;

pub use decide::{PolyRegion, Status};
pub use formula::{Lit, Nnf, PolyAtom, PolySpec, PolySpecError, Polynomial};
pub use tiling::{tiles, tiles_traced, TileTree};

use crate::lp::LpSolver;
use crate::spec::{Atom, Formula, LinearAtom, LinearExpr, Rel, Var};
use crate::{Mode, Options, Progress, Region, Settings};
use num_traits::{Signed, Zero};
use relax::{form_range, Forms, RInterval, RelaxedAtom};
use serde::Serialize;
use skeleton::Cube;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use tile::Tile;

/// Options of a polynomial verification run.
#[derive(Clone, Debug)]
pub struct PolyOptions {
    /// Worker threads for the engine and the decisions (0: one per core).
    pub threads: usize,
    /// Overall limit for the run: the engine search gets what is left after tiling less the
    /// `decide_reserve` share, and leaves not decided by then are reported `uncertain` (decided
    /// by `timeout`), never dropped.
    pub timeout: Option<Duration>,
    /// Share of `timeout` kept for deciding the leaves found when the region enumeration is
    /// cut by the limit (a network whose enumeration cannot finish then still gets its certain
    /// regions instead of only undecided leaves). The engine is stopped at
    /// `(1 - decide_reserve) * timeout`; a search that finishes earlier is not affected.
    pub decide_reserve: f64,
    /// Z3 limit per region.
    pub smt_timeout: Duration,
    /// Refine a tile while an undecided atom's relaxation gap exceeds this fraction of the
    /// atom's nonlinear magnitude over the root tile.
    pub max_gap: f64,
    /// Bisection depth limit of the tiling.
    pub max_depth: usize,
    /// Tangent points per square (lower relaxations).
    pub tangents: usize,
    /// Most rows per relaxed literal.
    pub max_rows: usize,
    /// Engine settings.
    pub settings: Settings,
    /// Most output conjunctions per cube.
    pub dnf_limit: usize,
    /// Skip Z3 (regions not decided cheaply stay uncertain).
    pub no_smt: bool,
    /// Bisection depth of the per-region relaxation refinement before Z3 (0: one LP on the
    /// region's own box).
    pub refine_depth: usize,
    /// Build a proof certificate ([`certificate`]; `PolyOutcome::proof`).
    pub certificate: bool,
    /// Search and decide only this part of the engine's input groups ([`crate::shard`]); the
    /// outcome then carries [`PolyOutcome::shard`] for the merge. `None`: an unsharded run.
    pub shard: Option<crate::shard::Shard>,
}

impl Default for PolyOptions {
    fn default() -> Self {
        PolyOptions {
            threads: 0,
            timeout: None,
            decide_reserve: 0.25,
            smt_timeout: Duration::from_secs(10),
            max_gap: 0.02,
            max_depth: 12,
            tangents: 3,
            max_rows: 27,
            settings: Settings::default(),
            dnf_limit: 4096,
            no_smt: false,
            refine_depth: 3,
            certificate: false,
            shard: None,
        }
    }
}

/// Errors that are the input's fault.
#[derive(Debug, thiserror::Error)]
pub enum PolyError {
    #[error("the specification has {spec} inputs but the network has {net}")]
    InputDim { spec: usize, net: usize },
    #[error("the specification has {spec} outputs but the network has {net}")]
    OutputDim { spec: usize, net: usize },
    #[error("input `{name}` has no {side} bound in the specification's precondition (every input needs a box bound at the top level)")]
    Unbounded { name: String, side: &'static str },
    #[error(transparent)]
    Verify(#[from] crate::VerifyError),
    #[error("cannot start worker threads: {0}")]
    Threads(String),
}

/// A specification prepared for tiling: decomposed atoms and the square forms.
#[derive(Clone, Debug)]
pub struct Prepared {
    pub spec: PolySpec,
    pub forms: Forms,
    /// Per atom: the decomposition of the positive literal.
    pub relaxed: Vec<RelaxedAtom>,
    /// Per atom: the decomposition of the negative literal.
    pub relaxed_neg: Vec<RelaxedAtom>,
    pub tangents: usize,
    pub max_rows: usize,
}

impl Prepared {
    pub fn new(spec: PolySpec, tangents: usize, max_rows: usize) -> Prepared {
        let n_in = spec.n_inputs();
        let mut forms = Forms::default();
        let mut relaxed = Vec::new();
        let mut relaxed_neg = Vec::new();
        for a in &spec.atoms {
            let dec = forms.decompose(&a.poly, n_in);
            relaxed.push(RelaxedAtom {
                atom: a.clone(),
                dec,
            });
            let n = a.negated();
            let dec = forms.decompose(&n.poly, n_in);
            relaxed_neg.push(RelaxedAtom { atom: n, dec });
        }
        Prepared {
            spec,
            forms,
            relaxed,
            relaxed_neg,
            tangents,
            max_rows,
        }
    }

    pub fn relaxed_lit(&self, l: Lit) -> &RelaxedAtom {
        if l.positive {
            &self.relaxed[l.atom]
        } else {
            &self.relaxed_neg[l.atom]
        }
    }

    /// The literal's value where the tile's interval ranges decide it (`None` for a mixed
    /// literal, which the ranges of the inputs cannot decide): the one definition of a
    /// decision by ranges that the tiling, the enumeration and the certificate share.
    pub fn decided(&self, l: Lit, tile: &Tile) -> Option<bool> {
        if self.spec.is_mixed(l.atom) {
            return None;
        }
        self.relaxed[l.atom]
            .decide(&tile.ranges())
            .map(|v| v == l.positive)
    }

    /// Linear rows implied by the literal on the tile.
    pub fn relax_lit(&self, l: Lit, tile: &Tile) -> Vec<LinearAtom> {
        let r = self.relaxed_lit(l);
        let rel = if r.atom.strict { Rel::Lt } else { Rel::Le };
        if r.is_linear() {
            return vec![LinearAtom {
                expr: r.dec.linear.clone(),
                rel,
            }];
        }
        r.dec.relax(
            &self.forms,
            &tile.ranges(),
            r.atom.strict,
            self.tangents,
            self.max_rows,
        )
    }

    /// The root tile from the forced input bounds; `Ok(None)` when they are contradictory.
    pub fn root_tile(&self) -> Result<Option<Tile>, PolyError> {
        let Some(b) = skeleton::root_bounds(self) else {
            return Ok(None);
        };
        let x = tile::to_box(&b).map_err(|(i, side)| PolyError::Unbounded {
            name: self.spec.input_names[i].clone(),
            side,
        })?;
        let mut s: Vec<RInterval> = self.forms.forms.iter().map(|f| form_range(f, &x)).collect();
        // Forced atoms proportional to a form bound it directly (e.g. `vl >= 0`).
        let n = self.spec.n_inputs();
        for l in self.spec.unsafe_set.units() {
            if self.spec.is_mixed(l.atom) || !self.relaxed[l.atom].is_linear() {
                continue;
            }
            let e = &self.relaxed_lit(l).dec.linear;
            for (k, f) in self.forms.forms.iter().enumerate() {
                if let Some(ratio) = proportional(e, f, n) {
                    // ratio * s + const <= 0
                    let bound = -e.constant.clone() / &ratio;
                    if ratio.is_positive() {
                        if bound < s[k].hi {
                            s[k].hi = bound;
                        }
                    } else if bound > s[k].lo {
                        s[k].lo = bound;
                    }
                }
            }
        }
        if s.iter().any(|r| r.lo > r.hi) {
            return Ok(None);
        }
        Ok(tile::tighten(Tile { x, s, depth: 0 }, &self.forms, &[]))
    }
}

/// `Some(r)` when the variable part of `e` is `r * form`.
fn proportional(e: &LinearExpr, form: &relax::Form, _n: usize) -> Option<crate::Rational> {
    if e.terms.len() != form.len() {
        return None;
    }
    let mut ratio = None;
    for (v, c) in form {
        let ec = e.terms.get(&Var::Input(*v))?;
        let r = ec / c;
        match &ratio {
            None => ratio = Some(r),
            Some(q) if *q == r => {}
            Some(_) => return None,
        }
    }
    ratio
}

/// Where the time went (seconds; the decision parts are summed over threads).
#[derive(Clone, Debug, Default, Serialize)]
pub struct TimeBreakdown {
    pub prepare: f64,
    pub tiling: f64,
    pub skeleton: f64,
    pub engine: f64,
    pub decide_wall: f64,
    pub decide_points_cpu: f64,
    pub decide_relax_cpu: f64,
    pub decide_smt_cpu: f64,
}

/// Result of [`verify_poly`].
#[derive(Clone, Debug, Serialize)]
pub struct PolyOutcome {
    /// `safe`, `unsafe`, `unknown` or `vacuous` (the unsafe set is empty without the network).
    pub verdict: String,
    pub reason: Option<String>,
    pub time_s: f64,
    pub tiles: usize,
    pub cubes: usize,
    pub engine_disjuncts: usize,
    /// Region pieces the engine reported (per input-split box and output conjunction), before
    /// they are merged into leaves by cube and activation pattern: the tiling-dependent count.
    pub engine_pieces: u64,
    /// Leaves: one per (cube, activation pattern), each decided once.
    pub leaf_regions: u64,
    pub certain: u64,
    pub uncertain: u64,
    pub refuted: u64,
    /// Distinct activation patterns with a certain counterexample.
    pub patterns: usize,
    pub smt_calls: u64,
    pub engine_branches: u64,
    pub engine_lps: u64,
    pub skeleton: skeleton::SkeletonStats,
    pub time_breakdown: TimeBreakdown,
    /// The engine's prunes were all certified exactly (`Settings::certify`); without it a
    /// `safe` rests on float LP answers and is reported as uncertified.
    pub certified: bool,
    /// With `PolyOptions::certificate`: the certificate's body (the engine's groups and the
    /// cover tree), or why there is none. Every counterexample lies in one of its open
    /// regions (none for `safe` when the engine refuted everything).
    #[serde(skip)]
    pub proof: Option<Result<crate::cert::Body, String>>,
    /// With `PolyOptions::shard`: what the merge needs to know about the part.
    #[serde(skip)]
    pub shard: Option<crate::shard::PartInfo>,
}

impl Serialize for skeleton::SkeletonStats {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("SkeletonStats", 3)?;
        st.serialize_field("nodes", &self.nodes)?;
        st.serialize_field("lps", &self.lps)?;
        st.serialize_field("pruned", &self.pruned)?;
        st.end()
    }
}

/// Progress counters for a display.
#[derive(Debug, Default)]
pub struct PolyProgress {
    pub engine: Progress,
    pub phase: Mutex<String>,
    pub decided: AtomicU64,
    pub to_decide: AtomicU64,
    pub certain: AtomicU64,
}

/// Builds the relaxed linear specification: one disjunct per (cube, output conjunction).
pub fn relaxed_spec(
    cubes: &[Cube],
    n_in: usize,
    n_out: usize,
) -> (crate::Spec, Vec<(usize, usize)>) {
    let mut disjuncts = Vec::new();
    let mut origin = Vec::new();
    for (ci, c) in cubes.iter().enumerate() {
        let mut input: Vec<Formula> = Vec::new();
        for (i, r) in c.region.x.iter().enumerate() {
            let mut up = LinearExpr::var(Var::Input(i));
            up.constant = -r.hi.clone();
            let mut lo = LinearExpr::var(Var::Input(i)).negated();
            lo.constant = r.lo.clone();
            for e in [up, lo] {
                input.push(Formula::Atom(Atom::Linear(LinearAtom {
                    expr: e,
                    rel: Rel::Le,
                })));
            }
        }
        for r in &c.input_rows {
            if r.expr.terms.is_empty() {
                continue;
            }
            input.push(Formula::Atom(Atom::Linear(r.clone())));
        }
        for (k, rows) in c.mixed_rows.iter().enumerate() {
            let mut conj = input.clone();
            for r in rows {
                if r.expr.terms.is_empty() {
                    continue;
                }
                conj.push(Formula::Atom(Atom::Linear(r.clone())));
            }
            disjuncts.push(Formula::And(conj));
            origin.push((ci, k));
        }
    }
    (
        crate::Spec {
            n_inputs: n_in,
            n_outputs: n_out,
            unsafe_set: Formula::Or(disjuncts),
        },
        origin,
    )
}

/// Verifies `net` against a polynomial specification, enumerating every counterexample region.
/// Decided regions (certain, uncertain and refuted) are passed to `on_region`.
pub fn verify_poly(
    net: &nn::Network,
    spec: &PolySpec,
    opts: &PolyOptions,
    lp: &dyn LpSolver,
    progress: &PolyProgress,
    on_region: &(dyn Fn(&PolyRegion) + Sync),
) -> Result<PolyOutcome, PolyError> {
    let start = Instant::now();
    let mut tb = TimeBreakdown::default();
    let (n_in, n_out) = (net.input_dim(), net.output_dim());
    if spec.n_inputs() != n_in {
        return Err(PolyError::InputDim {
            spec: spec.n_inputs(),
            net: n_in,
        });
    }
    if spec.n_outputs() != n_out {
        return Err(PolyError::OutputDim {
            spec: spec.n_outputs(),
            net: n_out,
        });
    }
    let set_phase = |p: &str| *progress.phase.lock().expect("lock") = p.to_string();
    set_phase("tiling");
    let prep = Prepared::new(spec.clone(), opts.tangents, opts.max_rows);
    // An unsafe set that is false before the network is looked at: the precondition is
    // unsatisfiable or the postcondition always holds (vacuous, not "safe").
    let vacuous = matches!(spec.unsafe_set, formula::Nnf::False);
    let root = if vacuous { None } else { prep.root_tile()? };
    tb.prepare = start.elapsed().as_secs_f64();
    let mut outcome = PolyOutcome {
        verdict: "safe".into(),
        reason: None,
        time_s: 0.0,
        tiles: 0,
        cubes: 0,
        engine_disjuncts: 0,
        engine_pieces: 0,
        leaf_regions: 0,
        certain: 0,
        uncertain: 0,
        refuted: 0,
        patterns: 0,
        smt_calls: 0,
        engine_branches: 0,
        engine_lps: 0,
        skeleton: Default::default(),
        time_breakdown: TimeBreakdown::default(),
        certified: opts.settings.certify,
        proof: None,
        shard: None,
    };
    let Some(root) = root else {
        outcome.verdict = "vacuous".into();
        outcome.reason = Some(if vacuous {
            "the unsafe set (precondition and negated postcondition) simplifies to false: the precondition is unsatisfiable or the postcondition always holds, so the property says nothing about the network".into()
        } else {
            "the precondition's bounds on the inputs are contradictory: the input set is empty, so the property holds without the network".into()
        });
        outcome.time_s = start.elapsed().as_secs_f64();
        outcome.time_breakdown = tb;
        outcome.shard = opts.shard.map(|shard| crate::shard::PartInfo {
            shard,
            items: 0,
            covered: 0,
            complete: true,
            certain_patterns: Vec::new(),
        });
        return Ok(outcome);
    };
    let t = Instant::now();
    let (tiles, tile_tree) = tiles_traced(&prep, root.clone(), opts.max_gap, opts.max_depth);
    tb.tiling = t.elapsed().as_secs_f64();
    set_phase("skeleton");
    let t = Instant::now();
    let mut cubes = Vec::new();
    let mut traces = Vec::new();
    let mut sk = skeleton::SkeletonStats::default();
    for (k, tile) in tiles.iter().enumerate() {
        let first = cubes.len();
        let (c, trace) = skeleton::cubes_traced(
            &prep,
            k,
            tile,
            lp,
            opts.dnf_limit,
            &mut sk,
            opts.certificate,
        );
        cubes.extend(c);
        traces.extend(trace.map(|tr| (tr, first)));
    }
    tb.skeleton = t.elapsed().as_secs_f64();
    outcome.tiles = tiles.len();
    outcome.cubes = cubes.len();
    outcome.skeleton = sk;

    // One engine run over the whole relaxed unsafe set.
    set_phase("regions");
    let t = Instant::now();
    let (lin, origin) = relaxed_spec(&cubes, n_in, n_out);
    outcome.engine_disjuncts = origin.len();
    // Pieces are merged into leaves as they arrive (one per (cube, pattern), the first piece's
    // region, every piece's disjunct and witness), so memory grows with the leaves, not with
    // the pieces (an input-split run reports many pieces of one pattern).
    let leaves: Mutex<LeafCollector> = Mutex::default();
    let reserve = opts.decide_reserve.clamp(0.0, 0.9);
    let engine_opts = Options {
        mode: Mode::AllRegions,
        threads: opts.threads,
        timeout: opts
            .timeout
            .map(|t| t.mul_f64(1.0 - reserve).saturating_sub(start.elapsed())),
        settings: Settings {
            // Sampling only helps first-counterexample mode.
            sample_first: 0,
            ..opts.settings.clone()
        },
        certificate: opts.certificate,
    };
    let part = opts.shard.unwrap_or(crate::shard::Shard::WHOLE);
    let engine_out = if origin.is_empty() {
        None
    } else {
        Some(crate::verify_part(
            net,
            &lin,
            &engine_opts,
            part,
            lp,
            &progress.engine,
            &|r: Region| leaves.lock().expect("lock").add(&origin, r),
        )?)
    };
    tb.engine = t.elapsed().as_secs_f64();
    if opts.certificate {
        let body = match &engine_out {
            None => Ok(crate::cert::Body {
                groups: Vec::new(),
                cover: None,
            }),
            Some(o) => o
                .proof
                .clone()
                .ok_or_else(|| "the region enumeration did not finish".to_string()),
        };
        outcome.proof = Some(body.and_then(|mut body| {
            let group_of_cube = cube_groups(net, &lin, &origin, cubes.len(), &engine_opts)?;
            let writer = certificate::Writer {
                prep: &prep,
                cubes: &cubes,
                traces: &traces,
                group_of_cube: &group_of_cube,
            };
            body.cover = Some(writer.cover(&root, &tile_tree)?);
            Ok(body)
        }));
    }
    let mut engine_timed_out = false;
    // The work items of a sharded run: the engine's input groups (none without an engine run).
    let items = engine_out.as_ref().map_or(0, |o| o.groups);
    if let Some(o) = &engine_out {
        outcome.engine_branches = o.branches;
        outcome.engine_lps = o.lps;
        if let crate::Verdict::Unknown(r) = &o.verdict {
            engine_timed_out = r.contains("timeout");
        }
    }

    set_phase("decide");
    let t = Instant::now();
    let collected = leaves.into_inner().expect("lock");
    outcome.engine_pieces = collected.pieces;
    let leaves = collected.leaves;
    outcome.leaf_regions = leaves.len() as u64;
    progress.to_decide.store(leaves.len() as u64, Relaxed);
    let decider = decide::Decider::new(&prep, net, &cubes, lp, opts);
    let mut builder = rayon::ThreadPoolBuilder::new().stack_size(64 << 20);
    if opts.threads > 0 {
        builder = builder.num_threads(opts.threads);
    }
    let pool = builder
        .build()
        .map_err(|e| PolyError::Threads(e.to_string()))?;
    let certain_patterns: Mutex<std::collections::HashSet<Vec<Vec<i8>>>> = Mutex::default();
    let counts = [AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0)];
    let smt_calls = AtomicU64::new(0);
    let times = Mutex::new([0.0f64; 3]);
    let deadline = opts.timeout.map(|t| start + t);
    let decisions_timed_out = std::sync::atomic::AtomicBool::new(false);
    pool.install(|| {
        use rayon::prelude::*;
        leaves.par_iter().for_each(|leaf| {
            let d = if deadline.is_some_and(|d| Instant::now() >= d) {
                decide::Decision::timed_out()
            } else {
                decider.decide(leaf)
            };
            if d.how == decide::TIMEOUT {
                decisions_timed_out.store(true, Relaxed);
            }
            let i = match d.status {
                Status::Certain => 0,
                Status::Uncertain => 1,
                Status::Refuted => 2,
            };
            counts[i].fetch_add(1, Relaxed);
            if d.status == Status::Certain {
                progress.certain.fetch_add(1, Relaxed);
                certain_patterns
                    .lock()
                    .expect("lock")
                    .insert(leaf.region.pattern.clone());
            }
            if d.smt_called {
                smt_calls.fetch_add(1, Relaxed);
            }
            {
                let mut tm = times.lock().expect("lock");
                tm[0] += d.time_points;
                tm[1] += d.time_relax;
                tm[2] += d.time_smt;
            }
            let pr = decider.report(leaf, &d);
            on_region(&pr);
            progress.decided.fetch_add(1, Relaxed);
        });
    });
    tb.decide_wall = t.elapsed().as_secs_f64();
    let tm = times.into_inner().expect("lock");
    tb.decide_points_cpu = tm[0];
    tb.decide_relax_cpu = tm[1];
    tb.decide_smt_cpu = tm[2];
    outcome.certain = counts[0].load(Relaxed);
    outcome.uncertain = counts[1].load(Relaxed);
    outcome.refuted = counts[2].load(Relaxed);
    let certain_patterns = certain_patterns.into_inner().expect("lock");
    outcome.patterns = certain_patterns.len();
    outcome.smt_calls = smt_calls.load(Relaxed);
    let timed_out = engine_timed_out || decisions_timed_out.load(Relaxed);
    outcome.verdict = if outcome.certain > 0 {
        "unsafe".into()
    } else if outcome.uncertain > 0 || timed_out {
        outcome.reason = Some(if timed_out {
            "timeout".into()
        } else {
            format!("{} undecided region(s)", outcome.uncertain)
        });
        "unknown".into()
    } else {
        "safe".into()
    };
    if timed_out && outcome.certain > 0 {
        outcome.reason = Some(
            "timeout: the region enumeration or the decisions are incomplete (undecided leaves are uncertain)"
                .into(),
        );
    }
    outcome.time_s = start.elapsed().as_secs_f64();
    outcome.time_breakdown = tb;
    outcome.shard = opts.shard.map(|shard| {
        let mut hashes: Vec<String> = certain_patterns.iter().map(|p| pattern_hash(p)).collect();
        hashes.sort();
        crate::shard::PartInfo {
            shard,
            items,
            covered: shard.covered(items),
            complete: !timed_out,
            certain_patterns: hashes,
        }
    });
    let _ = n_out;
    Ok(outcome)
}

/// Per cube: the index of the engine's input group (the certificate's group) that holds its
/// disjuncts.
fn cube_groups(
    net: &nn::Network,
    lin: &crate::Spec,
    origin: &[(usize, usize)],
    n_cubes: usize,
    engine_opts: &Options,
) -> Result<Vec<usize>, String> {
    let groups = crate::query::groups(net, lin, engine_opts.settings.dnf_limit)
        .map_err(|e| e.to_string())?;
    let mut of = vec![usize::MAX; n_cubes];
    for (g, group) in groups.iter().enumerate() {
        for d in &group.disjuncts {
            of[origin[d.index].0] = g;
        }
    }
    match of.iter().position(|g| *g == usize::MAX) {
        Some(c) => Err(format!("cube {c} has no input group")),
        None => Ok(of),
    }
}

/// Leaves: one per (cube, pattern), with the output conjunctions found feasible.
#[derive(Default)]
struct LeafCollector {
    leaves: Vec<decide::Leaf>,
    index: HashMap<(usize, Vec<Vec<i8>>), usize>,
    pieces: u64,
}

impl LeafCollector {
    fn add(&mut self, origin: &[(usize, usize)], r: Region) {
        self.pieces += 1;
        let (ci, k) = origin[r.disjunct];
        let key = (ci, r.pattern.clone());
        match self.index.get(&key) {
            Some(&li) => {
                let leaf = &mut self.leaves[li];
                if !leaf.disjuncts.contains(&k) {
                    leaf.disjuncts.push(k);
                }
                leaf.witnesses.push(parse_exact(&r.witness_input_exact));
            }
            None => {
                self.index.insert(key, self.leaves.len());
                self.leaves.push(decide::Leaf {
                    cube: ci,
                    disjuncts: vec![k],
                    witnesses: vec![parse_exact(&r.witness_input_exact)],
                    region: r,
                });
            }
        }
    }
}

/// A certain pattern's hash for a part's summary (16 hex digits of `fnv64` of its JSON): the
/// merge counts the distinct patterns of all parts.
fn pattern_hash(p: &[Vec<i8>]) -> String {
    let text = serde_json::to_vec(p).expect("patterns serialise");
    crate::cert::fnv64_hex(&text)
}

fn parse_exact(v: &[String]) -> Vec<crate::Rational> {
    v.iter()
        .map(|s| {
            s.parse::<crate::Rational>()
                .unwrap_or_else(|_| crate::Rational::zero())
        })
        .collect()
}
