//! The proof search (untrusted): decomposes goals with the kernel's rules, splits cases, clears
//! denominators with certified signs, and hands first-order leaves to the oracles in parallel.
//! Nothing here can forge a proof: every [`Provable`] comes out of [`crate::kernel`].

use crate::clear;
use crate::kernel::{self, KernelError, Provable, Sequent};
use crate::profile::QueryRecord;
use crate::syntax::{self, Names};
use logic::ast::{Annotation, CmpOp, Formula, Program, Term};
use logic::eval::Tri;
use logic::poly::Poly;
use smt::{ArithOracle, Effort, QueryOptions, Validity};
use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// The limit of a quick attempt, in milliseconds (see [`Path::quick`]).
pub const QUICK_MS: u64 = 120;
/// The wall-clock backstop of a quick attempt, as a multiple of its nominal time.
pub const QUICK_WALL_FACTOR: u64 = 5;

/// Where in the proof a goal came from (the rules applied on the way, readable) and how long
/// each arithmetic query on it may take.
#[derive(Clone, Debug)]
pub struct Path {
    pub steps: Vec<String>,
    /// Wall-clock limit per query.
    pub timeout: std::time::Duration,
    /// Deterministic work limit per query (quick attempts), see [`Path::quick`].
    pub effort: Option<Effort>,
}

impl Path {
    pub fn root(timeout: std::time::Duration) -> Path {
        Path {
            steps: Vec::new(),
            timeout,
            effort: None,
        }
    }
    pub fn with_timeout(&self, timeout: std::time::Duration) -> Path {
        Path {
            steps: self.steps.clone(),
            timeout,
            effort: self.effort,
        }
    }
    /// The same goal with a short limit, for attempts whose failure only changes the search route
    /// (split further, try another tactic); no verdict of an entry rests on a quick attempt failing.
    /// Measured on the model: of ~1000 valid leaf goals, 99% are decided in under 0.3 s and the
    /// rest under 0.9 s, while attempts that time out at 1-2 s were 70% of all solver time; short
    /// attempts and early splitting halve the total work.
    ///
    /// The limit is Z3's deterministic resource counter (about `millis` of work on an idle
    /// machine), so that the route the search takes, and with it the time and the goal count, does
    /// not depend on the machine's load (with wall-clock limits a loaded machine failed quick
    /// attempts that normally succeed, and some detours end in a full-timeout query). Some of
    /// nlsat's work is not counted, so a wall-clock cap of `QUICK_WALL_FACTOR` times the nominal
    /// time stays as a backstop.
    pub fn quick(&self, millis: u64) -> Path {
        let effort = Effort::reference_seconds(millis as f64 / 1000.0);
        Path {
            steps: self.steps.clone(),
            timeout: self
                .timeout
                .min(std::time::Duration::from_millis(millis * QUICK_WALL_FACTOR)),
            effort: Some(self.effort.map_or(effort, |e| e.min(effort))),
        }
    }
    /// The cache key part for the limits.
    fn limits(&self) -> Limits {
        (
            self.timeout.as_millis(),
            self.effort.map_or(u64::MAX, |e| e.0),
        )
    }
}

/// An unproved goal.
#[derive(Clone, Debug)]
pub struct Failure {
    pub path: Vec<String>,
    pub goal: Box<Sequent>,
    pub reason: Box<FailReason>,
}

#[derive(Clone, Debug)]
pub enum FailReason {
    /// The oracle found a state violating the goal; `confirmed` says whether exact evaluation of
    /// the goal at that state gave `false` (None: could not be evaluated exactly).
    Counterexample {
        values: BTreeMap<String, smt::ModelValue>,
        confirmed: Option<bool>,
    },
    Unknown(String),
    Unsupported(String),
    Disagreement(String),
}

impl Failure {
    pub fn is_unknown(&self) -> bool {
        matches!(*self.reason, FailReason::Unknown(_))
    }
}

/// A query's limits as a cache key: wall-clock milliseconds and effort.
type Limits = (u128, u64);

/// Certified signs of divisors, by (context used, divisor).
type SignCache = HashMap<(Vec<Formula>, Poly), Option<Provable>>;

/// Proved sequents with a modality or a refinement in the succedent, kept across the entries of
/// one archive run:
/// * a later entry whose goal `Γ ⊢ [α]P` has a stored proof of `Γ' ⊢ [α]P` with `Γ' ⊆ Γ` closes
///   it by weakening (a kernel rule; annotations ignored), e.g. the safety theorems reuse the ODE
///   invariance lemma of the `safeBackT invariant` entry instead of re-proving the ODE step;
/// * a goal `Γ ⊢ [α]P` with a stored refinement `Γ1 ⊢ α <= β` is proved as the paper proves the
///   NN theorem: from `Γ ⊢ [β]P` (itself from stored lemmas) by the kernel's refinement rule.
#[derive(Default)]
pub struct LemmaStore {
    /// By the succedent with annotations erased.
    by_succ: Mutex<HashMap<Formula, Vec<Provable>>>,
    /// Refinements `α <= β`, by `α` with annotations erased.
    refinements: Mutex<HashMap<Program, Vec<Provable>>>,
}

impl std::fmt::Debug for LemmaStore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "LemmaStore({} lemmas, {} refinements)",
            self.len(),
            count(&self.refinements)
        )
    }
}

fn count<K>(m: &Mutex<HashMap<K, Vec<Provable>>>) -> usize {
    m.lock().unwrap().values().map(Vec::len).sum()
}

/// Adds `p` to `list` unless a proof with fewer assumptions is there; drops those with more.
fn add_minimal(list: &mut Vec<Provable>, p: &Provable) {
    let ante = &p.conclusion().ante;
    if list.iter().any(|q| {
        q.conclusion().succ == p.conclusion().succ
            && q.conclusion().ante.iter().all(|f| ante.contains(f))
    }) {
        return;
    }
    list.retain(|q| {
        q.conclusion().succ != p.conclusion().succ
            || !ante.iter().all(|f| q.conclusion().ante.contains(f))
    });
    list.push(p.clone());
}

fn erased_program(a: &Program) -> Program {
    match kernel::erase_formula(&Formula::Box(Box::new(a.clone()), Box::new(Formula::True))) {
        Formula::Box(a, _) => *a,
        _ => unreachable!(),
    }
}

impl LemmaStore {
    pub fn new() -> Self {
        Self::default()
    }

    /// A stored proof of `Γ' ⊢ φ'` with `φ'` the goal's succedent up to annotations and `Γ' ⊆ Γ`.
    pub fn find(&self, goal: &Sequent) -> Option<Provable> {
        if let Formula::Refines(a, _) = &goal.succ {
            let key = kernel::erase_formula(&goal.succ);
            return self
                .refinements_of(&goal.ante, a)
                .into_iter()
                .find(|p| kernel::erase_formula(&p.conclusion().succ) == key);
        }
        let map = self.by_succ.lock().unwrap();
        map.get(&kernel::erase_formula(&goal.succ))?
            .iter()
            .find(|p| p.conclusion().ante.iter().all(|f| goal.ante.contains(f)))
            .cloned()
    }

    /// Stored refinements `Γ1 ⊢ α' <= β` with `α'` the program `a` up to annotations and
    /// `Γ1 ⊆ ante`.
    pub fn refinements_of(&self, ante: &[Formula], a: &Program) -> Vec<Provable> {
        let map = self.refinements.lock().unwrap();
        map.get(&erased_program(a))
            .map(|l| {
                l.iter()
                    .filter(|p| p.conclusion().ante.iter().all(|f| ante.contains(f)))
                    .cloned()
                    .collect()
            })
            .unwrap_or_default()
    }

    pub fn add(&self, p: &Provable) {
        if let Formula::Refines(a, _) = &p.conclusion().succ {
            let mut map = self.refinements.lock().unwrap();
            add_minimal(map.entry(erased_program(a)).or_default(), p);
            return;
        }
        let mut map = self.by_succ.lock().unwrap();
        add_minimal(
            map.entry(kernel::erase_formula(&p.conclusion().succ))
                .or_default(),
            p,
        );
    }

