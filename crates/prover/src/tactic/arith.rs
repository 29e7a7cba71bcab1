//! First-order goals `Γ ⊢ φ` before they reach the oracles: trivial facts dropped, equations
//! `x = e` substituted (`=L`), the library's `abs`/`min`/`max` split into their cases, antecedent
//! disjunctions split (only when the goal resists as a whole), and order goals chained through a
//! hypothesis (transitivity from a schematic linear lemma). Each leaf goes to [`super::close`].
//!
//! Not for: asking the oracles, clearing denominators or deciding abstractions (all in
//! [`super::close`]); modal goals.

use super::close::{close_leaf, is_large};
use super::failure::Failure;
use super::path::{push, short, Path, QUICK_MS};
use super::search::{with, Prover};
use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use logic::ast::{CmpOp, Formula, Term};
use std::collections::BTreeMap;

/// First-order goals: equations, case splits, denominators, then the oracles.
pub(super) fn prove_arith(pr: &Prover, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
    // Drop trivial facts.
    if let Some(i) = goal.ante.iter().position(|f| *f == Formula::True) {
        let mut ante = goal.ante.clone();
        ante.remove(i);
        let p = pr.prove(Sequent::new(ante, goal.succ.clone()), path)?;
        return pr.k(path, &goal, kernel::weaken(&goal, &p));
    }
    // Substitute equations x = e.
    if let Some((i, x, e)) = find_equation(&goal.ante) {
        return substitute(pr, &goal, i, (&x, &e), path);
    }
    if is_large(&goal) {
        return close_leaf(pr, goal, path);
    }
    // The library's `abs`, `min`, `max`: split on their cases (polynomial goals for the
    // oracles and the sign decision) while there are few; beyond that the oracle gets
    // them as `ite` terms.
    if let Some(app) = interpreted_application(&goal) {
        return interpreted_cases(pr, &goal, &app, path);
    }
    // Split antecedent disjunctions into cases, but only when the goal resists as a whole
    // (the solver handles propositional structure itself; splitting multiplies goals).
    // Split the most relevant disjunction first: the one with the fewest variables that the
    // goal does not mention (facts about overwritten values come last).
    if let Some(i) = most_relevant_disjunction(&goal) {
        let quick = path.quick(QUICK_MS);
        match close_leaf(pr, goal.clone(), &quick) {
            Ok(p) => return Ok(p),
            Err(f) if !f.is_unknown() => return Err(f),
            Err(_) => {}
        }
        return or_left(pr, &goal, i, path);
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
        match close_leaf(pr, goal.clone(), &first) {
            Ok(p) => return Ok(p),
            Err(f) if !f.is_unknown() => return Err(f),
            Err(_) => {}
        }
        if let Some(p) = chain(pr, &goal, path) {
            return Ok(p);
        }
    }
    close_leaf(pr, goal, path)
}

/// `Γ, x = e ⊢ φ` (the equation at `i`) from `Γ[x:=e] ⊢ φ[x:=e]`.
fn substitute(
    pr: &Prover,
    goal: &Sequent,
    i: usize,
    (x, e): (&str, &Term),
    path: &Path,
) -> Result<Provable, Failure> {
    let mut ante = Vec::new();
    for (j, f) in goal.ante.iter().enumerate() {
        if j != i {
            ante.push(syntax::subst1(f, x, e).ok_or_else(|| pr.unsupported(path, goal, "=L"))?);
        }
    }
    let succ = syntax::subst1(&goal.succ, x, e).ok_or_else(|| pr.unsupported(path, goal, "=L"))?;
    let p = pr.prove(Sequent::new(ante, succ), path)?;
    pr.k(path, goal, kernel::eq_subst(goal, i, &p))
}

