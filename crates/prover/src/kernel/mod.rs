//! The proof kernel: the only code that can create a [`Provable`].
//!
//! A [`Provable`] certifies that its sequent `Γ ⊢ φ` is valid (every state satisfying all of `Γ`
//! satisfies `φ`; division by zero is read as in SMT-LIB, an arbitrary but fixed value, and a
//! proof holds for every such choice). Its field is private, so code outside this module (the
//! tactics) can only obtain one through the rules below. Every rule takes the *conclusion* the
//! tactic wants and proofs of the premises, recomputes the premises that rule demands for that
//! conclusion, and checks that the given proofs establish them. Premises may have *fewer*
//! antecedent formulas than demanded (weakening is sound), never more or different ones.
//!
//! Arithmetic facts come only from [`close_arith`]: the in-process Z3 must answer "valid", and in
//! cross-check mode no second solver process may answer "not valid".

use crate::syntax::{self, Names};
use logic::ast::{Formula, Program};
use smt::Validity;

/// A sequent `ante ⊢ succ`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Sequent {
    pub ante: Vec<Formula>,
    pub succ: Formula,
}

impl Sequent {
    pub fn new(ante: Vec<Formula>, succ: Formula) -> Self {
        Sequent { ante, succ }
    }
    /// The name of every symbol of every kind occurring in the sequent (see
    /// [`logic::symbols`]): a name not in this set is fresh for it.
    pub fn names(&self) -> Names {
        syntax::names_of(self.ante.iter().chain(std::iter::once(&self.succ)))
    }
    /// The validity question as one formula `∧ante → succ`.
    pub fn as_formula(&self) -> Formula {
        if self.ante.is_empty() {
            self.succ.clone()
        } else {
            Formula::Imply(
                Box::new(syntax::conj(self.ante.iter().cloned())),
                Box::new(self.succ.clone()),
            )
        }
    }
}

/// A proved sequent. Only this module can construct one.
#[derive(Clone, Debug)]
pub struct Provable {
    conclusion: Sequent,
}

impl Provable {
    pub fn conclusion(&self) -> &Sequent {
        &self.conclusion
    }
}

/// Why a rule refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum KernelError {
    #[error("rule {rule} does not apply: {why}")]
    Shape { rule: &'static str, why: String },
    #[error("arithmetic not valid")]
    NotValid(Box<Validity>),
    #[error("arithmetic undecided: {0}")]
    Unknown(String),
    #[error("oracles disagree: {0}")]
    Disagree(String),
    #[error("solver error: {0}")]
    Solver(String),
}

fn shape<T>(rule: &'static str, why: impl Into<String>) -> Result<T, KernelError> {
    Err(KernelError::Shape {
        rule,
        why: why.into(),
    })
}

fn ok(conclusion: &Sequent) -> Result<Provable, KernelError> {
    Ok(Provable {
        conclusion: conclusion.clone(),
    })
}

/// `p` proves `succ` from antecedents that are all among `allowed`.
fn establishes(p: &Provable, allowed: &[Formula], succ: &Formula) -> bool {
    if p.conclusion.succ != *succ {
        return false;
    }
    let ante = &p.conclusion.ante;
    // Long antecedents (a block of assignments adds one equation each) are looked up in a hash
    // set: the pairwise comparison is quadratic.
    if ante.len().saturating_mul(allowed.len()) <= 1024 {
        ante.iter().all(|f| allowed.contains(f))
    } else {
        let set: std::collections::HashSet<&Formula> = allowed.iter().collect();
        ante.iter().all(|f| set.contains(f))
    }
}

fn need(
    rule: &'static str,
    p: &Provable,
    allowed: &[Formula],
    succ: &Formula,
) -> Result<(), KernelError> {
    if establishes(p, allowed, succ) {
        Ok(())
    } else {
        shape(rule, "a premise proves a different sequent")
    }
}

fn with(ante: &[Formula], extra: impl IntoIterator<Item = Formula>) -> Vec<Formula> {
    let mut v = ante.to_vec();
    v.extend(extra);
    v
}

pub(crate) fn box_parts(c: &Sequent) -> Option<(&Program, &Formula)> {
    match &c.succ {
        Formula::Box(a, p) => Some((a, p)),
        _ => None,
    }
}

mod arith;
mod odes;
mod programs;
mod refine;
mod sequent;
mod signs;

pub use arith::*;
pub use odes::*;
pub use programs::*;
pub use refine::*;
pub use sequent::*;
pub use signs::SignVerdict;