    /// Stored modal lemmas (refinements not counted).
    pub fn len(&self) -> usize {
        count(&self.by_succ)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Settings of one proof attempt.
pub struct Prover<'a> {
    pub oracles: Vec<(&'a str, &'a (dyn ArithOracle + Sync))>,
    pub opts: QueryOptions,
    /// Invariants to use instead of a loop's `@invariant` annotation.
    pub invariant_override: Option<Formula>,
    /// Untrusted invariant suggestions for loops and ODEs without annotations (the entry's
    /// tactic text, see [`crate::hints`]); the prover's own candidates are tried after them.
    pub hints: crate::hints::Hints,
    cache: Mutex<HashMap<(Sequent, Limits), Result<Provable, Failure>>>,
    sign_cache: Mutex<SignCache>,
    /// Proved signs of divisors, by divisor (reused when their facts are among a goal's).
    sign_proofs: Mutex<HashMap<Poly, Vec<Provable>>>,
    pub arith_goals: AtomicUsize,
    pub cache_hits: AtomicUsize,
    /// Proved modal lemmas shared with other entries of the same run (see [`LemmaStore`]).
    pub lemmas: Option<std::sync::Arc<LemmaStore>>,
    /// Goals closed by a lemma from the store.
    pub lemmas_reused: AtomicUsize,
    /// Goals proved through a stored refinement (see [`LemmaStore`]).
    pub refinements_used: AtomicUsize,
    arith_nanos: AtomicU64,
    arith_cpu_nanos: AtomicU64,
    /// Every oracle query, when profiling (`None`: not recorded).
    pub profile: Option<Mutex<Vec<QueryRecord>>>,
    /// Decide Boolean-linear abstractions in the kernel ([`kernel::close_by_signs`]) instead of
    /// asking the oracles. Off in cross-check mode, so that every arithmetic fact the proof
    /// uses is confirmed by a second solver.
    pub decide_signs: bool,
    /// Names the tactics' fresh names avoid besides those of the goal: the entry's declarations
    /// and definitions (soundness only needs freshness for the goal, which the kernel checks;
    /// this keeps invented names from looking like the user's).
    pub reserved: Names,
}

impl<'a> Prover<'a> {
    pub fn new(oracles: Vec<(&'a str, &'a (dyn ArithOracle + Sync))>, opts: QueryOptions) -> Self {
        Prover {
            oracles,
            opts,
            invariant_override: None,
            hints: Default::default(),
            cache: Mutex::new(HashMap::new()),
            sign_cache: Mutex::new(HashMap::new()),
            sign_proofs: Mutex::new(HashMap::new()),
            arith_goals: AtomicUsize::new(0),
            cache_hits: AtomicUsize::new(0),
            lemmas: None,
            lemmas_reused: AtomicUsize::new(0),
            refinements_used: AtomicUsize::new(0),
            arith_nanos: AtomicU64::new(0),
            arith_cpu_nanos: AtomicU64::new(0),
            profile: None,
            decide_signs: true,
            reserved: Names::new(),
        }
    }

    /// A name based on `base`, fresh for `taken` (a goal's names) and the reserved names.
    pub(crate) fn fresh(&self, base: &str, mut taken: Names) -> String {
        taken.extend(self.reserved.iter().cloned());
        syntax::fresh_name(base, &taken)
    }

    /// Wall time in oracle queries, summed over the threads that ran them.
    pub fn arith_seconds(&self) -> f64 {
        self.arith_nanos.load(Ordering::Relaxed) as f64 / 1e9
    }

    /// CPU time of the querying threads in oracle queries (the in-process Z3's work).
    pub fn arith_cpu_seconds(&self) -> f64 {
        self.arith_cpu_nanos.load(Ordering::Relaxed) as f64 / 1e9
    }

    /// Proves `⊢ f`.
    pub fn prove_formula(&self, f: &Formula) -> Result<Provable, Failure> {
        self.prove(
            Sequent::new(Vec::new(), f.clone()),
            &Path::root(
                self.opts
                    .timeout
                    .unwrap_or(std::time::Duration::from_secs(30)),
            ),
        )
    }

    pub(crate) fn fail(&self, path: &Path, goal: &Sequent, e: KernelError) -> Failure {
        let reason = match e {
            KernelError::Shape { rule, why } => FailReason::Unsupported(format!("{rule}: {why}")),
            KernelError::NotValid(v) => match *v {
                Validity::Invalid(cex) => {
                    let (values, confirmed) = rationalize(goal, cex.values);
                    FailReason::Counterexample { values, confirmed }
                }
                Validity::Unknown(r) => FailReason::Unknown(r),
                // `close_arith` reports a valid answer as a proof, never as an error.
                Validity::Valid => FailReason::Unknown("the oracle answered valid".into()),
            },
            KernelError::Unknown(r) => FailReason::Unknown(r),
            KernelError::Disagree(r) => FailReason::Disagreement(r),
            KernelError::Solver(r) => FailReason::Unknown(r),
        };
        Failure {
            path: path.steps.clone(),
            goal: Box::new(goal.clone()),
            reason: Box::new(reason),
        }
    }

    fn k(
        &self,
        path: &Path,
        goal: &Sequent,
        r: Result<Provable, KernelError>,
    ) -> Result<Provable, Failure> {
        r.map_err(|e| self.fail(path, goal, e))
    }

    /// Proves both goals (in parallel) and combines them.
    fn both(
        &self,
        g1: (Sequent, Path),
        g2: (Sequent, Path),
    ) -> Result<(Provable, Provable), Failure> {
        let (r1, r2) = rayon::join(|| self.prove(g1.0, &g1.1), || self.prove(g2.0, &g2.1));
        Ok((r1?, r2?))
    }

    /// The main goal-directed search.
    pub fn prove(&self, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
        // Split antecedent conjunctions first: facts become individually usable (and keepable
        // across loops).
        if let Some(i) = goal.ante.iter().position(|f| matches!(f, Formula::And(..))) {
            let Formula::And(a, b) = &goal.ante[i] else {
                unreachable!()
            };
            let mut ante = goal.ante.clone();
            ante.remove(i);
            ante.push((**a).clone());
            ante.push((**b).clone());
            let p = self.prove(Sequent::new(ante, goal.succ.clone()), path)?;
            return self.k(path, &goal, kernel::and_l(&goal, i, &p));
        }
        if let Ok(p) = kernel::close(&goal) {
            return Ok(p);
        }
        if let (Formula::Box(..) | Formula::Refines(..), Some(store)) = (&goal.succ, &self.lemmas) {
            if let Some(p) = store.find(&goal) {
                if let Ok(q) = kernel::weaken(&goal, &p) {
                    self.lemmas_reused.fetch_add(1, Ordering::Relaxed);
                    return Ok(q);
                }
            }
            if let Some(p) = self.by_stored_refinement(&goal, store, path) {
                return Ok(p);
            }
            let r = self.prove_split(goal, path);
            if let Ok(p) = &r {
                store.add(p);
            }
            return r;
        }
        self.prove_split(goal, path)
    }

    /// `Γ ⊢ [α]P` from a stored refinement `Γ1 ⊢ α <= β` and a proof of `Γ ⊢ [β]P`, tried only
    /// when `β` is, after leading `y := *` of variables the goal does not mention, a program with
    /// a stored proof of `[·]P` (so the detour costs no new loop proof). The paper's proof of the
    /// NN theorem: the NN loop refines the proven loop after forgetting y1, y2, y3 (Lemma 4).
    fn by_stored_refinement(
        &self,
        goal: &Sequent,
        store: &LemmaStore,
        path: &Path,
    ) -> Option<Provable> {
        let Formula::Box(a, post) = &goal.succ else {
            return None;
        };
        // Havocs of variables outside Γ and P leave both unchanged, so `[β]P` reduces to `[rest]P`.
        let names = syntax::names_of(goal.ante.iter().chain(std::iter::once(&**post)));
        for r in store.refinements_of(&goal.ante, a) {
            let Formula::Refines(_, b) = &r.conclusion().succ else {
                continue;
            };
            let parts = syntax::flatten_seq(b);
            let k = parts
                .iter()
                .take_while(|p| matches!(p, Program::AssignAny(y) if !names.contains(y)))
                .count();
            let Some(rest) = syntax::seq_of(&parts[k..]) else {
                continue;
            };
            let inner = Sequent::new(
                goal.ante.clone(),
                Formula::Box(Box::new(rest), post.clone()),
            );
            if store.find(&inner).is_none() {
                continue;
            }
            let target = Sequent::new(goal.ante.clone(), Formula::Box(b.clone(), post.clone()));
            let Ok(pb) = self.prove(
                target,
                &push(path, "refinement: the refined program".into()),
            ) else {
                continue;
            };
            if let Ok(p) = kernel::box_refine(goal, &r, &pb) {
                self.refinements_used.fetch_add(1, Ordering::Relaxed);
                return Some(p);
            }
        }
        None
    }

