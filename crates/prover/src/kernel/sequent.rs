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

/// The two cases of an interpreted application `app` (the library's `abs`, `min`, `max`, whose
/// case definition `if a < b then x else y` is [`logic::symbols::interpreted_case`]) in a
/// quantifier-free first-order sequent: `Γ ⊢ φ` from `Γ[app:=x], a < b ⊢ φ[app:=x]` and
/// `Γ[app:=y], a >= b ⊢ φ[app:=y]`. Soundness: every state satisfies `a < b` or `a >= b`; in
/// the first `app` has the value of `x` (in the second of `y`), and replacing a term by one of
/// equal value in a formula without binders keeps its truth, so the state satisfies the
/// premise's antecedent and hence `φ`.
pub fn interpreted_cases(
    c: &Sequent,
    app: &Term,
    p_lt: &Provable,
    p_ge: &Provable,
) -> Result<Provable, KernelError> {
    let Term::FuncApp(f, args) = app else {
        return shape("cases", "not a function application");
    };
    let Some((a, b, x, y)) = logic::symbols::interpreted_case(f, args) else {
        return shape("cases", "not a supported interpreted function");
    };
    let all = c.ante.iter().chain(std::iter::once(&c.succ));
    if !all.clone().all(quantifier_free) {
        return shape("cases", "the sequent is not quantifier-free first-order");
    }
    let case = |by: &Term, cond: Formula| {
        let mut ante: Vec<Formula> = c.ante.iter().map(|g| replace_term(g, app, by)).collect();
        ante.push(cond);
        (ante, replace_term(&c.succ, app, by))
    };
    let (ante_lt, succ_lt) = case(&x, Formula::Cmp(CmpOp::Lt, a.clone(), b.clone()));
    let (ante_ge, succ_ge) = case(&y, Formula::Cmp(CmpOp::Ge, a, b));
    need("cases <", p_lt, &ante_lt, &succ_lt)?;
    need("cases >=", p_ge, &ante_ge, &succ_ge)?;
    ok(c)
}

/// Is `f` first-order arithmetic without quantifiers?
fn quantifier_free(f: &Formula) -> bool {
    syntax::is_first_order(f) && !f.has_quantifier()
}

/// `f` (quantifier-free) with every occurrence of the term `from` replaced by `to`.
pub fn replace_term(f: &Formula, from: &Term, to: &Term) -> Formula {
    syntax::rewrite_terms(f, &mut |s| (s == from).then(|| to.clone()))
}

/// Discrete ghost: `Γ ⊢ φ` from `Γ, x0 = e ⊢ φ` for an arithmetic term `e` and a name `x0` that
/// occurs nowhere in the conclusion or in `e` (as a symbol of any kind). Soundness: let
/// `ω ⊨ Γ` and let `ω'` be `ω` with `x0` set to the value of `e` in `ω`. `x0` occurs in neither
/// `Γ` nor `e`, so `ω' ⊨ Γ` and `e` has the same value in `ω'` (coincidence), hence
/// `ω' ⊨ x0 = e`; by the premise `ω' ⊨ φ`, and `φ` does not mention `x0`, so `ω ⊨ φ`. (This
/// is how `old(v)` in an ODE invariant names the value `v` has when the ODE starts.)
pub fn ghost(c: &Sequent, x0: &str, e: &Term, p: &Provable) -> Result<Provable, KernelError> {
    if !syntax::term_is_arith(e) {
        return shape("ghost", "the ghost's value is not an arithmetic term");
    }
    if c.names().contains(x0) || logic::symbols::names_in_term(e).contains(x0) {
        return shape("ghost", format!("{x0} is not fresh"));
    }
    let eq = Formula::Cmp(CmpOp::Eq, Term::Var(x0.to_string()), e.clone());
    need("ghost", p, &with(&c.ante, [eq]), &c.succ)?;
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