/// The goal from its two cases of the interpreted application `app` (`abs`, `min`, `max`).
fn interpreted_cases(
    pr: &Prover,
    goal: &Sequent,
    app: &Term,
    path: &Path,
) -> Result<Provable, Failure> {
    let Term::FuncApp(f, args) = app else {
        unreachable!("an application")
    };
    let (a, b, x, y) = logic::symbols::interpreted_case(f, args).expect("supported");
    let case = |by: &Term, cond: Formula| {
        let mut ante: Vec<Formula> = goal
            .ante
            .iter()
            .map(|g| kernel::replace_term(g, app, by))
            .collect();
        ante.push(cond);
        Sequent::new(ante, kernel::replace_term(&goal.succ, app, by))
    };
    let lt = Formula::Cmp(CmpOp::Lt, a.clone(), b.clone());
    let ge = Formula::Cmp(CmpOp::Ge, a, b);
    let name = logic::symbols::short_name(f);
    let (pa, pb) = pr.both(
        (
            case(&x, lt.clone()),
            push(path, format!("{name} case {}", short(&lt))),
        ),
        (
            case(&y, ge.clone()),
            push(path, format!("{name} case {}", short(&ge))),
        ),
    )?;
    pr.k(path, goal, kernel::interpreted_cases(goal, app, &pa, &pb))
}

/// The index of the antecedent disjunction to split first.
fn most_relevant_disjunction(goal: &Sequent) -> Option<usize> {
    let succ_vars = syntax::free_vars(&goal.succ).names;
    goal.ante
        .iter()
        .enumerate()
        .filter(|(_, f)| matches!(f, Formula::Or(..)))
        .min_by_key(|(_, f)| syntax::free_vars(f).names.difference(&succ_vars).count())
        .map(|(i, _)| i)
}

/// `Γ, A ∨ B ⊢ φ` (the disjunction at `i`) from `Γ, A ⊢ φ` and `Γ, B ⊢ φ`.
fn or_left(pr: &Prover, goal: &Sequent, i: usize, path: &Path) -> Result<Provable, Failure> {
    let Formula::Or(a, b) = &goal.ante[i] else {
        unreachable!()
    };
    let mut rest = goal.ante.clone();
    rest.remove(i);
    let total = disjunct_count(&goal.ante[i]);
    let (pa, pb) = pr.both(
        (
            Sequent::new(with(&rest, (**a).clone()), goal.succ.clone()),
            push(path, format!("∨L first {} of {total} cases", total - 1)),
        ),
        (
            Sequent::new(with(&rest, (**b).clone()), goal.succ.clone()),
            push(path, format!("∨L case: {}", short(b))),
        ),
    )?;
    pr.k(path, goal, kernel::or_l(goal, i, &pa, &pb))
}

/// Transitivity through a hypothesis: for the goal `Γ ⊢ lo ⊲ hi` and a hypothesis `c ◁ d` in
/// `Γ`, prove `lo ≤ c` and `d ≤ hi` separately, each from only the hypotheses about its own
/// variables (weakening: fewer assumptions, so still a proof of the goal), then conclude by
/// cuts. This is how a safe-distance argument goes: the follower's stopping point at time τ
/// is at most the guard's bound, the leader's is at least where it was. A strict goal needs
/// a strict hypothesis. Each part is small, where the whole goal mixes both cars' motion.
fn chain(pr: &Prover, goal: &Sequent, path: &Path) -> Option<Provable> {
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
        let Ok(p1) = pr.prove(relevant(&left), &push(&cx, "lower part".into())) else {
            continue;
        };
        let Ok(p2) = pr.prove(relevant(&right), &push(&cx, "upper part".into())) else {
            continue;
        };
        if let Some(q) = transitivity(pr, goal, hyp, (&left, &p1), (&right, &p2), &cx) {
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
    pr: &Prover,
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
    let pl = close_leaf(pr, lemma, &path.quick(QUICK_MS)).ok()?;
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

fn disjunct_count(f: &Formula) -> usize {
    match f {
        Formula::Or(a, b) => disjunct_count(a) + disjunct_count(b),
        _ => 1,
    }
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