    /// [`Prover::prove`] once the antecedent has no top-level conjunctions.
    fn prove_split(&self, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
        match &goal.succ {
            Formula::Imply(a, b) => {
                let prem = Sequent::new(with(&goal.ante, (**a).clone()), (**b).clone());
                let p = self.prove(prem, path)?;
                self.k(path, &goal, kernel::imply_r(&goal, &p))
            }
            Formula::And(a, b) => {
                let n = conjunct_count(&goal.succ);
                let (pa, pb) = self.both(
                    (
                        Sequent::new(goal.ante.clone(), (**a).clone()),
                        push(path, format!("∧R left part (of {n} conjuncts)")),
                    ),
                    (
                        Sequent::new(goal.ante.clone(), (**b).clone()),
                        push(path, format!("∧R: {}", short(b))),
                    ),
                )?;
                self.k(path, &goal, kernel::and_r(&goal, &pa, &pb))
            }
            Formula::Equiv(a, b) => {
                let (pa, pb) = self.both(
                    (
                        Sequent::new(with(&goal.ante, (**a).clone()), (**b).clone()),
                        push(path, "↔R →".into()),
                    ),
                    (
                        Sequent::new(with(&goal.ante, (**b).clone()), (**a).clone()),
                        push(path, "↔R ←".into()),
                    ),
                )?;
                self.k(path, &goal, kernel::equiv_r(&goal, &pa, &pb))
            }
            Formula::Forall(vs, body) => {
                let x = &vs[0];
                let y = if goal.ante.iter().any(|f| syntax::free_vars(f).contains(x)) {
                    self.fresh(x, goal.names())
                } else {
                    x.clone()
                };
                let rest = if vs.len() > 1 {
                    Formula::Forall(vs[1..].to_vec(), body.clone())
                } else {
                    (**body).clone()
                };
                let inst = if &y == x {
                    rest
                } else {
                    syntax::subst1(&rest, x, &Term::Var(y.clone()))
                        .ok_or_else(|| self.unsupported(path, &goal, "∀R renaming"))?
                };
                let p = self.prove(Sequent::new(goal.ante.clone(), inst), path)?;
                self.k(path, &goal, kernel::forall_r(&goal, &y, &p))
            }
            Formula::Box(a, post) => self.prove_box(&goal, a, post, path),
            Formula::Refines(..) => crate::refine_tactic::prove_refinement(self, &goal, path),
            f if syntax::is_first_order(f) && goal.ante.iter().all(syntax::is_first_order) => {
                self.prove_arith(goal, path)
            }
            // An arithmetic goal with modal or uninterpreted facts: the arithmetic cannot use
            // them, so hide them (weakening) and prove the rest.
            f if syntax::is_first_order(f) => {
                let ante = goal
                    .ante
                    .iter()
                    .filter(|a| syntax::is_first_order(a))
                    .cloned()
                    .collect();
                let p = self.prove(Sequent::new(ante, goal.succ.clone()), path)?;
                self.k(path, &goal, kernel::weaken(&goal, &p))
            }
            _ => Err(self.unsupported(path, &goal, &outside_fragment(&goal))),
        }
    }

    /// `prove`, remembering whole proofs of identical goals.
    fn prove_memo(&self, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
        let (t, e) = path.limits();
        let key = (goal.clone(), (u128::MAX - t, e));
        if let Some(hit) = self.cache.lock().unwrap().get(&key).cloned() {
            return hit;
        }
        let r = self.prove(goal, path);
        self.cache.lock().unwrap().insert(key, r.clone());
        r
    }

    /// `Γ ⊢ [{body}*]post` by loop induction with invariant `j`.
    fn prove_loop(
        &self,
        goal: &Sequent,
        body: &Program,
        j: &Formula,
        post: &Formula,
        path: &Path,
    ) -> Result<Provable, Failure> {
        let sub = |a: &Program, p: &Formula| Formula::Box(Box::new(a.clone()), Box::new(p.clone()));
        let gc = kernel::constant_context(&goal.ante, body);
        let inner = with(&gc, j.clone());
        let init = Sequent::new(goal.ante.clone(), j.clone());
        let step = Sequent::new(inner.clone(), sub(body, j));
        let use_ = Sequent::new(inner, post.clone());
        let (init_step, pu) = rayon::join(
            || {
                self.both(
                    (init, push(path, "loop init".into())),
                    (step, push(path, "loop step".into())),
                )
            },
            || self.prove(use_, &push(path, "loop use".into())),
        );
        let (pi, ps) = init_step?;
        let pu = pu?;
        self.k(path, goal, kernel::loop_inv(goal, j, &pi, &ps, &pu))
    }

    pub(crate) fn unsupported(&self, path: &Path, goal: &Sequent, why: &str) -> Failure {
        Failure {
            path: path.steps.clone(),
            goal: Box::new(goal.clone()),
            reason: Box::new(FailReason::Unsupported(why.to_string())),
        }
    }

