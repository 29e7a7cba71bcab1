//! Closing first-order leaves: the cache of decided goals, the Boolean-linear abstraction
//! (decided by sign classes in the kernel, else asked), the check for contradictory facts,
//! denominators cleared with certified signs, and the one place that queries the oracles
//! (counted, timed and, when profiling, recorded).
//!
//! Not for: splitting goals into cases or substituting equations ([`super::arith`] does that
//! before a goal gets here); nothing here recurses into the dispatcher.

use super::failure::Failure;
use super::path::{push, short, Path, QUICK_MS};
use super::search::{with, Prover};
use crate::clear;
use crate::kernel::{self, KernelError, Provable, Sequent};
use crate::profile::QueryRecord;
use crate::syntax;
use logic::ast::{CmpOp, Formula, Term};
use logic::poly::Poly;
use smt::{ArithOracle, QueryOptions, Validity};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Clears denominators whose signs can be certified, then asks the oracles (cached).
pub(super) fn close_leaf(pr: &Prover, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
    let key = (goal, path.limits());
    if let Some(hit) = pr.cache.lock().unwrap().get(&key).cloned() {
        pr.cache_hits.fetch_add(1, Ordering::Relaxed);
        return hit.map_err(|mut f| {
            f.path = path.steps.clone();
            f
        });
    }
    let result = close_leaf_uncached(pr, &key.0, path);
    pr.cache.lock().unwrap().insert(key, result.clone());
    result
}

