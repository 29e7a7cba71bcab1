//! Box rules for discrete hybrid programs: assignments, tests, choice, sequences, `if`, loop
//! induction, and the context helpers every rule that crosses a program shares
//! ([`rename_context`], [`constant_context`]).

use super::{box_parts, need, ok, shape, with, KernelError, Provable, Sequent};
use crate::syntax;
use logic::ast::{CmpOp, Formula, Program, Term};
use std::collections::BTreeMap;

/// `Γ ⊢ [a](P ∧ Q)` from `Γ ⊢ [a]P` and `Γ ⊢ [a]Q` (the box distributes over ∧).
pub fn box_and(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Some((a, Formula::And(p, q))) = box_parts(c) else {
        return shape("[]∧", "not [a](P∧Q)");
    };
    need(
        "[]∧",
        pa,
        &c.ante,
        &Formula::Box(Box::new(a.clone()), p.clone()),
    )?;
    need(
        "[]∧",
        pb,
        &c.ante,
        &Formula::Box(Box::new(a.clone()), q.clone()),
    )?;
    ok(c)
}

/// `[x:=e]` by substitution: `Γ ⊢ [x:=e]P` from `Γ ⊢ P[x:=e]` (P first-order, admissible).
pub fn box_assign(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Assign(x, e), post)) = box_parts(c) else {
        return shape("[:=]", "not [x:=e]P");
    };
    let Some(inst) = syntax::subst1(post, x, e) else {
        return shape("[:=]", "substitution not admissible");
    };
    need("[:=]", p, &c.ante, &inst)?;
    ok(c)
}

/// The context after `x` gets a new value, with its old value named `x0` (a name fresh for the
/// whole sequent): a fact whose truth does not depend on `x` (`x` not free in it; a fact with a
/// predicational or a program constant depends on every variable) is kept as it is; a
/// first-order fact about `x` is kept with `x` renamed to `x0`; any other fact is dropped
/// (weakening). Each kept fact holds in the new state extended by `x0` = the old value of `x`
/// exactly when the original held in the old state. Tactics build their premises with this
/// function, so that they ask for exactly what the rules allow.
pub fn rename_context(ante: &[Formula], x: &str, x0: &str) -> Vec<Formula> {
    ante.iter()
        .filter_map(|f| {
            if !syntax::free_vars(f).contains(x) {
                Some(f.clone())
            } else {
                syntax::subst1(f, x, &Term::Var(x0.to_string()))
            }
        })
        .collect()
}

/// `[x:=e]` and `[x:=*]` by naming the old value (KeYmaera X's "[:=] assign equality" and
/// "[:*] assign nondet" with the context renamed): `Γ ⊢ [x:=e]P` from
/// `Γ[x:=x0], x = e[x:=x0] ⊢ P`, and `Γ ⊢ [x:=*]P` from `Γ[x:=x0] ⊢ P`, for a name `x0` that
/// occurs nowhere in the conclusion (as a symbol of any kind), with `Γ[x:=x0]` as
/// [`rename_context`] builds it. Every state after the update, extended by `x0` = the old value
/// of `x`, satisfies the premise's antecedent (for `x:=*`, whatever the new value); `P` does not
/// mention `x0`, so it holds after the update.
pub fn box_update(c: &Sequent, x0: &str, p: &Provable) -> Result<Provable, KernelError> {
    let (x, value) = match box_parts(c) {
        Some((Program::Assign(x, e), _)) => (x, Some(e)),
        Some((Program::AssignAny(x), _)) => (x, None),
        _ => return shape("[:=]", "not [x:=e]P or [x:=*]P"),
    };
    let post = box_parts(c).expect("matched above").1;
    if c.names().contains(x0) {
        return shape("[:=]", format!("{x0} is not fresh"));
    }
    let mut allowed = rename_context(&c.ante, x, x0);
    if let Some(e) = value {
        let old = BTreeMap::from([(x.clone(), Term::Var(x0.to_string()))]);
        allowed.push(Formula::Cmp(
            CmpOp::Eq,
            Term::Var(x.clone()),
            syntax::subst_term(e, &old),
        ));
    }
    need("[:=]", p, &allowed, post)?;
    ok(c)
}