    fn prove_box(
        &self,
        goal: &Sequent,
        a: &Program,
        post: &Formula,
        path: &Path,
    ) -> Result<Provable, Failure> {
        let sub =
            |prog: &Program, p: &Formula| Formula::Box(Box::new(prog.clone()), Box::new(p.clone()));
        match a {
            Program::Assign(x, e) => {
                if syntax::is_first_order(post) {
                    if let Some(inst) = syntax::subst1(post, x, e) {
                        let p = self.prove(Sequent::new(goal.ante.clone(), inst), path)?;
                        return self.k(path, goal, kernel::box_assign(goal, &p));
                    }
                }
                let x0 = self.fresh(x, goal.names());
                let ante = kernel::rename_context(&goal.ante, x, &x0);
                let old = BTreeMap::from([(x.clone(), Term::Var(x0.clone()))]);
                let eq = Formula::Cmp(CmpOp::Eq, Term::Var(x.clone()), syntax::subst_term(e, &old));
                let p = self.prove(Sequent::new(with(&ante, eq), post.clone()), path)?;
                self.k(path, goal, kernel::box_update(goal, &x0, &p))
            }
            Program::AssignAny(x) => {
                let x0 = self.fresh(x, goal.names());
                let ante = kernel::rename_context(&goal.ante, x, &x0);
                let p = self.prove(Sequent::new(ante, post.clone()), path)?;
                self.k(path, goal, kernel::box_update(goal, &x0, &p))
            }
            Program::Test(q) => {
                let p = self.prove(
                    Sequent::new(with(&goal.ante, q.clone()), post.clone()),
                    path,
                )?;
                self.k(path, goal, kernel::box_test(goal, &p))
            }
            Program::Choice(l, r) => {
                let (pa, pb) = self.both(
                    (
                        Sequent::new(goal.ante.clone(), sub(l, post)),
                        push(path, format!("[++] left: {}", short_prog(l))),
                    ),
                    (
                        Sequent::new(goal.ante.clone(), sub(r, post)),
                        push(path, format!("[++] right: {}", short_prog(r))),
                    ),
                )?;
                self.k(path, goal, kernel::box_choice(goal, &pa, &pb))
            }
            Program::Seq(l, r) => {
                let parts = syntax::flatten_seq(a);
                // A long run of assignments (generated straight-line code) in one step: stepping
                // through it costs the sequent's size per assignment, quadratic in all.
                let run = parts
                    .iter()
                    .take_while(|p| kernel::block_step(p).is_some())
                    .count();
                if run >= ASSIGN_BLOCK_MIN {
                    return self.assign_block(goal, &parts[..run], path);
                }
                // A program ending in an ODE, with a first-order postcondition: first try to show
                // that the discrete part re-establishes the postcondition and that the ODE keeps
                // it (the ODE lemma is the same for every branch, so it is proved once).
                if parts.len() >= 2
                    && matches!(parts.last(), Some(Program::Ode(_)))
                    && syntax::is_first_order(post)
                {
                    let front = syntax::seq_of(&parts[..parts.len() - 1]).unwrap();
                    let ode = parts.last().unwrap().clone();
                    let gc = kernel::constant_context(&goal.ante, &front);
                    let lemma = Sequent::new(with(&gc, post.clone()), sub(&ode, post));
                    if let Ok(p2) =
                        self.prove_memo(lemma, &push(path, "ODE keeps the postcondition".into()))
                    {
                        let g1 = Sequent::new(goal.ante.clone(), sub(&front, post));
                        let p1 = self.prove(
                            g1,
                            &push(
                                path,
                                "discrete part re-establishes the postcondition".into(),
                            ),
                        )?;
                        return self.k(
                            path,
                            goal,
                            kernel::box_seq_cut(goal, parts.len() - 1, post, &p1, &p2),
                        );
                    }
                }
                let inner = sub(l, &sub(r, post));
                let p = self.prove(Sequent::new(goal.ante.clone(), inner), path)?;
                self.k(path, goal, kernel::box_seq(goal, &p))
            }
            Program::If(q, l, r) => {
                let neg = Formula::Not(Box::new(q.clone()));
                let else_goal = match r {
                    Some(r) => sub(r, post),
                    None => post.clone(),
                };
                let (pa, pb) = self.both(
                    (
                        Sequent::new(with(&goal.ante, q.clone()), sub(l, post)),
                        push(path, format!("[if] then, {}", short(q))),
                    ),
                    (
                        Sequent::new(with(&goal.ante, neg), else_goal),
                        push(path, format!("[if] else, not {}", short(q))),
                    ),
                )?;
                self.k(path, goal, kernel::box_if(goal, &pa, &pb))
            }
            Program::Loop(body, anns) => {
                let given = match &self.invariant_override {
                    Some(j) => Some(j.clone()),
                    None => anns.iter().find_map(|a| match a {
                        Annotation::Invariant(fs) => Some(syntax::conj(fs.iter().cloned())),
                        Annotation::Variant(_) => None,
                    }),
                };
                if let Some(j) = given {
                    return self.prove_loop(goal, body, &j, post, path);
                }
                // No annotation: the tactic's suggestions, then the prover's own candidates;
                // the first that proves wins, and the first failure is the one reported.
                let mut candidates: Vec<(Formula, &str)> = self
                    .hints
                    .loops
                    .iter()
                    .map(|j| (j.clone(), "tactic"))
                    .collect();
                for j in crate::hints::loop_candidates(&goal.ante, post) {
                    if !candidates.iter().any(|(c, _)| *c == j) {
                        candidates.push((j, "candidate"));
                    }
                }
                let mut first: Option<Failure> = None;
                for (j, from) in &candidates {
                    let cx = push(path, format!("loop invariant ({from}): {}", short(j)));
                    match self.prove_loop(goal, body, j, post, &cx) {
                        Ok(p) => return Ok(p),
                        Err(e) => {
                            first.get_or_insert(e);
                        }
                    }
                }
                Err(first.unwrap_or_else(|| {
                    self.unsupported(
                        path,
                        goal,
                        "loop without @invariant, and no candidate from the tactic, the \
                         precondition or the postcondition (give --invariant)",
                    )
                }))
            }
            Program::Ode(ode) => {
                let mut names = goal.names();
                let tau = self.fresh("tau", names.clone());
                names.insert(tau.clone());
                let s = self.fresh("s", names);
                match kernel::ode_solve_premise(goal, &tau, &s) {
                    Ok((ante, succ)) => {
                        let cx = push(path, "ODE solution".into());
                        let p = crate::ode_tactic::prove_solved(
                            self,
                            ode,
                            post,
                            &tau,
                            Sequent::new(ante, succ),
                            &cx,
                        )?;
                        self.k(path, goal, kernel::ode_solve(goal, &tau, &s, &p))
                    }
                    Err(e) => {
                        let invs: Vec<Formula> = ode
                            .annotations
                            .iter()
                            .filter_map(|a| match a {
                                Annotation::Invariant(fs) => Some(fs.clone()),
                                _ => None,
                            })
                            .flatten()
                            .collect();
                        if !invs.is_empty() {
                            return crate::ode_tactic::prove_by_dinv_with_old(
                                self, goal, ode, &invs, post, path,
                            );
                        }
                        // No annotation: the tactic's cuts (all, in order; then with the
                        // postcondition as one more differential invariant), the postcondition
                        // alone, each cut alone, and the domain alone (differential weakening).
                        let mut tries: Vec<(Vec<Formula>, String)> = Vec::new();
                        let mut groups = vec![self.hints.odes.clone()];
                        if self.hints.ode_groups.len() > 1 {
                            groups.extend(self.hints.ode_groups.iter().cloned());
                        }
                        for (i, g) in groups.iter().filter(|g| !g.is_empty()).enumerate() {
                            let what = if i == 0 {
                                "tactic cuts".to_string()
                            } else {
                                format!("tactic cuts, group {i}")
                            };
                            tries.push((g.clone(), what.clone()));
                            if syntax::is_first_order(post) {
                                let mut then_post = g.clone();
                                then_post.push(post.clone());
                                tries.push((then_post, format!("{what}, then the postcondition")));
                            }
                        }
                        if syntax::is_first_order(post) {
                            tries.push((vec![post.clone()], "postcondition".into()));
                        }
                        if self.hints.odes.len() > 1 {
                            for h in &self.hints.odes {
                                tries.push((vec![h.clone()], format!("tactic cut {}", short(h))));
                            }
                        }
                        if ode.domain.is_some() {
                            tries.push((Vec::new(), "domain".into()));
                        }
                        let mut first: Option<Failure> = None;
                        for (invs, from) in &tries {
                            let cx = push(path, format!("ODE invariant ({from})"));
                            match crate::ode_tactic::prove_by_dinv_with_old(
                                self, goal, ode, invs, post, &cx,
                            ) {
                                Ok(p) => return Ok(p),
                                Err(f) => {
                                    first.get_or_insert(f);
                                }
                            }
                        }
                        Err(first.unwrap_or_else(|| self.fail(path, goal, e)))
                    }
                }
            }
            // An uninterpreted program may do anything: only a postcondition it cannot change
            // (no free variables) can be shown, by vacuity.
            Program::Const(_) if syntax::free_vars(post).is_empty() => {
                let p = self.prove(Sequent::new(goal.ante.clone(), post.clone()), path)?;
                self.k(path, goal, kernel::box_vacuous(goal, &p))
            }
            Program::Const(n) => {
                Err(self.unsupported(path, goal, &format!("unexpanded program constant {n}")))
            }
        }
    }

    /// First-order goals: equations, case splits, denominators, then the oracles.
    /// `Γ ⊢ [a1;…;ak;rest]P` by [`kernel::box_assign_block`] over the leading assignments
    /// `block`, naming each assigned variable's old value afresh.
    fn assign_block(
        &self,
        goal: &Sequent,
        block: &[Program],
        path: &Path,
    ) -> Result<Provable, Failure> {
        let mut taken = goal.names();
        taken.extend(self.reserved.iter().cloned());
        let mut supply = logic::symbols::FreshNames::avoiding(taken);
        let olds: Vec<String> = block
            .iter()
            .map(|p| supply.name(kernel::block_step(p).expect("a block step").0))
            .collect();
        let premise =
            kernel::assign_block_premise(goal, &olds).map_err(|e| self.fail(path, goal, e))?;
        let p = self.prove(
            premise,
            &push(path, format!("[:=] block of {} assignments", block.len())),
        )?;
        self.k(path, goal, kernel::box_assign_block(goal, &olds, &p))
    }

