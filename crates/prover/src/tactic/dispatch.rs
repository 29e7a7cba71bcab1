//! The dispatcher: the one function that looks at a goal's kind and calls the tactic for it
//! ([`prove`]), after the steps every goal gets first (splitting antecedent conjunctions,
//! closing by an assumption, the lemma store). [`Prover::new`] builds a prover that recurses into
//! it.
//!
//! Not for: the tactics themselves. Each arm here is one call into a goal-kind module; the order
//! of the arms and of the steps before them is the order in which the search tries things.

use super::failure::Failure;
use super::path::Path;
use super::search::Prover;
use super::{arith, boxes, loops, ode, propositional, refine};
use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use logic::ast::{Formula, Program};
use smt::{ArithOracle, QueryOptions};
use std::sync::atomic::Ordering;

impl<'a> Prover<'a> {
    /// A prover with the default settings, searching with this module's dispatcher.
    pub fn new(oracles: Vec<(&'a str, &'a (dyn ArithOracle + Sync))>, opts: QueryOptions) -> Self {
        Prover::with_dispatch(oracles, opts, prove)
    }
}

/// The main goal-directed search.
pub(super) fn prove(pr: &Prover, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
    // Split antecedent conjunctions first: facts become individually usable (and keepable
    // across loops).
    if let Some(i) = goal.ante.iter().position(|f| matches!(f, Formula::And(..))) {
        return propositional::and_left(pr, &goal, i, path);
    }
    if let Ok(p) = kernel::close(&goal) {
        return Ok(p);
    }
    if let (Formula::Box(..) | Formula::Refines(..), Some(store)) = (&goal.succ, &pr.lemmas) {
        if let Some(p) = store.find(&goal) {
            if let Ok(q) = kernel::weaken(&goal, &p) {
                pr.lemmas_reused.fetch_add(1, Ordering::Relaxed);
                return Ok(q);
            }
        }
        if let Some(p) = refine::by_stored_refinement(pr, &goal, store, path) {
            return Ok(p);
        }
        let r = prove_split(pr, goal, path);
        if let Ok(p) = &r {
            store.add(p);
        }
        return r;
    }
    prove_split(pr, goal, path)
}

/// [`prove`] once the antecedent has no top-level conjunctions: by the succedent's kind.
fn prove_split(pr: &Prover, goal: Sequent, path: &Path) -> Result<Provable, Failure> {
    match &goal.succ {
        Formula::Imply(a, b) => propositional::imply_right(pr, &goal, a, b, path),
        Formula::And(a, b) => propositional::and_right(pr, &goal, a, b, path),
        Formula::Equiv(a, b) => propositional::equiv_right(pr, &goal, a, b, path),
        Formula::Forall(vs, body) => propositional::forall_right(pr, &goal, vs, body, path),
        Formula::Box(a, post) => prove_box(pr, &goal, a, post, path),
        Formula::Refines(..) => refine::prove_refinement(pr, &goal, path),
        f if syntax::is_first_order(f) && goal.ante.iter().all(syntax::is_first_order) => {
            arith::prove_arith(pr, goal, path)
        }
        // An arithmetic goal with modal or uninterpreted facts: the arithmetic cannot use
        // them, so hide them (weakening) and prove the rest.
        f if syntax::is_first_order(f) => propositional::hide_non_first_order(pr, &goal, path),
        _ => Err(pr.unsupported(path, &goal, &outside_fragment(&goal))),
    }
}

/// `Γ ⊢ [α]P` by the program's kind.
fn prove_box(
    pr: &Prover,
    goal: &Sequent,
    a: &Program,
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    match a {
        Program::Assign(x, e) => boxes::assign(pr, goal, x, e, post, path),
        Program::AssignAny(x) => boxes::havoc(pr, goal, x, post, path),
        Program::Test(q) => boxes::test(pr, goal, q, post, path),
        Program::Choice(l, r) => boxes::choice(pr, goal, l, r, post, path),
        Program::Seq(l, r) => boxes::sequence(pr, goal, a, (l, r), post, path),
        Program::If(q, l, r) => boxes::if_then_else(pr, goal, q, (l, r.as_deref()), post, path),
        Program::Loop(body, anns) => loops::prove_loop(pr, goal, body, anns, post, path),
        Program::Ode(ode) => ode::prove_ode(pr, goal, ode, post, path),
        Program::Const(n) => boxes::program_constant(pr, goal, n, post, path),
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