fn close_leaf_uncached(pr: &Prover, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
    if is_large(goal) {
        return close_goal(pr, goal, path);
    }
    match close_leaf_attempt(pr, goal, path) {
        Err(f) if f.is_unknown() && path.effort.is_none() => {
            // The quick structural checks may have been cut short: with the full limits here,
            // retry them before giving up.
            if let Some(p) = by_abstraction(pr, goal, path, true) {
                return Ok(p);
            }
            if goal.succ != Formula::False && !goal.ante.is_empty() {
                let contra = Sequent::new(goal.ante.clone(), Formula::False);
                if let Ok(p) = ask(pr, &contra, path, &contra) {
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

fn close_leaf_attempt(pr: &Prover, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
    // Cheap first: is the goal valid by its Boolean-linear structure alone?
    let quick = push(
        &path.quick(2 * QUICK_MS),
        "(propositional abstraction)".into(),
    );
    if let Some(p) = by_abstraction(pr, goal, &quick, false) {
        return Ok(p);
    }
    // Cheap too: are the facts contradictory by themselves (an infeasible branch)?
    let contradictory = || {
        if goal.succ == Formula::False || goal.ante.is_empty() {
            return None;
        }
        let contra = Sequent::new(goal.ante.clone(), Formula::False);
        let quick = push(&path.quick(QUICK_MS), "(contradictory facts?)".into());
        let p = close_quietly(pr, &contra, &quick).ok()?;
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
        return close_goal(pr, goal, path);
    }
    match close_goal(pr, goal, path) {
        Err(f) if f.is_unknown() => contradictory().ok_or(f),
        other => other,
    }
}

/// Clears denominators with certified signs and asks the oracles.
fn close_goal(pr: &Prover, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
    let mut dens = Vec::new();
    for f in goal.ante.iter().chain(std::iter::once(&goal.succ)) {
        clear::denominators(f, &mut dens);
    }
    let mut facts = Vec::new();
    for d in dens.iter().filter(|d| d.as_constant().is_none()) {
        if let Some(p) = certify_sign(pr, goal, d) {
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
        let p = ask(pr, &cleared, path, goal)?;
        return pr.k(path, goal, kernel::clear_div(goal, &facts, &p));
    }
    ask(pr, goal, path, goal)
}

/// A quick attempt (abstraction, then the oracles) without further case analysis.
fn close_quietly(pr: &Prover, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
    if let Some(p) = by_abstraction(pr, goal, path, true) {
        return Ok(p);
    }
    ask(pr, goal, path, goal)
}

/// The goal from its Boolean-linear abstraction: decided by sign classes in the kernel when
/// small enough (no oracle call; measured: 300-400 of the ~600 queries of the NN loop's
/// direct proof were abstractions, at about 5 ms each), else asked. `same_too`: ask even when
/// the abstraction is the goal itself.
fn by_abstraction(pr: &Prover, goal: &Sequent, path: &Path, same_too: bool) -> Option<Provable> {
    let verdict = if pr.decide_signs {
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
            let p = ask(pr, &abs, path, &abs).ok()?;
            kernel::close_by_abstraction(goal, &p).ok()
        }
    }
}

/// One oracle call; failures are reported against `original` (the goal before clearing), and
/// counterexamples are re-checked on it.
fn ask(pr: &Prover, goal: &Sequent, path: &Path, original: &Sequent) -> Result<Provable, Failure> {
    let oracles: Vec<(&str, &(dyn ArithOracle + Sync))> =
        pr.oracles.iter().map(|(n, o)| (*n, *o)).collect();
    let opts = QueryOptions {
        timeout: Some(path.timeout),
    };
    let r = oracle_call(pr, goal, &oracles, &opts, path);
    r.map_err(|e| pr.fail(path, original, e))
}

/// One query to the kernel's arithmetic rule, counted, timed (wall and thread CPU) and, when
/// profiling, recorded.
fn oracle_call(
    pr: &Prover,
    goal: &Sequent,
    oracles: &[(&str, &(dyn ArithOracle + Sync))],
    opts: &QueryOptions,
    path: &Path,
) -> Result<Provable, KernelError> {
    pr.arith_goals.fetch_add(1, Ordering::Relaxed);
    let start = Instant::now();
    let cpu0 = crate::cpu::thread_seconds();
    let r = kernel::close_arith(goal, oracles, opts, path.effort);
    let cpu = (crate::cpu::thread_seconds() - cpu0).max(0.0);
    let wall = start.elapsed();
    pr.arith_nanos
        .fetch_add(wall.as_nanos() as u64, Ordering::Relaxed);
    pr.arith_cpu_nanos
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
    if let Some(records) = &pr.profile {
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
fn certify_sign(pr: &Prover, goal: &Sequent, d: &Poly) -> Option<Provable> {
    let small = sign_relevant(goal);
    // A sign proved before from facts the goal has too: reuse it (weakening).
    if let Some(ps) = pr.sign_proofs.lock().unwrap().get(d) {
        if let Some(p) = ps
            .iter()
            .find(|p| p.conclusion().ante.iter().all(|f| goal.ante.contains(f)))
        {
            return Some(p.clone());
        }
    }
    let key = (small.clone(), d.clone());
    if let Some(hit) = pr.sign_cache.lock().unwrap().get(&key).cloned() {
        return hit;
    }
    let result = prove_sign(pr, sign_contexts(&small, d), d);
    if let Some(p) = &result {
        pr.sign_proofs
            .lock()
            .unwrap()
            .entry(d.clone())
            .or_default()
            .push(p.clone());
    }
    pr.sign_cache.lock().unwrap().insert(key, result.clone());
    result
}

/// The facts a sign is proved from: the goal's division-free atoms of degree at most 2.
fn sign_relevant(goal: &Sequent) -> Vec<Formula> {
    goal.ante
        .iter()
        .filter(|f| {
            let mut ds = Vec::new();
            clear::denominators(f, &mut ds);
            ds.is_empty() && matches!(f, Formula::Cmp(..)) && atom_degree(f) <= 2
        })
        .cloned()
        .collect()
}

/// The contexts to prove the sign of `d` from, in order, out of the sign-relevant facts `small`.
fn sign_contexts(small: &[Formula], d: &Poly) -> Vec<Vec<Formula>> {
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
    let mut contexts = vec![small.to_vec()];
    if near.len() < small.len() {
        contexts.insert(0, near);
    }
    contexts
}

/// `ctx ⊢ d > 0`, else `ctx ⊢ d < 0`, for the first context that gives one, by quick oracle
/// calls.
fn prove_sign(pr: &Prover, contexts: Vec<Vec<Formula>>, d: &Poly) -> Option<Provable> {
    let oracles: Vec<(&str, &(dyn ArithOracle + Sync))> =
        pr.oracles.iter().map(|(n, o)| (*n, *o)).collect();
    let quick = Path::root(pr.opts.timeout.unwrap_or(std::time::Duration::MAX)).quick(2 * QUICK_MS);
    let quick_opts = QueryOptions {
        timeout: Some(quick.timeout),
    };
    'contexts: for ctx in contexts {
        for op in [CmpOp::Gt, CmpOp::Lt] {
            let s = Sequent::new(ctx.clone(), Formula::Cmp(op, d.to_term(), Term::int(0)));
            let sign_path = Path {
                steps: vec![format!("sign of a denominator ({})", short(&s.succ))],
                ..quick.clone()
            };
            match oracle_call(pr, &s, &oracles, &quick_opts, &sign_path) {
                Ok(p) => {
                    // Its context is a subset of the goal's, which is all `clear_div` asks
                    // for.
                    return Some(p);
                }
                // The facts allow `d = 0`: neither sign follows from them.
                Err(KernelError::NotValid(v)) if zero_at(d, &v) => continue 'contexts,
                Err(_) => {}
            }
        }
    }
    None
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

/// Goals with more atoms than this (generated straight-line code) go to the oracle as they
/// are, with the path's limits: the quick attempts, the abstraction, the consistency check and
/// the case splits each cost about as much as the query itself there, and rarely help.
const LARGE_GOAL_ATOMS: usize = 1_000;

pub(super) fn is_large(goal: &Sequent) -> bool {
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