    fn prove_arith(&self, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
        // Drop trivial facts.
        if let Some(i) = goal.ante.iter().position(|f| *f == Formula::True) {
            let mut ante = goal.ante.clone();
            ante.remove(i);
            let p = self.prove(Sequent::new(ante, goal.succ.clone()), path)?;
            return self.k(path, &goal, kernel::weaken(&goal, &p));
        }
        // Substitute equations x = e.
        if let Some((i, x, e)) = find_equation(&goal.ante) {
            let mut ante = Vec::new();
            for (j, f) in goal.ante.iter().enumerate() {
                if j != i {
                    ante.push(
                        syntax::subst1(f, &x, &e)
                            .ok_or_else(|| self.unsupported(path, &goal, "=L"))?,
                    );
                }
            }
            let succ = syntax::subst1(&goal.succ, &x, &e)
                .ok_or_else(|| self.unsupported(path, &goal, "=L"))?;
            let p = self.prove(Sequent::new(ante, succ), path)?;
            return self.k(path, &goal, kernel::eq_subst(&goal, i, &p));
        }
        if is_large(&goal) {
            return self.close_leaf(goal, path);
        }
        // The library's `abs`, `min`, `max`: split on their cases (polynomial goals for the
        // oracles and the sign decision) while there are few; beyond that the oracle gets
        // them as `ite` terms.
        if let Some(app) = interpreted_application(&goal) {
            let Term::FuncApp(f, args) = &app else {
                unreachable!("an application")
            };
            let (a, b, x, y) = logic::symbols::interpreted_case(f, args).expect("supported");
            let case = |by: &Term, cond: Formula| {
                let mut ante: Vec<Formula> = goal
                    .ante
                    .iter()
                    .map(|g| kernel::replace_term(g, &app, by))
                    .collect();
                ante.push(cond);
                Sequent::new(ante, kernel::replace_term(&goal.succ, &app, by))
            };
            let lt = Formula::Cmp(CmpOp::Lt, a.clone(), b.clone());
            let ge = Formula::Cmp(CmpOp::Ge, a, b);
            let name = logic::symbols::short_name(f);
            let (pa, pb) = self.both(
                (
                    case(&x, lt.clone()),
                    push(path, format!("{name} case {}", short(&lt))),
                ),
                (
                    case(&y, ge.clone()),
                    push(path, format!("{name} case {}", short(&ge))),
                ),
            )?;
            return self.k(
                path,
                &goal,
                kernel::interpreted_cases(&goal, &app, &pa, &pb),
            );
        }
        // Split antecedent disjunctions into cases, but only when the goal resists as a whole
        // (the solver handles propositional structure itself; splitting multiplies goals).
        // Split the most relevant disjunction first: the one with the fewest variables that the
        // goal does not mention (facts about overwritten values come last).
        let succ_vars = syntax::free_vars(&goal.succ).names;
        let best = goal
            .ante
            .iter()
            .enumerate()
            .filter(|(_, f)| matches!(f, Formula::Or(..)))
            .min_by_key(|(_, f)| syntax::free_vars(f).names.difference(&succ_vars).count())
            .map(|(i, _)| i);
        if let Some(i) = best {
            let quick = path.quick(QUICK_MS);
            match self.close_leaf(goal.clone(), &quick) {
                Ok(p) => return Ok(p),
                Err(f) if !f.is_unknown() => return Err(f),
                Err(_) => {}
            }
            let Formula::Or(a, b) = &goal.ante[i] else {
                unreachable!()
            };
            let mut rest = goal.ante.clone();
            rest.remove(i);
            let total = disjunct_count(&goal.ante[i]);
            let (pa, pb) = self.both(
                (
                    Sequent::new(with(&rest, (**a).clone()), goal.succ.clone()),
                    push(path, format!("∨L first {} of {total} cases", total - 1)),
                ),
                (
                    Sequent::new(with(&rest, (**b).clone()), goal.succ.clone()),
                    push(path, format!("∨L case: {}", short(b))),
                ),
            )?;
            return self.k(path, &goal, kernel::or_l(&goal, i, &pa, &pb));
        }
        // A goal that resists a quick attempt: try to chain it through a hypothesis first.
        if ordered(&goal.succ).is_some() {
            // On a quick path the first attempt uses the path's own limits, so that the attempt
            // after a failed chain below is a cache hit (an attempt at half the limit first, and
            // at the full limit after, cost 1.5 times as much on goals that resist both).
            let first = if path.effort.is_some() {
                path.clone()
            } else {
                path.quick(QUICK_MS)
            };
            match self.close_leaf(goal.clone(), &first) {
                Ok(p) => return Ok(p),
                Err(f) if !f.is_unknown() => return Err(f),
                Err(_) => {}
            }
            if let Some(p) = self.chain(&goal, path) {
                return Ok(p);
            }
        }
        self.close_leaf(goal, path)
    }

    /// Transitivity through a hypothesis: for the goal `Γ ⊢ lo ⊲ hi` and a hypothesis `c ◁ d` in
    /// `Γ`, prove `lo ≤ c` and `d ≤ hi` separately, each from only the hypotheses about its own
    /// variables (weakening: fewer assumptions, so still a proof of the goal), then conclude by
    /// cuts. This is how a safe-distance argument goes: the follower's stopping point at time τ
    /// is at most the guard's bound, the leader's is at least where it was. A strict goal needs
    /// a strict hypothesis. Each part is small, where the whole goal mixes both cars' motion.
    fn chain(&self, goal: &Sequent, path: &Path) -> Option<Provable> {
        let (lo, hi, strict) = ordered(&goal.succ)?;
        let goal_vars = syntax::free_vars(&goal.succ).names;
        let mut candidates: Vec<(usize, Term, Term, &Formula)> = goal
            .ante
            .iter()
            .filter_map(|h| ordered(h).map(|o| (o, h)))
            .filter(|((_, _, s), _)| *s || !strict)
            .map(|((c, d, _), h)| {
                let f = Formula::Cmp(CmpOp::Le, c.clone(), d.clone());
                let shared = syntax::free_vars(&f).names.intersection(&goal_vars).count();
                (shared, c, d, h)
            })
            .filter(|(shared, ..)| *shared > 0)
            .collect();
        candidates.sort_by_key(|c| std::cmp::Reverse(c.0));
        let limit = path.quick(8 * QUICK_MS);
        for (_, c, d, hyp) in candidates.into_iter().take(3) {
            let left = Formula::Cmp(CmpOp::Le, lo.clone(), c.clone());
            let right = Formula::Cmp(CmpOp::Le, d.clone(), hi.clone());
            let relevant = |f: &Formula| {
                let vs = syntax::free_vars(f);
                let ante: Vec<Formula> = goal
                    .ante
                    .iter()
                    .filter(|a| syntax::free_vars(a).is_subset(&vs))
                    .cloned()
                    .collect();
                Sequent::new(ante, f.clone())
            };
            let cx = push(&limit, format!("chain through {}", short(hyp)));
            let Ok(p1) = self.prove(relevant(&left), &push(&cx, "lower part".into())) else {
                continue;
            };
            let Ok(p2) = self.prove(relevant(&right), &push(&cx, "upper part".into())) else {
                continue;
            };
            if let Some(q) = self.transitivity(goal, hyp, (&left, &p1), (&right, &p2), &cx) {
                return Some(q);
            }
        }
        None
    }

