//! First-order helpers the chase needs: free variables, capture-avoiding substitution, fresh names.
//! They work on modality-free formulas only: the chase eliminates programs from the inside out, so
//! every formula it substitutes into is first order.

use logic::ast::{Formula, Term};
use std::collections::{BTreeMap, BTreeSet};

/// Adds the variables of `t` to `out` (`logic::vars`).
pub fn term_vars(t: &Term, out: &mut BTreeSet<String>) {
    out.extend(logic::vars::term_vars(t).names);
}

/// Free variables of a first-order formula (`logic::vars`).
pub fn free_vars(f: &Formula) -> BTreeSet<String> {
    logic::vars::free_vars(f).names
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

/// A supply of names that occur nowhere in the input: `x_1`, `x_2`, ... (KeYmaera X's indexed
/// names), skipping any name already taken.
#[derive(Default, Clone, Debug)]
pub struct Fresh {
    taken: BTreeSet<String>,
}

impl Fresh {
    pub fn avoiding(taken: BTreeSet<String>) -> Self {
        Fresh { taken }
    }

    pub fn reserve(&mut self, name: &str) {
        self.taken.insert(name.to_string());
    }

    pub fn name(&mut self, base: &str) -> String {
        let stem = match base.rsplit_once('_') {
            Some((s, idx)) if !s.is_empty() && idx.bytes().all(|b| b.is_ascii_digit()) => s,
            _ => base,
        };
        let stem = stem.trim_end_matches('_');
        for i in 0.. {
            let cand = format!("{stem}_{i}");
            if !self.taken.contains(&cand) {
                self.taken.insert(cand.clone());
                return cand;
            }
        }
        unreachable!()
    }
}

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
    first_order(f).then(|| free_vars(f))
}
