//! The proof-search context every tactic shares: [`Prover`] (the oracles, the options, the
//! entry's hints, the caches and counters of one proof attempt) and the steps that every tactic
//! uses to recurse and to report: [`Prover::prove`] (back into the dispatcher), proving two goals
//! in parallel, memoised proofs, fresh names, and turning kernel errors into [`Failure`]s.
//!
//! Not for: any tactic. This module calls none of the goal-kind modules; the recursion goes
//! through the dispatcher function the prover is built with (`tactic::dispatch` passes its own in
//! [`Prover::new`]), so that a goal-kind module can prove its sub-goals without depending on the
//! dispatcher that depends on it.

use super::failure::{rationalize, FailReason, Failure};
use super::lemmas::LemmaStore;
use super::path::{Limits, Path};
use crate::kernel::{KernelError, Provable, Sequent};
use crate::profile::QueryRecord;
use crate::syntax::{self, Names};
use logic::ast::{Formula, Program};
use logic::poly::Poly;
use smt::{ArithOracle, QueryOptions, Validity};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

/// Certified signs of divisors, by (context used, divisor).
pub(super) type SignCache = HashMap<(Vec<Formula>, Poly), Option<Provable>>;

/// The search a [`Prover`] recurses into: the dispatcher that looks at a goal's kind and calls
/// the tactic for it.
pub(super) type Dispatch<'a> = fn(&Prover<'a>, Sequent, &Path) -> Result<Provable, Failure>;

/// Settings of one proof attempt.
pub struct Prover<'a> {
    pub oracles: Vec<(&'a str, &'a (dyn ArithOracle + Sync))>,
    pub opts: QueryOptions,
    /// Invariants to use instead of a loop's `@invariant` annotation.
    pub invariant_override: Option<Formula>,
    /// Untrusted invariant suggestions for loops and ODEs without annotations (the entry's
    /// tactic text, see [`crate::hints`]); the prover's own candidates are tried after them.
    pub hints: crate::hints::Hints,
    /// Proofs and failures of goals, by goal and limits (leaves, and memoised whole goals).
    pub(super) cache: Mutex<HashMap<(Sequent, Limits), Result<Provable, Failure>>>,
    pub(super) sign_cache: Mutex<SignCache>,
    /// Proved signs of divisors, by divisor (reused when their facts are among a goal's).
    pub(super) sign_proofs: Mutex<HashMap<Poly, Vec<Provable>>>,
    pub arith_goals: AtomicUsize,
    pub cache_hits: AtomicUsize,
    /// Proved modal lemmas shared with other entries of the same run (see [`LemmaStore`]).
    pub lemmas: Option<std::sync::Arc<LemmaStore>>,
    /// Goals closed by a lemma from the store.
    pub lemmas_reused: AtomicUsize,
    /// Goals proved through a stored refinement (see [`LemmaStore`]).
    pub refinements_used: AtomicUsize,
    pub(super) arith_nanos: AtomicU64,
    pub(super) arith_cpu_nanos: AtomicU64,
    /// Every oracle query, when profiling (`None`: not recorded).
    pub profile: Option<Mutex<Vec<QueryRecord>>>,
    /// Decide Boolean-linear abstractions in the kernel ([`crate::kernel::close_by_signs`])
    /// instead of asking the oracles. Off in cross-check mode, so that every arithmetic fact the
    /// proof uses is confirmed by a second solver.
    pub decide_signs: bool,
    /// Names the tactics' fresh names avoid besides those of the goal: the entry's declarations
    /// and definitions (soundness only needs freshness for the goal, which the kernel checks;
    /// this keeps invented names from looking like the user's).
    pub reserved: Names,
    /// The search that [`Prover::prove`] recurses into.
    dispatch: Dispatch<'a>,
}

impl<'a> Prover<'a> {
    /// The default settings, searching with `dispatch`.
    pub(super) fn with_dispatch(
        oracles: Vec<(&'a str, &'a (dyn ArithOracle + Sync))>,
        opts: QueryOptions,
        dispatch: Dispatch<'a>,
    ) -> Self {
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
            dispatch,
        }
    }

    /// A name based on `base`, fresh for `taken` (a goal's names) and the reserved names.
    pub(super) fn fresh(&self, base: &str, mut taken: Names) -> String {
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

    pub(super) fn fail(&self, path: &Path, goal: &Sequent, e: KernelError) -> Failure {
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

    pub(super) fn k(
        &self,
        path: &Path,
        goal: &Sequent,
        r: Result<Provable, KernelError>,
    ) -> Result<Provable, Failure> {
        r.map_err(|e| self.fail(path, goal, e))
    }

    /// Proves both goals (in parallel) and combines them.
    pub(super) fn both(
        &self,
        g1: (Sequent, Path),
        g2: (Sequent, Path),
    ) -> Result<(Provable, Provable), Failure> {
        let (r1, r2) = rayon::join(|| self.prove(g1.0, &g1.1), || self.prove(g2.0, &g2.1));
        Ok((r1?, r2?))
    }

    /// The main goal-directed search: the dispatcher this prover was built with (the one of
    /// `tactic::dispatch`), through which every tactic proves its sub-goals.
    pub fn prove(&self, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
        (self.dispatch)(self, goal, path)
    }

    /// `prove`, remembering whole proofs of identical goals.
    pub(super) fn prove_memo(&self, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
        let (t, e) = path.limits();
        let key = (goal.clone(), (u128::MAX - t, e));
        if let Some(hit) = self.cache.lock().unwrap().get(&key).cloned() {
            return hit;
        }
        let r = self.prove(goal, path);
        self.cache.lock().unwrap().insert(key, r.clone());
        r
    }

    pub(super) fn unsupported(&self, path: &Path, goal: &Sequent, why: &str) -> Failure {
        Failure {
            path: path.steps.clone(),
            goal: Box::new(goal.clone()),
            reason: Box::new(FailReason::Unsupported(why.to_string())),
        }
    }
}

pub(super) fn with(ante: &[Formula], f: Formula) -> Vec<Formula> {
    let mut v = ante.to_vec();
    v.push(f);
    v
}

/// The formula `[a]p`.
pub(super) fn boxed(a: &Program, p: &Formula) -> Formula {
    Formula::Box(Box::new(a.clone()), Box::new(p.clone()))
}