    /// Concludes `Γ ⊢ lo ⊲ hi` from proofs of `lo ≤ c` and `d ≤ hi` (from parts of `Γ`) and the
    /// hypothesis `c ◁ d ∈ Γ`, by derived reasoning only: the schematic lemma
    /// `A ≤ C, C ◁ D, D ≤ H ⊢ A ⊲ H` over fixed variable names (linear, so the oracle decides
    /// it at once, and identical for every use, so it is asked once per run), instantiated with
    /// `A, C, D, H := lo, c, d, hi` by the kernel's substitution rule, then two cuts.
    fn transitivity(
        &self,
        goal: &Sequent,
        hyp: &Formula,
        (left, p1): (&Formula, &Provable),
        (right, p2): (&Formula, &Provable),
        path: &Path,
    ) -> Option<Provable> {
        let (lo, hi, _) = ordered(&goal.succ)?;
        let (c, d, _) = ordered(hyp)?;
        let v = |n: &str| Term::Var(n.to_string());
        // The schematic atoms keep the orientation of the goal's and the hypothesis' own atoms.
        let schematic = |f: &Formula, small: &str, big: &str| match f {
            Formula::Cmp(op @ (CmpOp::Lt | CmpOp::Le), _, _) => Formula::Cmp(*op, v(small), v(big)),
            Formula::Cmp(op, _, _) => Formula::Cmp(*op, v(big), v(small)),
            _ => unreachable!("ordered"),
        };
        let lemma = Sequent::new(
            vec![
                Formula::Cmp(CmpOp::Le, v("transA"), v("transC")),
                schematic(hyp, "transC", "transD"),
                Formula::Cmp(CmpOp::Le, v("transD"), v("transH")),
            ],
            schematic(&goal.succ, "transA", "transH"),
        );
        let sigma = BTreeMap::from([
            ("transA".to_string(), lo),
            ("transC".to_string(), c),
            ("transD".to_string(), d),
            ("transH".to_string(), hi),
        ]);
        let pl = self.close_leaf(lemma, &path.quick(QUICK_MS)).ok()?;
        let instance = Sequent::new(
            vec![left.clone(), hyp.clone(), right.clone()],
            goal.succ.clone(),
        );
        let pi = kernel::instantiate(&instance, &sigma, &pl).ok()?;
        let both = Sequent::new(
            with(&with(&goal.ante, left.clone()), right.clone()),
            goal.succ.clone(),
        );
        let pb = kernel::weaken(&both, &pi).ok()?;
        let one = Sequent::new(with(&goal.ante, left.clone()), goal.succ.clone());
        let po = kernel::cut(&one, right, p2, &pb).ok()?;
        kernel::cut(goal, left, p1, &po).ok()
    }

    /// Clears denominators whose signs can be certified, then asks the oracles (cached).
    fn close_leaf(&self, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
        let key = (goal, path.limits());
        if let Some(hit) = self.cache.lock().unwrap().get(&key).cloned() {
            self.cache_hits.fetch_add(1, Ordering::Relaxed);
            return hit.map_err(|mut f| {
                f.path = path.steps.clone();
                f
            });
        }
        let result = self.close_leaf_uncached(&key.0, path);
        self.cache.lock().unwrap().insert(key, result.clone());
        result
    }

    fn close_leaf_uncached(&self, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
        if is_large(goal) {
            return self.close_goal(goal, path);
        }
        match self.close_leaf_attempt(goal, path) {
            Err(f) if f.is_unknown() && path.effort.is_none() => {
                // The quick structural checks may have been cut short: with the full limits here,
                // retry them before giving up.
                if let Some(p) = self.by_abstraction(goal, path, true) {
                    return Ok(p);
                }
                if goal.succ != Formula::False && !goal.ante.is_empty() {
                    let contra = Sequent::new(goal.ante.clone(), Formula::False);
                    if let Ok(p) = self.ask(&contra, path, &contra) {
                        let with_false =
                            Sequent::new(with(&goal.ante, Formula::False), goal.succ.clone());
                        if let Ok(pf) = kernel::close(&with_false) {
                            if let Ok(p) = kernel::cut(goal, &Formula::False, &p, &pf) {
                                return Ok(p);
                            }
                        }
                    }
                }
                Err(f)
            }
            other => other,
        }
    }

    fn close_leaf_attempt(&self, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
        // Cheap first: is the goal valid by its Boolean-linear structure alone?
        let quick = push(
            &path.quick(2 * QUICK_MS),
            "(propositional abstraction)".into(),
        );
        if let Some(p) = self.by_abstraction(goal, &quick, false) {
            return Ok(p);
        }
        // Cheap too: are the facts contradictory by themselves (an infeasible branch)?
        let contradictory = || {
            if goal.succ == Formula::False || goal.ante.is_empty() {
                return None;
            }
            let contra = Sequent::new(goal.ante.clone(), Formula::False);
            let quick = push(&path.quick(QUICK_MS), "(contradictory facts?)".into());
            let p = self.close_quietly(&contra, &quick).ok()?;
            let with_false = Sequent::new(with(&goal.ante, Formula::False), goal.succ.clone());
            let pf = kernel::close(&with_false).ok()?;
            kernel::cut(goal, &Formula::False, &p, &pf).ok()
        };
        // With the full limits, check that first (the goal itself could take the whole limit).
        // A quick attempt asks the goal first and the facts only when the goal is undecided: a
        // counterexample to the goal shows the facts consistent, and most goals are decided
        // (measured on the model: 55-60 of ~200 queries per entry were consistency checks
        // answered "consistent", at about 5 ms each).
        if path.effort.is_none() {
            if let Some(p) = contradictory() {
                return Ok(p);
            }
            return self.close_goal(goal, path);
        }
        match self.close_goal(goal, path) {
            Err(f) if f.is_unknown() => contradictory().ok_or(f),
            other => other,
        }
    }

    /// Clears denominators with certified signs and asks the oracles.
    fn close_goal(&self, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
        let mut dens = Vec::new();
        for f in goal.ante.iter().chain(std::iter::once(&goal.succ)) {
            clear::denominators(f, &mut dens);
        }
        let mut facts = Vec::new();
        for d in dens.iter().filter(|d| d.as_constant().is_none()) {
            if let Some(p) = self.certify_sign(goal, d) {
                facts.push(p);
            }
        }
        if !facts.is_empty() {
            let signs: Vec<(Poly, clear::Sign)> = facts
                .iter()
                .filter_map(|p| match &p.conclusion().succ {
                    Formula::Cmp(CmpOp::Gt, q, _) => {
                        Some((Poly::from_term(q).ok()?, clear::Sign::Positive))
                    }
                    Formula::Cmp(CmpOp::Lt, q, _) => {
                        Some((Poly::from_term(q).ok()?, clear::Sign::Negative))
                    }
                    _ => None,
                })
                .collect();
            let ante: Vec<Formula> = goal
                .ante
                .iter()
                .map(|f| clear::clear_formula(f, &signs))
                .collect();
            let succ = clear::clear_formula(&goal.succ, &signs);
            let cleared = Sequent::new(ante, succ);
            let p = self.ask(&cleared, path, goal)?;
            return self.k(path, goal, kernel::clear_div(goal, &facts, &p));
        }
        self.ask(goal, path, goal)
    }

    /// A quick attempt (abstraction, then the oracles) without further case analysis.
    fn close_quietly(&self, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
        if let Some(p) = self.by_abstraction(goal, path, true) {
            return Ok(p);
        }
        self.ask(goal, path, goal)
    }

    /// The goal from its Boolean-linear abstraction: decided by sign classes in the kernel when
    /// small enough (no oracle call; measured: 300-400 of the ~600 queries of the NN loop's
    /// direct proof were abstractions, at about 5 ms each), else asked. `same_too`: ask even when
    /// the abstraction is the goal itself.
    fn by_abstraction(&self, goal: &Sequent, path: &Path, same_too: bool) -> Option<Provable> {
        let verdict = if self.decide_signs {
            kernel::abstraction_verdict(goal)
        } else {
            kernel::SignVerdict::Undecided
        };
        match verdict {
            kernel::SignVerdict::Valid => kernel::close_by_signs(goal).ok(),
            kernel::SignVerdict::Invalid => None,
            kernel::SignVerdict::Undecided => {
                let abs = kernel::abstraction(goal)?;
                if abs == *goal && !same_too {
                    return None;
                }
                let p = self.ask(&abs, path, &abs).ok()?;
                kernel::close_by_abstraction(goal, &p).ok()
            }
        }
    }

    /// One oracle call; failures are reported against `original` (the goal before clearing), and
    /// counterexamples are re-checked on it.
    fn ask(&self, goal: &Sequent, path: &Path, original: &Sequent) -> Result<Provable, Failure> {
        let oracles: Vec<(&str, &(dyn ArithOracle + Sync))> =
            self.oracles.iter().map(|(n, o)| (*n, *o)).collect();
        let opts = QueryOptions {
            timeout: Some(path.timeout),
        };
        let r = self.oracle_call(goal, &oracles, &opts, path);
        r.map_err(|e| self.fail(path, original, e))
    }

