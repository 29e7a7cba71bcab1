//! First-order helpers the chase needs: free variables, capture-avoiding substitution, fresh names.
//! They work on modality-free formulas only: the chase eliminates programs from the inside out, so
//! every formula it substitutes into is first order.

use logic::ast::{Formula, Term};
use std::collections::{BTreeMap, BTreeSet};

/// Adds the variables of `t` to `out` ([`logic::symbols`]; function symbols are rigid and not
/// variables).
pub fn term_vars(t: &Term, out: &mut BTreeSet<String>) {
    out.extend(logic::symbols::term_vars(t).names);
}

/// Free variables of a first-order formula ([`logic::symbols`]). A predicational would make the
/// set "everything"; callers that must know use [`free_vars_checked`].
pub fn free_vars(f: &Formula) -> BTreeSet<String> {
    logic::symbols::free_vars(f).names
}

/// The names of every symbol of every kind in the formula: what fresh names must avoid.
pub fn all_names(f: &Formula) -> BTreeSet<String> {
    logic::symbols::names_in_formula(f)
}

fn to_subst(s: &BTreeMap<String, Term>) -> logic::subst::Subst {
    logic::subst::Subst {
        vars: s.iter().map(|(k, v)| (k.clone(), v.clone())).collect(),
        ..Default::default()
    }
}

/// Simultaneous capture-avoiding substitution (`logic::subst`) in a first-order formula. The
/// chase only substitutes into first-order formulas, where no program can capture a variable,
/// so `logic::subst` cannot report a clash; its binders are the chase's fresh names, so it never
/// needs to rename them either.
pub fn subst_formula(f: &Formula, s: &BTreeMap<String, Term>, _fresh: &mut Fresh) -> Formula {
    logic::subst::subst_formula(f, &to_subst(s))
        .expect("substitution into a first-order formula cannot clash with a program")
}

/// A supply of names that occur nowhere in the input: `x_0`, `x_1`, ... (KeYmaera X's indexed
/// names), skipping any name already taken ([`logic::symbols::FreshNames`]).
pub type Fresh = logic::symbols::FreshNames;

/// Free variables, or `None` when the formula has modalities or program comparisons.
pub fn free_vars_checked(f: &Formula) -> Option<BTreeSet<String>> {
    fn first_order(f: &Formula) -> bool {
        match f {
            Formula::Box(..)
            | Formula::Diamond(..)
            | Formula::Refines(..)
            | Formula::ProgEq(..) => false,
            Formula::Not(a) | Formula::Differential(a) => first_order(a),
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Imply(a, b)
            | Formula::Equiv(a, b) => first_order(a) && first_order(b),
            Formula::Forall(_, b) | Formula::Exists(_, b) => first_order(b),
            _ => true,
        }
    }
    let fv = logic::symbols::free_vars(f);
    (first_order(f) && !fv.top).then_some(fv.names)
}
