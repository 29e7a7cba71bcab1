//! Box goals `Γ ⊢ [α]P` of loop-free discrete programs: assignments (`[:=]` by substitution into a
//! first-order postcondition, else with the old value named afresh; long runs of assignments as
//! one block), havocs `[:*]`, tests `[?]`, choices `[++]` (both branches in parallel), sequences
//! `[;]` (a program ending in an ODE first by cutting in the postcondition, so that the ODE lemma
//! is proved once), `if`, and program constants (by vacuity).
//!
//! Not for: loops ([`super::loops`]) or ODEs ([`super::ode`]); the dispatcher picks the module by
//! the program's kind.

use super::failure::Failure;
use super::path::{push, short, short_prog, Path};
use super::search::{boxed, with, Prover};
use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use logic::ast::{CmpOp, Formula, Program, Term};
use std::collections::BTreeMap;

/// Runs of at least this many assignments are handled as one block
/// ([`kernel::box_assign_block`]); shorter ones step by step, where substituting into a
/// first-order postcondition keeps goals free of extra names.
const ASSIGN_BLOCK_MIN: usize = 8;

/// `Γ ⊢ [x:=e]P`.
pub(super) fn assign(
    pr: &Prover,
    goal: &Sequent,
    x: &str,
    e: &Term,
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    if syntax::is_first_order(post) {
        if let Some(inst) = syntax::subst1(post, x, e) {
            let p = pr.prove(Sequent::new(goal.ante.clone(), inst), path)?;
            return pr.k(path, goal, kernel::box_assign(goal, &p));
        }
    }
    let x0 = pr.fresh(x, goal.names());
    let ante = kernel::rename_context(&goal.ante, x, &x0);
    let old = BTreeMap::from([(x.to_string(), Term::Var(x0.clone()))]);
    let eq = Formula::Cmp(
        CmpOp::Eq,
        Term::Var(x.to_string()),
        syntax::subst_term(e, &old),
    );
    let p = pr.prove(Sequent::new(with(&ante, eq), post.clone()), path)?;
    pr.k(path, goal, kernel::box_update(goal, &x0, &p))
}

/// `Γ ⊢ [x:=*]P`.
pub(super) fn havoc(
    pr: &Prover,
    goal: &Sequent,
    x: &str,
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let x0 = pr.fresh(x, goal.names());
    let ante = kernel::rename_context(&goal.ante, x, &x0);
    let p = pr.prove(Sequent::new(ante, post.clone()), path)?;
    pr.k(path, goal, kernel::box_update(goal, &x0, &p))
}

/// `Γ ⊢ [?Q]P`.
pub(super) fn test(
    pr: &Prover,
    goal: &Sequent,
    q: &Formula,
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let p = pr.prove(
        Sequent::new(with(&goal.ante, q.clone()), post.clone()),
        path,
    )?;
    pr.k(path, goal, kernel::box_test(goal, &p))
}

/// `Γ ⊢ [l ++ r]P`.
pub(super) fn choice(
    pr: &Prover,
    goal: &Sequent,
    l: &Program,
    r: &Program,
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let (pa, pb) = pr.both(
        (
            Sequent::new(goal.ante.clone(), boxed(l, post)),
            push(path, format!("[++] left: {}", short_prog(l))),
        ),
        (
            Sequent::new(goal.ante.clone(), boxed(r, post)),
            push(path, format!("[++] right: {}", short_prog(r))),
        ),
    )?;
    pr.k(path, goal, kernel::box_choice(goal, &pa, &pb))
}