    /// One query to the kernel's arithmetic rule, counted, timed (wall and thread CPU) and, when
    /// profiling, recorded.
    fn oracle_call(
        &self,
        goal: &Sequent,
        oracles: &[(&str, &(dyn ArithOracle + Sync))],
        opts: &QueryOptions,
        path: &Path,
    ) -> Result<Provable, KernelError> {
        self.arith_goals.fetch_add(1, Ordering::Relaxed);
        let start = Instant::now();
        let cpu0 = crate::cpu::thread_seconds();
        let r = kernel::close_arith(goal, oracles, opts, path.effort);
        let cpu = (crate::cpu::thread_seconds() - cpu0).max(0.0);
        let wall = start.elapsed();
        self.arith_nanos
            .fetch_add(wall.as_nanos() as u64, Ordering::Relaxed);
        self.arith_cpu_nanos
            .fetch_add((cpu * 1e9) as u64, Ordering::Relaxed);
        let verdict = match &r {
            Ok(_) => "valid",
            Err(KernelError::NotValid(v)) if matches!(**v, Validity::Invalid(_)) => "invalid",
            Err(_) => "unknown",
        };
        if std::env::var_os("PROVER_TRACE").is_some() {
            eprintln!(
                "[prover] {:.3}s {verdict} {}",
                wall.as_secs_f64(),
                path.steps.join(" / ")
            );
        }
        if let Some(records) = &self.profile {
            let (atoms, vars, degree) = QueryRecord::shape(goal);
            let tail = path.steps.len().saturating_sub(3);
            records.lock().unwrap().push(QueryRecord {
                wall_s: wall.as_secs_f64(),
                cpu_s: cpu,
                verdict,
                quick: path.effort.is_some(),
                hypotheses: goal.ante.len(),
                atoms,
                vars,
                degree,
                branch: path.steps[tail..].join(" / "),
            });
        }
        r
    }

    /// A proof of `Γ ⊢ d > 0` or `Γ ⊢ d < 0` from the sign-relevant (division-free, low-degree)
    /// part of the context, if the oracle finds one quickly.
    fn certify_sign(&self, goal: &Sequent, d: &Poly) -> Option<Provable> {
        let small: Vec<Formula> = goal
            .ante
            .iter()
            .filter(|f| {
                let mut ds = Vec::new();
                clear::denominators(f, &mut ds);
                ds.is_empty() && matches!(f, Formula::Cmp(..)) && atom_degree(f) <= 2
            })
            .cloned()
            .collect();
        // A sign proved before from facts the goal has too: reuse it (weakening).
        if let Some(ps) = self.sign_proofs.lock().unwrap().get(d) {
            if let Some(p) = ps
                .iter()
                .find(|p| p.conclusion().ante.iter().all(|f| goal.ante.contains(f)))
            {
                return Some(p.clone());
            }
        }
        let key = (small.clone(), d.clone());
        if let Some(hit) = self.sign_cache.lock().unwrap().get(&key).cloned() {
            return hit;
        }
        // First from the facts near `d` (those sharing a variable with it, and those about only
        // the variables of these): a proof from fewer facts is reusable by more goals, and the
        // query is smaller. Then from all the sign-relevant facts.
        let mut vars = syntax::term_free_vars(&d.to_term());
        let near: Vec<&Formula> = small
            .iter()
            .filter(|f| !syntax::free_vars(f).names.is_disjoint(&vars))
            .collect();
        for f in &near {
            vars.extend(syntax::free_vars(f).names);
        }
        let near: Vec<Formula> = small
            .iter()
            .filter(|f| syntax::free_vars(f).names.is_subset(&vars))
            .cloned()
            .collect();
        let mut contexts = vec![small.clone()];
        if near.len() < small.len() {
            contexts.insert(0, near);
        }
        let oracles: Vec<(&str, &(dyn ArithOracle + Sync))> =
            self.oracles.iter().map(|(n, o)| (*n, *o)).collect();
        let short =
            Path::root(self.opts.timeout.unwrap_or(std::time::Duration::MAX)).quick(2 * QUICK_MS);
        let short_opts = QueryOptions {
            timeout: Some(short.timeout),
        };
        let mut result = None;
        'contexts: for ctx in contexts {
            for op in [CmpOp::Gt, CmpOp::Lt] {
                let s = Sequent::new(ctx.clone(), Formula::Cmp(op, d.to_term(), Term::int(0)));
                let sign_path = Path {
                    steps: vec![format!("sign of a denominator ({})", self::short(&s.succ))],
                    ..short.clone()
                };
                match self.oracle_call(&s, &oracles, &short_opts, &sign_path) {
                    Ok(p) => {
                        // Its context is a subset of the goal's, which is all `clear_div` asks
                        // for.
                        result = Some(p);
                        break 'contexts;
                    }
                    // The facts allow `d = 0`: neither sign follows from them.
                    Err(KernelError::NotValid(v)) if zero_at(d, &v) => continue 'contexts,
                    Err(_) => {}
                }
            }
        }
        if let Some(p) = &result {
            self.sign_proofs
                .lock()
                .unwrap()
                .entry(d.clone())
                .or_default()
                .push(p.clone());
        }
        self.sign_cache.lock().unwrap().insert(key, result.clone());
        result
    }
}

/// Is `d` zero at the counterexample of `v` (exact rational values; unassigned names are free,
/// so only a `d` over assigned names counts)?
fn zero_at(d: &Poly, v: &Validity) -> bool {
    let Validity::Invalid(cex) = v else {
        return false;
    };
    let Some(env) = cex.rational_valuation() else {
        return false;
    };
    d.eval(|s| env.get(&s.key()).cloned())
        .is_some_and(|x| x == logic::Rational::from_integer(0.into()))
}

fn atom_degree(f: &Formula) -> u32 {
    match f {
        Formula::Cmp(_, a, b) => {
            let (Ok(pa), Ok(pb)) = (Poly::from_term(a), Poly::from_term(b)) else {
                return u32::MAX;
            };
            (pa - pb).degree()
        }
        _ => u32::MAX,
    }
}

/// Exact re-check of a counterexample. Irrational (algebraic) values are replaced by rationals
/// next to their floating-point approximations; the rounded state is kept only if exact
/// evaluation confirms that it still violates the goal.
fn rationalize(
    goal: &Sequent,
    values: BTreeMap<String, smt::ModelValue>,
) -> (BTreeMap<String, smt::ModelValue>, Option<bool>) {
    let direct = confirm(goal, &values);
    if direct.is_some() {
        return (values, direct);
    }
    let rounded: Option<BTreeMap<String, smt::ModelValue>> = values
        .iter()
        .map(|(k, v)| {
            let r = match v {
                smt::ModelValue::Rational(r) => r.clone(),
                smt::ModelValue::Algebraic { approx, .. } => logic::Rational::from_float(*approx)?,
            };
            Some((k.clone(), smt::ModelValue::Rational(r)))
        })
        .collect();
    match rounded {
        Some(r) if confirm(goal, &r) == Some(true) => (r, Some(true)),
        _ => (values, None),
    }
}

/// Re-checks a counterexample by exact rational evaluation of the goal `∧Γ → φ`: `Some(true)`
/// when the goal is really false there.
pub fn confirm(goal: &Sequent, values: &BTreeMap<String, smt::ModelValue>) -> Option<bool> {
    let mut env: BTreeMap<String, logic::Rational> = BTreeMap::new();
    for (k, v) in values {
        match v {
            smt::ModelValue::Rational(r) => {
                env.insert(k.clone(), r.clone());
            }
            smt::ModelValue::Algebraic { .. } => return None,
        }
    }
    // Symbols the solver left unconstrained do not matter; give them 0 (by key: `x` and `x()`
    // are different symbols).
    for k in logic::symbols::arith_keys(&goal.as_formula()) {
        env.entry(k)
            .or_insert_with(|| logic::Rational::from_integer(0.into()));
    }
    match kleene(&goal.as_formula(), &env) {
        Tri::False => Some(true),
        Tri::True => Some(false),
        Tri::Unknown => None,
    }
}

