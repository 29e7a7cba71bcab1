//! Failure reporting: an unproved goal ([`Failure`]) with why it failed ([`FailReason`]), and the
//! exact re-check of the oracle's counterexamples ([`confirm`]) that decides whether a reported
//! counterexample is confirmed.
//!
//! Not for: deciding goals or building proofs; turning a kernel error into a failure on a search
//! path is [`super::search::Prover::fail`].

use crate::kernel::Sequent;
use logic::ast::Formula;
use logic::eval::Tri;
use std::collections::BTreeMap;

/// An unproved goal.
#[derive(Clone, Debug)]
pub struct Failure {
    pub path: Vec<String>,
    pub goal: Box<Sequent>,
    pub reason: Box<FailReason>,
}

#[derive(Clone, Debug)]
pub enum FailReason {
    /// The oracle found a state violating the goal; `confirmed` says whether exact evaluation of
    /// the goal at that state gave `false` (None: could not be evaluated exactly).
    Counterexample {
        values: BTreeMap<String, smt::ModelValue>,
        confirmed: Option<bool>,
    },
    Unknown(String),
    Unsupported(String),
    Disagreement(String),
}

impl Failure {
    pub fn is_unknown(&self) -> bool {
        matches!(*self.reason, FailReason::Unknown(_))
    }
}

/// Exact re-check of a counterexample. Irrational (algebraic) values are replaced by rationals
/// next to their floating-point approximations; the rounded state is kept only if exact
/// evaluation confirms that it still violates the goal.
pub(super) fn rationalize(
    goal: &Sequent,
    values: BTreeMap<String, smt::ModelValue>,
) -> (BTreeMap<String, smt::ModelValue>, Option<bool>) {
    let direct = confirm(goal, &values);
    if direct.is_some() {
        return (values, direct);
    }
    let rounded: Option<BTreeMap<String, smt::ModelValue>> = values
        .iter()
        .map(|(k, v)| {
            let r = match v {
                smt::ModelValue::Rational(r) => r.clone(),
                smt::ModelValue::Algebraic { approx, .. } => logic::Rational::from_float(*approx)?,
            };
            Some((k.clone(), smt::ModelValue::Rational(r)))
        })
        .collect();
    match rounded {
        Some(r) if confirm(goal, &r) == Some(true) => (r, Some(true)),
        _ => (values, None),
    }
}

/// Re-checks a counterexample by exact rational evaluation of the goal `∧Γ → φ`: `Some(true)`
/// when the goal is really false there.
pub fn confirm(goal: &Sequent, values: &BTreeMap<String, smt::ModelValue>) -> Option<bool> {
    let mut env: BTreeMap<String, logic::Rational> = BTreeMap::new();
    for (k, v) in values {
        match v {
            smt::ModelValue::Rational(r) => {
                env.insert(k.clone(), r.clone());
            }
            smt::ModelValue::Algebraic { .. } => return None,
        }
    }
    // Symbols the solver left unconstrained do not matter; give them 0 (by key: `x` and `x()`
    // are different symbols).
    for k in logic::symbols::arith_keys(&goal.as_formula()) {
        env.entry(k)
            .or_insert_with(|| logic::Rational::from_integer(0.into()));
    }
    match kleene(&goal.as_formula(), &env) {
        Tri::False => Some(true),
        Tri::True => Some(false),
        Tri::Unknown => None,
    }
}

/// Kleene evaluation: an atom that cannot be evaluated exactly (division by zero) is unknown,
/// so a `False` verdict holds for every reading of division by zero.
fn kleene(f: &Formula, env: &BTreeMap<String, logic::Rational>) -> Tri {
    match f {
        Formula::True => Tri::True,
        Formula::False => Tri::False,
        Formula::Cmp(..) => match logic::eval::eval_formula_exact(f, env) {
            Ok(true) => Tri::True,
            Ok(false) => Tri::False,
            Err(_) => Tri::Unknown,
        },
        Formula::Not(a) => !kleene(a, env),
        Formula::And(a, b) => kleene(a, env).and(kleene(b, env)),
        Formula::Or(a, b) => kleene(a, env).or(kleene(b, env)),
        Formula::Imply(a, b) => kleene(a, env).imply(kleene(b, env)),
        Formula::Equiv(a, b) => kleene(a, env).equiv(kleene(b, env)),
        _ => Tri::Unknown,
    }
}