/// A run of assignments at once, in static single assignment form: `Γ ⊢ [a1;…;ak;rest]P`
/// (or `[a1;…;ak]P`) from `Γσ, eqs ⊢ [rest]P` (or `P`), where each `ai` is `xi := ei` (`ei`
/// arithmetic) or `xi := *`, and `olds[i]` names the value `xi` had before `ai` (the names
/// distinct and fresh for the conclusion). With `σi` mapping each variable `y` to `olds[j]` for
/// the first `j ≥ i` with `xj = y` (and leaving `y` when no later part assigns it), the premise
/// holds `Γσ1` (a fact whose free variables no `ai` assigns is kept as it is, a first-order fact
/// is renamed, any other fact dropped) and, for each `xi := ei`, the equation
/// `σ(i+1)(xi) = ei σi`. This is what `k` uses of [`box_update`] give, built in one pass
/// (linear in the size of the sequent, where `k` single steps cost `k` times it).
///
/// Soundness: let `ω` satisfy `Γ`, let `ω1 = ω, …, ω(k+1) = ν` be the states of a run of the
/// assignments, and let `ν'` extend `ν` by `olds[i] = ωi(xi)` (the names are fresh, so `ν'` and
/// `ν` agree on the conclusion). Then `ν'(σi(y)) = ωi(y)` for every `i` and `y`: `σi(y)` is
/// either `olds[j]` with `y` unassigned between `i` and `j`, or `y` itself, unassigned after
/// `i`. So `ν'` satisfies `Γσ1` (renaming lemma, the new names capture nothing) and each
/// equation (`ω(i+1)(xi)` is the value of `ei` in `ωi`), hence the premise's succedent, which
/// mentions no fresh name and so holds in `ν`.
pub fn box_assign_block(
    c: &Sequent,
    olds: &[String],
    p: &Provable,
) -> Result<Provable, KernelError> {
    let premise = assign_block_premise(c, olds)?;
    need("[:=]*", p, &premise.ante, &premise.succ)?;
    ok(c)
}

/// A part [`box_assign_block`] accepts, as the assigned variable and its value (`None` for
/// `x := *`): an assignment of an arithmetic term, or a havoc.
pub fn block_step(p: &Program) -> Option<(&String, Option<&Term>)> {
    match p {
        Program::Assign(x, e) if syntax::term_is_arith(e) => Some((x, Some(e))),
        Program::AssignAny(x) => Some((x, None)),
        _ => None,
    }
}

/// The premise [`box_assign_block`] demands for the conclusion `c` and the names `olds` (one per
/// assignment of the block, which is the first `olds.len()` parts of `c`'s program). Tactics
/// build their goal with this function.
pub fn assign_block_premise(c: &Sequent, olds: &[String]) -> Result<Sequent, KernelError> {
    let Some((prog, post)) = box_parts(c) else {
        return shape("[:=]*", "not [a]P");
    };
    let parts = syntax::flatten_seq(prog);
    let k = olds.len();
    if k == 0 || k > parts.len() {
        return shape("[:=]*", "block length out of range");
    }
    let taken = c.names();
    let mut distinct = std::collections::BTreeSet::new();
    for o in olds {
        if taken.contains(o) || !distinct.insert(o) {
            return shape("[:=]*", format!("{o} is not fresh"));
        }
    }
    let mut steps = Vec::with_capacity(k);
    for part in &parts[..k] {
        match block_step(part) {
            Some(step) => steps.push(step),
            None => return shape("[:=]*", "a part is not an arithmetic assignment"),
        }
    }
    // Backwards: `sigma` is σ(i+1) before step i is processed and σi after.
    let mut sigma: BTreeMap<String, Term> = BTreeMap::new();
    let mut eqs = Vec::new();
    for ((x, e), o) in steps.iter().zip(olds).rev() {
        let after = sigma
            .get(*x)
            .cloned()
            .unwrap_or_else(|| Term::Var((*x).clone()));
        sigma.insert((*x).clone(), Term::Var(o.clone()));
        if let Some(e) = e {
            eqs.push(Formula::Cmp(
                CmpOp::Eq,
                after,
                syntax::subst_term(e, &sigma),
            ));
        }
    }
    eqs.reverse();
    let assigned = syntax::VarSet::from_names(sigma.keys().cloned());
    let mut ante: Vec<Formula> = c
        .ante
        .iter()
        .filter_map(|f| {
            if syntax::free_vars(f).is_disjoint(&assigned) {
                Some(f.clone())
            } else {
                syntax::subst_formula(f, &sigma)
            }
        })
        .collect();
    ante.extend(eqs);
    let succ = match syntax::seq_of(&parts[k..]) {
        Some(rest) => Formula::Box(Box::new(rest), Box::new(post.clone())),
        None => post.clone(),
    };
    Ok(Sequent::new(ante, succ))
}

/// Vacuity (KeYmaera X's axiom V): `Γ ⊢ [a]P` from `Γ ⊢ P` when no variable free in `P` is
/// bound by `a`. Every run of `a` leaves the free variables of `P` unchanged, so `P` keeps its
/// truth value (coincidence). A program constant binds every variable, so for it `P` must have
/// no free variables at all (e.g. `true`, or facts about constants `A()`).
pub fn box_vacuous(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Some((a, post)) = box_parts(c) else {
        return shape("V", "not [a]P");
    };
    if !syntax::free_vars(post).is_disjoint(&syntax::bound_vars(a)) {
        return shape("V", "the program may change the postcondition");
    }
    need("V", p, &c.ante, post)?;
    ok(c)
}