/// Kleene evaluation: an atom that cannot be evaluated exactly (division by zero) is unknown,
/// so a `False` verdict holds for every reading of division by zero.
fn kleene(f: &Formula, env: &BTreeMap<String, logic::Rational>) -> Tri {
    match f {
        Formula::True => Tri::True,
        Formula::False => Tri::False,
        Formula::Cmp(..) => match logic::eval::eval_formula_exact(f, env) {
            Ok(true) => Tri::True,
            Ok(false) => Tri::False,
            Err(_) => Tri::Unknown,
        },
        Formula::Not(a) => !kleene(a, env),
        Formula::And(a, b) => kleene(a, env).and(kleene(b, env)),
        Formula::Or(a, b) => kleene(a, env).or(kleene(b, env)),
        Formula::Imply(a, b) => kleene(a, env).imply(kleene(b, env)),
        Formula::Equiv(a, b) => kleene(a, env).equiv(kleene(b, env)),
        _ => Tri::Unknown,
    }
}

/// `a ~ b` with `~` an order comparison, as `(lo, hi, strict)` meaning `lo < hi` / `lo ≤ hi`.
pub fn ordered(f: &Formula) -> Option<(Term, Term, bool)> {
    match f {
        Formula::Cmp(CmpOp::Lt, a, b) => Some((a.clone(), b.clone(), true)),
        Formula::Cmp(CmpOp::Le, a, b) => Some((a.clone(), b.clone(), false)),
        Formula::Cmp(CmpOp::Gt, a, b) => Some((b.clone(), a.clone(), true)),
        Formula::Cmp(CmpOp::Ge, a, b) => Some((b.clone(), a.clone(), false)),
        _ => None,
    }
}

/// Runs of at least this many assignments are handled as one block
/// ([`kernel::box_assign_block`]); shorter ones step by step, where substituting into a
/// first-order postcondition keeps goals free of extra names.
const ASSIGN_BLOCK_MIN: usize = 8;

/// Goals with more atoms than this (generated straight-line code) go to the oracle as they
/// are, with the path's limits: the quick attempts, the abstraction, the consistency check and
/// the case splits each cost about as much as the query itself there, and rarely help.
const LARGE_GOAL_ATOMS: usize = 1_000;

fn is_large(goal: &Sequent) -> bool {
    let mut atoms = 0;
    let mut todo: Vec<&Formula> = goal.ante.iter().chain([&goal.succ]).collect();
    while let Some(f) = todo.pop() {
        match f {
            Formula::Cmp(..) => {
                atoms += 1;
                if atoms > LARGE_GOAL_ATOMS {
                    return true;
                }
            }
            Formula::Not(a) | Formula::Forall(_, a) | Formula::Exists(_, a) => todo.push(a),
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Imply(a, b)
            | Formula::Equiv(a, b) => {
                todo.push(a);
                todo.push(b);
            }
            _ => {}
        }
    }
    false
}

/// Above this many equations the antecedent goes to the oracle as it is: substituting them one
/// at a time costs the sequent's size per equation, and repeated substitution can blow terms up
/// exponentially (`x1 = x0*x0, x2 = x1*x1, …`), where the solver eliminates them itself.
const EQ_SUBST_MAX: usize = 64;

fn find_equation(ante: &[Formula]) -> Option<(usize, String, Term)> {
    let equations = ante
        .iter()
        .filter(|f| matches!(f, Formula::Cmp(CmpOp::Eq, ..)))
        .count();
    if equations > EQ_SUBST_MAX {
        return None;
    }
    for (i, f) in ante.iter().enumerate() {
        if let Formula::Cmp(CmpOp::Eq, l, r) = f {
            for (v, e) in [(l, r), (r, l)] {
                if let Term::Var(x) = v {
                    if !syntax::term_free_vars(e).contains(x) {
                        return Some((i, x.clone(), e.clone()));
                    }
                }
            }
        }
    }
    None
}

pub(crate) fn with(ante: &[Formula], f: Formula) -> Vec<Formula> {
    let mut v = ante.to_vec();
    v.push(f);
    v
}

pub(crate) fn push(path: &Path, s: String) -> Path {
    let mut p = path.clone();
    p.steps.push(s);
    p
}

fn conjunct_count(f: &Formula) -> usize {
    match f {
        Formula::And(a, b) => conjunct_count(a) + conjunct_count(b),
        _ => 1,
    }
}

fn disjunct_count(f: &Formula) -> usize {
    match f {
        Formula::Or(a, b) => disjunct_count(a) + disjunct_count(b),
        _ => 1,
    }
}

/// A formula printed and cut to a readable length.
pub fn short(f: &Formula) -> String {
    cut(&logic::printer::print_formula(f), 160)
}

fn short_prog(p: &Program) -> String {
    cut(&logic::printer::print_program(p), 100)
}

fn cut(s: &str, n: usize) -> String {
    let s = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if s.chars().count() <= n {
        s
    } else {
        format!("{}…", s.chars().take(n).collect::<String>())
    }
}

/// Why a goal is outside the supported fragment, naming the function symbol responsible where
/// there is one.
fn outside_fragment(goal: &Sequent) -> String {
    use logic::symbols::{interpreted, short_name, Interpreted, Symbol};
    let mut syms = std::collections::BTreeSet::new();
    for f in goal.ante.iter().chain(std::iter::once(&goal.succ)) {
        logic::symbols::formula_symbols(f, &mut syms);
    }
    for s in &syms {
        if let Symbol::Func(n, k) = s {
            match interpreted(n) {
                Some(Interpreted::Unsupported) => {
                    return format!(
                        "`{}` is an interpreted function without a decision procedure here \
                         (dlguard decides kyx.math's abs, min and max; exp, sin, cos, sqrt, pi \
                         and user interpretations are refused rather than treated as \
                         uninterpreted)",
                        short_name(n)
                    )
                }
                None if *k > 0 => {
                    return format!(
                        "`{n}` is an uninterpreted function symbol applied to arguments: \
                         arithmetic over uninterpreted functions is not supported (for the \
                         absolute value, minimum or maximum, `import kyx.math.{n};`)"
                    )
                }
                _ => {}
            }
        }
    }
    "formula outside the supported fragment (diamonds, predicates, differentials)".into()
}

/// Most distinct `abs`/`min`/`max` applications a goal is split on (2^n cases); with more the
/// oracle decides them as `ite` terms.
const MAX_CASE_SPLITS: usize = 3;

/// An innermost application of a supported interpreted function in a quantifier-free
/// first-order goal with at most [`MAX_CASE_SPLITS`] of them.
fn interpreted_application(goal: &Sequent) -> Option<Term> {
    let mut apps: Vec<Term> = Vec::new();
    for f in goal.ante.iter().chain(std::iter::once(&goal.succ)) {
        if !syntax::is_first_order(f) || f.has_quantifier() {
            return None;
        }
        collect_apps(f, &mut apps);
    }
    if apps.is_empty() || apps.len() > MAX_CASE_SPLITS {
        return None;
    }
    apps.into_iter().next()
}

/// Distinct supported interpreted applications, innermost first.
fn collect_apps(f: &Formula, out: &mut Vec<Term>) {
    fn term(t: &Term, out: &mut Vec<Term>) {
        match t {
            Term::FuncApp(f, args) => {
                args.iter().for_each(|a| term(a, out));
                if logic::symbols::interpreted_case(f, args).is_some() && !out.contains(t) {
                    out.push(t.clone());
                }
            }
            Term::Neg(a) => term(a, out),
            Term::Add(a, b)
            | Term::Sub(a, b)
            | Term::Mul(a, b)
            | Term::Div(a, b)
            | Term::Pow(a, b) => {
                term(a, out);
                term(b, out);
            }
            _ => {}
        }
    }
    match f {
        Formula::Cmp(_, a, b) => {
            term(a, out);
            term(b, out);
        }
        Formula::Not(a) => collect_apps(a, out),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            collect_apps(a, out);
            collect_apps(b, out);
        }
        _ => {}
    }
}
