//! Sequent rules: propositional connectives, cut, weakening, quantifiers and first-order
//! substitution. Each rule's soundness argument is in its doc comment and in `TRUSTED.md`.

use super::erase_formula;
use super::{need, ok, shape, with, KernelError, Provable, Sequent};
use crate::syntax;
use logic::ast::{CmpOp, Formula, Term};
use std::collections::BTreeMap;

/// `Γ ⊢ φ` when `φ ∈ Γ` or `φ` is `true` or `false ∈ Γ`.
pub fn close(c: &Sequent) -> Result<Provable, KernelError> {
    if c.succ == Formula::True || c.ante.contains(&c.succ) || c.ante.contains(&Formula::False) {
        ok(c)
    } else {
        shape("close", "the goal is not an antecedent")
    }
}

/// Weakening, up to annotations: from `Γ' ⊢ φ'` with `Γ' ⊆ Γ` conclude `Γ ⊢ φ` when `φ` and
/// `φ'` are equal once program annotations are erased ([`erase_formula`]). Fewer assumptions
/// prove more; annotations (loop and ODE `@invariant`s) are hints for the proof search with no
/// effect on a program's runs, so `φ` and `φ'` are the same formula semantically.
pub fn weaken(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let q = p.conclusion();
    if !q.ante.iter().all(|f| c.ante.contains(f)) {
        return shape("weaken", "the premise has antecedents the goal lacks");
    }
    if q.succ != c.succ && erase_formula(&q.succ) != erase_formula(&c.succ) {
        return shape("weaken", "the premise proves a different formula");
    }
    ok(c)
}

/// `Γ ⊢ A → B` from `Γ, A ⊢ B`.
pub fn imply_r(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Imply(a, b) = &c.succ else {
        return shape("→R", "not an implication");
    };
    need("→R", p, &with(&c.ante, [(**a).clone()]), b)?;
    ok(c)
}

/// `Γ ⊢ A ∧ B` from `Γ ⊢ A` and `Γ ⊢ B`.
pub fn and_r(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Formula::And(a, b) = &c.succ else {
        return shape("∧R", "not a conjunction");
    };
    need("∧R", pa, &c.ante, a)?;
    need("∧R", pb, &c.ante, b)?;
    ok(c)
}

/// `Γ ⊢ A ↔ B` from `Γ, A ⊢ B` and `Γ, B ⊢ A`.
pub fn equiv_r(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Formula::Equiv(a, b) = &c.succ else {
        return shape("↔R", "not an equivalence");
    };
    need("↔R", pa, &with(&c.ante, [(**a).clone()]), b)?;
    need("↔R", pb, &with(&c.ante, [(**b).clone()]), a)?;
    ok(c)
}

/// `Γ, A ∧ B ⊢ φ` from `Γ, A, B ⊢ φ`.
pub fn and_l(c: &Sequent, idx: usize, p: &Provable) -> Result<Provable, KernelError> {
    let Some(Formula::And(a, b)) = c.ante.get(idx) else {
        return shape("∧L", "not a conjunction");
    };
    need(
        "∧L",
        p,
        &with(&c.ante, [(**a).clone(), (**b).clone()]),
        &c.succ,
    )?;
    ok(c)
}

/// `Γ, A ∨ B ⊢ φ` from `Γ, A ⊢ φ` and `Γ, B ⊢ φ`.
pub fn or_l(
    c: &Sequent,
    idx: usize,
    pa: &Provable,
    pb: &Provable,
) -> Result<Provable, KernelError> {
    let Some(Formula::Or(a, b)) = c.ante.get(idx) else {
        return shape("∨L", "not a disjunction");
    };
    need("∨L", pa, &with(&c.ante, [(**a).clone()]), &c.succ)?;
    need("∨L", pb, &with(&c.ante, [(**b).clone()]), &c.succ)?;
    ok(c)
}

/// Cut: `Γ ⊢ φ` from `Γ ⊢ C` and `Γ, C ⊢ φ`.
pub fn cut(
    c: &Sequent,
    cut_formula: &Formula,
    pc: &Provable,
    p: &Provable,
) -> Result<Provable, KernelError> {
    need("cut", pc, &c.ante, cut_formula)?;
    need("cut", p, &with(&c.ante, [cut_formula.clone()]), &c.succ)?;
    ok(c)
}

