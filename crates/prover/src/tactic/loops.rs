//! Loop goals `Γ ⊢ [α*]P` by induction: with the invariant given (`--invariant`, else the loop's
//! `@invariant`), or else with each candidate in turn (the entry's tactic hints, then the
//! candidates [`crate::hints::loop_candidates`] reads off the precondition and postcondition)
//! until one proves.
//!
//! Not for: finding invariants by search beyond these candidates, or proving the loop body (the
//! induction step goes back to the dispatcher like every other sub-goal).

use super::failure::Failure;
use super::path::{push, short, Path};
use super::search::{boxed, with, Prover};
use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use logic::ast::{Annotation, Formula, Program};

/// `Γ ⊢ [{body}*]post`, the loop annotated with `anns`.
pub(super) fn prove_loop(
    pr: &Prover,
    goal: &Sequent,
    body: &Program,
    anns: &[Annotation],
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let given = match &pr.invariant_override {
        Some(j) => Some(j.clone()),
        None => anns.iter().find_map(|a| match a {
            Annotation::Invariant(fs) => Some(syntax::conj(fs.iter().cloned())),
            Annotation::Variant(_) => None,
        }),
    };
    if let Some(j) = given {
        return induction(pr, goal, body, &j, post, path);
    }
    // No annotation: the tactic's suggestions, then the prover's own candidates;
    // the first that proves wins, and the first failure is the one reported.
    let mut first: Option<Failure> = None;
    for (j, from) in &candidates(pr, goal, post) {
        let cx = push(path, format!("loop invariant ({from}): {}", short(j)));
        match induction(pr, goal, body, j, post, &cx) {
            Ok(p) => return Ok(p),
            Err(e) => {
                first.get_or_insert(e);
            }
        }
    }
    Err(first.unwrap_or_else(|| {
        pr.unsupported(
            path,
            goal,
            "loop without @invariant, and no candidate from the tactic, the \
             precondition or the postcondition (give --invariant)",
        )
    }))
}

/// The invariants to try on a loop without one, in order, each with where it came from.
fn candidates(pr: &Prover, goal: &Sequent, post: &Formula) -> Vec<(Formula, &'static str)> {
    let mut candidates: Vec<(Formula, &str)> = pr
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
    candidates
}

/// `Γ ⊢ [{body}*]post` by loop induction with invariant `j`.
fn induction(
    pr: &Prover,
    goal: &Sequent,
    body: &Program,
    j: &Formula,
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let gc = kernel::constant_context(&goal.ante, body);
    let inner = with(&gc, j.clone());
    let init = Sequent::new(goal.ante.clone(), j.clone());
    let step = Sequent::new(inner.clone(), boxed(body, j));
    let use_ = Sequent::new(inner, post.clone());
    let (init_step, pu) = rayon::join(
        || {
            pr.both(
                (init, push(path, "loop init".into())),
                (step, push(path, "loop step".into())),
            )
        },
        || pr.prove(use_, &push(path, "loop use".into())),
    );
    let (pi, ps) = init_step?;
    let pu = pu?;
    pr.k(path, goal, kernel::loop_inv(goal, j, &pi, &ps, &pu))
}
