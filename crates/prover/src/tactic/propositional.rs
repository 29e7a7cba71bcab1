//! Propositional and quantifier steps on the sequent: `∧L` (antecedent conjunctions become
//! separate facts), `→R`, `∧R` and `↔R` (both sides in parallel), `∀R` (renaming when the
//! variable is free in the context), and hiding the facts an arithmetic goal cannot use.
//!
//! Not for: antecedent disjunctions and other first-order case splits ([`super::arith`] splits
//! them only when a goal resists as a whole), nor modalities.

use super::failure::Failure;
use super::path::{push, short, Path};
use super::search::{with, Prover};
use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use logic::ast::{Formula, Term};

/// `Γ, A ∧ B ⊢ φ` from `Γ, A, B ⊢ φ`, for the conjunction at `i`.
pub(super) fn and_left(
    pr: &Prover,
    goal: &Sequent,
    i: usize,
    path: &Path,
) -> Result<Provable, Failure> {
    let Formula::And(a, b) = &goal.ante[i] else {
        unreachable!()
    };
    let mut ante = goal.ante.clone();
    ante.remove(i);
    ante.push((**a).clone());
    ante.push((**b).clone());
    let p = pr.prove(Sequent::new(ante, goal.succ.clone()), path)?;
    pr.k(path, goal, kernel::and_l(goal, i, &p))
}

/// `Γ ⊢ A → B` from `Γ, A ⊢ B`.
pub(super) fn imply_right(
    pr: &Prover,
    goal: &Sequent,
    a: &Formula,
    b: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let prem = Sequent::new(with(&goal.ante, a.clone()), b.clone());
    let p = pr.prove(prem, path)?;
    pr.k(path, goal, kernel::imply_r(goal, &p))
}

/// `Γ ⊢ A ∧ B` from `Γ ⊢ A` and `Γ ⊢ B`.
pub(super) fn and_right(
    pr: &Prover,
    goal: &Sequent,
    a: &Formula,
    b: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let n = conjunct_count(&goal.succ);
    let (pa, pb) = pr.both(
        (
            Sequent::new(goal.ante.clone(), a.clone()),
            push(path, format!("∧R left part (of {n} conjuncts)")),
        ),
        (
            Sequent::new(goal.ante.clone(), b.clone()),
            push(path, format!("∧R: {}", short(b))),
        ),
    )?;
    pr.k(path, goal, kernel::and_r(goal, &pa, &pb))
}

/// `Γ ⊢ A ↔ B` from `Γ, A ⊢ B` and `Γ, B ⊢ A`.
pub(super) fn equiv_right(
    pr: &Prover,
    goal: &Sequent,
    a: &Formula,
    b: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let (pa, pb) = pr.both(
        (
            Sequent::new(with(&goal.ante, a.clone()), b.clone()),
            push(path, "↔R →".into()),
        ),
        (
            Sequent::new(with(&goal.ante, b.clone()), a.clone()),
            push(path, "↔R ←".into()),
        ),
    )?;
    pr.k(path, goal, kernel::equiv_r(goal, &pa, &pb))
}

/// `Γ ⊢ ∀x̄ P` from `Γ ⊢ ∀x̄' P[x:=y]` for the first variable `x`, with `y` fresh when `x` is
/// free in `Γ`.
pub(super) fn forall_right(
    pr: &Prover,
    goal: &Sequent,
    vs: &[String],
    body: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let x = &vs[0];
    let y = if goal.ante.iter().any(|f| syntax::free_vars(f).contains(x)) {
        pr.fresh(x, goal.names())
    } else {
        x.clone()
    };
    let rest = if vs.len() > 1 {
        Formula::Forall(vs[1..].to_vec(), Box::new(body.clone()))
    } else {
        body.clone()
    };
    let inst = if &y == x {
        rest
    } else {
        syntax::subst1(&rest, x, &Term::Var(y.clone()))
            .ok_or_else(|| pr.unsupported(path, goal, "∀R renaming"))?
    };
    let p = pr.prove(Sequent::new(goal.ante.clone(), inst), path)?;
    pr.k(path, goal, kernel::forall_r(goal, &y, &p))
}

/// A first-order goal with modal or uninterpreted facts, from the first-order facts alone
/// (weakening).
pub(super) fn hide_non_first_order(
    pr: &Prover,
    goal: &Sequent,
    path: &Path,
) -> Result<Provable, Failure> {
    let ante = goal
        .ante
        .iter()
        .filter(|a| syntax::is_first_order(a))
        .cloned()
        .collect();
    let p = pr.prove(Sequent::new(ante, goal.succ.clone()), path)?;
    pr.k(path, goal, kernel::weaken(goal, &p))
}

fn conjunct_count(f: &Formula) -> usize {
    match f {
        Formula::And(a, b) => conjunct_count(a) + conjunct_count(b),
        _ => 1,
    }
}