/// `Γ ⊢ [l; r]P` (the program `a`).
pub(super) fn sequence(
    pr: &Prover,
    goal: &Sequent,
    a: &Program,
    (l, r): (&Program, &Program),
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let parts = syntax::flatten_seq(a);
    // A long run of assignments (generated straight-line code) in one step: stepping
    // through it costs the sequent's size per assignment, quadratic in all.
    let run = parts
        .iter()
        .take_while(|p| kernel::block_step(p).is_some())
        .count();
    if run >= ASSIGN_BLOCK_MIN {
        return assign_block(pr, goal, &parts[..run], path);
    }
    // A program ending in an ODE, with a first-order postcondition: first try to show
    // that the discrete part re-establishes the postcondition and that the ODE keeps
    // it (the ODE lemma is the same for every branch, so it is proved once).
    if let Some((front, p2)) = ode_keeps_post(pr, goal, &parts, post, path) {
        let g1 = Sequent::new(goal.ante.clone(), boxed(&front, post));
        let p1 = pr.prove(
            g1,
            &push(
                path,
                "discrete part re-establishes the postcondition".into(),
            ),
        )?;
        return pr.k(
            path,
            goal,
            kernel::box_seq_cut(goal, parts.len() - 1, post, &p1, &p2),
        );
    }
    let inner = boxed(l, &boxed(r, post));
    let p = pr.prove(Sequent::new(goal.ante.clone(), inner), path)?;
    pr.k(path, goal, kernel::box_seq(goal, &p))
}

/// For `parts` = `α; ode` and a first-order `P`: the discrete part `α` and a proof of the ODE
/// lemma `Γc(α), P ⊢ [ode]P` (memoised); `None` for other programs and when the lemma fails.
fn ode_keeps_post(
    pr: &Prover,
    goal: &Sequent,
    parts: &[Program],
    post: &Formula,
    path: &Path,
) -> Option<(Program, Provable)> {
    if parts.len() >= 2
        && matches!(parts.last(), Some(Program::Ode(_)))
        && syntax::is_first_order(post)
    {
        let front = syntax::seq_of(&parts[..parts.len() - 1]).unwrap();
        let ode = parts.last().unwrap().clone();
        let gc = kernel::constant_context(&goal.ante, &front);
        let lemma = Sequent::new(with(&gc, post.clone()), boxed(&ode, post));
        if let Ok(p2) = pr.prove_memo(lemma, &push(path, "ODE keeps the postcondition".into())) {
            return Some((front, p2));
        }
    }
    None
}

/// `Γ ⊢ [if q l else r]P`.
pub(super) fn if_then_else(
    pr: &Prover,
    goal: &Sequent,
    q: &Formula,
    (l, r): (&Program, Option<&Program>),
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let neg = Formula::Not(Box::new(q.clone()));
    let else_goal = match r {
        Some(r) => boxed(r, post),
        None => post.clone(),
    };
    let (pa, pb) = pr.both(
        (
            Sequent::new(with(&goal.ante, q.clone()), boxed(l, post)),
            push(path, format!("[if] then, {}", short(q))),
        ),
        (
            Sequent::new(with(&goal.ante, neg), else_goal),
            push(path, format!("[if] else, not {}", short(q))),
        ),
    )?;
    pr.k(path, goal, kernel::box_if(goal, &pa, &pb))
}

/// `Γ ⊢ [a]P` for a program constant `a` (named `n`).
pub(super) fn program_constant(
    pr: &Prover,
    goal: &Sequent,
    n: &str,
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    // An uninterpreted program may do anything: only a postcondition it cannot change
    // (no free variables) can be shown, by vacuity.
    if syntax::free_vars(post).is_empty() {
        let p = pr.prove(Sequent::new(goal.ante.clone(), post.clone()), path)?;
        return pr.k(path, goal, kernel::box_vacuous(goal, &p));
    }
    Err(pr.unsupported(path, goal, &format!("unexpanded program constant {n}")))
}

/// `Γ ⊢ [a1;…;ak;rest]P` by [`kernel::box_assign_block`] over the leading assignments
/// `block`, naming each assigned variable's old value afresh.
fn assign_block(
    pr: &Prover,
    goal: &Sequent,
    block: &[Program],
    path: &Path,
) -> Result<Provable, Failure> {
    let mut taken = goal.names();
    taken.extend(pr.reserved.iter().cloned());
    let mut supply = logic::symbols::FreshNames::avoiding(taken);
    let olds: Vec<String> = block
        .iter()
        .map(|p| supply.name(kernel::block_step(p).expect("a block step").0))
        .collect();
    let premise = kernel::assign_block_premise(goal, &olds).map_err(|e| pr.fail(path, goal, e))?;
    let p = pr.prove(
        premise,
        &push(path, format!("[:=] block of {} assignments", block.len())),
    )?;
    pr.k(path, goal, kernel::box_assign_block(goal, &olds, &p))
}