/// `Γ ⊢ ∀x P` from `Γ ⊢ P[x:=y]`, `y` not free in `Γ` and (if `y ≠ x`) occurring nowhere in `P`.
/// Quantifiers over several names are opened one name at a time (the first).
pub fn forall_r(c: &Sequent, y: &str, p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Forall(vs, body) = &c.succ else {
        return shape("∀R", "not a universal");
    };
    let Some((x, rest)) = vs.split_first() else {
        return shape("∀R", "empty binder");
    };
    let inner = if rest.is_empty() {
        (**body).clone()
    } else {
        Formula::Forall(rest.to_vec(), body.clone())
    };
    if c.ante.iter().any(|f| syntax::free_vars(f).contains(y)) {
        return shape("∀R", format!("{y} is free in the context"));
    }
    let instance = if y == x {
        inner
    } else {
        if syntax::names_of([&inner]).contains(y) {
            return shape("∀R", format!("{y} is not fresh"));
        }
        match syntax::subst1(&inner, x, &Term::Var(y.to_string())) {
            Some(f) => f,
            None => return shape("∀R", "renaming not admissible"),
        }
    };
    need("∀R", p, &c.ante, &instance)?;
    ok(c)
}

/// `Γ ⊢ ∃x1..xn P` from `Γ ⊢ P[x1..xn := w1..wn]` (admissible substitution).
pub fn exists_r(c: &Sequent, witnesses: &[Term], p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Exists(vs, body) = &c.succ else {
        return shape("∃R", "not an existential");
    };
    if vs.len() != witnesses.len() {
        return shape("∃R", "wrong number of witnesses");
    }
    let map: BTreeMap<String, Term> = vs.iter().cloned().zip(witnesses.iter().cloned()).collect();
    if map.len() != vs.len() {
        return shape("∃R", "repeated bound name");
    }
    let Some(instance) = syntax::subst_formula(body, &map) else {
        return shape("∃R", "substitution not admissible");
    };
    need("∃R", p, &c.ante, &instance)?;
    ok(c)
}

/// Equality rewriting: from `Γ[x:=e], ... ⊢ φ[x:=e]` conclude `Γ, x = e ⊢ φ` (for a variable
/// `x` not occurring in `e`; all formulas first-order). In every state where `x = e` holds,
/// each formula and its substitution instance have the same truth value.
pub fn eq_subst(c: &Sequent, idx: usize, p: &Provable) -> Result<Provable, KernelError> {
    let Some(Formula::Cmp(CmpOp::Eq, l, r)) = c.ante.get(idx) else {
        return shape("=L", "not an equation");
    };
    let (x, e) = match (l, r) {
        (Term::Var(x), e) if !syntax::term_free_vars(e).contains(x) => (x, e),
        (e, Term::Var(x)) if !syntax::term_free_vars(e).contains(x) => (x, e),
        _ => return shape("=L", "not of the form x = e with x not in e"),
    };
    let mut allowed = Vec::new();
    for f in &c.ante {
        match syntax::subst1(f, x, e) {
            Some(g) => allowed.push(g),
            None => {
                return shape(
                    "=L",
                    "context not first-order or substitution not admissible",
                )
            }
        }
    }
    let Some(succ) = syntax::subst1(&c.succ, x, e) else {
        return shape("=L", "goal not first-order");
    };
    need("=L", p, &allowed, &succ)?;
    ok(c)
}

/// Substitution instance (generalization read backwards): from `Γ' ⊢ φ'` conclude `Γ ⊢ φ` when
/// `φ'σ = φ` and every `ψσ` (ψ ∈ Γ') is in `Γ`, for an admissible substitution `σ` of terms for
/// variables in first-order formulas. Valid first-order sequents stay valid under substitution:
/// a state `ω` satisfies `ψσ` iff the state `ω` updated with the values of `σ` satisfies `ψ`.
pub fn instantiate(
    c: &Sequent,
    sigma: &BTreeMap<String, Term>,
    p: &Provable,
) -> Result<Provable, KernelError> {
    let pc = &p.conclusion;
    if !pc.ante.iter().all(syntax::is_first_order) || !syntax::is_first_order(&pc.succ) {
        return shape("inst", "not first-order");
    }
    for f in &pc.ante {
        match syntax::subst_formula(f, sigma) {
            Some(g) if c.ante.contains(&g) => {}
            _ => return shape("inst", "an antecedent instance is not in the context"),
        }
    }
    if syntax::subst_formula(&pc.succ, sigma).as_ref() != Some(&c.succ) {
        return shape("inst", "the goal is not the instance");
    }
    ok(c)
}