/// `[?Q]P` from `Γ, Q ⊢ P`.
pub fn box_test(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Test(q), post)) = box_parts(c) else {
        return shape("[?]", "not [?Q]P");
    };
    need("[?]", p, &with(&c.ante, [q.clone()]), post)?;
    ok(c)
}

/// `[a ++ b]P` from `[a]P` and `[b]P`.
pub fn box_choice(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Choice(a, b), post)) = box_parts(c) else {
        return shape("[++]", "not [a++b]P");
    };
    need(
        "[++]",
        pa,
        &c.ante,
        &Formula::Box(a.clone(), Box::new(post.clone())),
    )?;
    need(
        "[++]",
        pb,
        &c.ante,
        &Formula::Box(b.clone(), Box::new(post.clone())),
    )?;
    ok(c)
}

/// `[a;b]P` from `[a][b]P`.
pub fn box_seq(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Seq(a, b), post)) = box_parts(c) else {
        return shape("[;]", "not [a;b]P");
    };
    let inner = Formula::Box(
        a.clone(),
        Box::new(Formula::Box(b.clone(), Box::new(post.clone()))),
    );
    need("[;]", p, &c.ante, &inner)?;
    ok(c)
}

/// Monotonicity with an intermediate condition: `Γ ⊢ [a1;a2]P` from `Γ ⊢ [a1]C` and
/// `Γc, C ⊢ [a2]P`, where the sequence is split after its first `k` parts (`;` is associative)
/// and `Γc` are the facts `a1` cannot change. After any run of `a1`, `C` and `Γc` hold, so every
/// run of `a2` from there ends in `P`.
pub fn box_seq_cut(
    c: &Sequent,
    k: usize,
    mid: &Formula,
    p1: &Provable,
    p2: &Provable,
) -> Result<Provable, KernelError> {
    let Some((prog @ Program::Seq(..), post)) = box_parts(c) else {
        return shape("[;]cut", "not [a;b]P");
    };
    let parts = syntax::flatten_seq(prog);
    if k == 0 || k >= parts.len() {
        return shape("[;]cut", "split point out of range");
    }
    let a1 = syntax::seq_of(&parts[..k]).expect("non-empty");
    let a2 = syntax::seq_of(&parts[k..]).expect("non-empty");
    let gc = constant_context(&c.ante, &a1);
    need(
        "[;]cut",
        p1,
        &c.ante,
        &Formula::Box(Box::new(a1), Box::new(mid.clone())),
    )?;
    need(
        "[;]cut",
        p2,
        &with(&gc, [mid.clone()]),
        &Formula::Box(Box::new(a2), Box::new(post.clone())),
    )?;
    ok(c)
}

/// `[if (Q) a else b]P` from `Γ, Q ⊢ [a]P` and `Γ, ¬Q ⊢ [b]P` (`Γ, ¬Q ⊢ P` without `else`).
pub fn box_if(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::If(q, a, b), post)) = box_parts(c) else {
        return shape("[if]", "not [if..]P");
    };
    need(
        "[if]",
        pa,
        &with(&c.ante, [q.clone()]),
        &Formula::Box(a.clone(), Box::new(post.clone())),
    )?;
    let else_goal = match b {
        Some(b) => Formula::Box(b.clone(), Box::new(post.clone())),
        None => post.clone(),
    };
    need(
        "[if]",
        pb,
        &with(&c.ante, [Formula::Not(Box::new(q.clone()))]),
        &else_goal,
    )?;
    ok(c)
}

/// The context facts a program cannot change: those whose free variables avoid the program's
/// bound variables (coincidence: a formula's truth depends only on its free variables, and a
/// program only changes its bound ones). A fact with a predicational or a program constant
/// depends on every variable, and a program with a program constant may write every variable;
/// then only facts without free variables stay. Tactics build their premises with this function.
pub fn constant_context(ante: &[Formula], a: &Program) -> Vec<Formula> {
    let bv = syntax::bound_vars(a);
    ante.iter()
        .filter(|f| syntax::free_vars(f).is_disjoint(&bv))
        .cloned()
        .collect()
}

/// Loop induction (KeYmaera X's `loop(J)`): `Γ ⊢ [a*]P` from `Γ ⊢ J` (init), `J, Γc ⊢ [a]J`
/// (step) and `J, Γc ⊢ P` (use), where `Γc` are the facts of `Γ` that `a` cannot change.
pub fn loop_inv(
    c: &Sequent,
    j: &Formula,
    init: &Provable,
    step: &Provable,
    use_: &Provable,
) -> Result<Provable, KernelError> {
    let Some((Program::Loop(a, _), post)) = box_parts(c) else {
        return shape("loop", "not [a*]P");
    };
    let gc = constant_context(&c.ante, a);
    let inner = with(&gc, [j.clone()]);
    need("loop init", init, &c.ante, j)?;
    need(
        "loop step",
        step,
        &inner,
        &Formula::Box(a.clone(), Box::new(j.clone())),
    )?;
    need("loop use", use_, &inner, post)?;
    ok(c)
}
