//! The arithmetic oracle: decides first-order real-arithmetic formulas.
//!
//! Everything dL-specific (modalities, definitions) must be eliminated before a formula reaches this
//! crate; the oracle sees only polynomial (or rational-function) arithmetic with `\forall`/`\exists`.
//! This is the only place where a "valid" verdict about arithmetic is produced, so it sits behind one
//! narrow interface ([`ArithOracle`]) that a kernel can call and a cross-check can duplicate.
//!
//! Formulas are handed to Z3 as SMT-LIB2 text (numbers are written exactly, as integer quotients, so
//! nothing is rounded), which also lets a second solver process check the very same text.

mod smtlib;
mod value;
mod z3oracle;

pub use smtlib::{to_smtlib_assertion, SmtLibError};
pub use value::{parse_z3_value, ModelValue};
pub use z3oracle::Z3Oracle;

use std::collections::BTreeMap;
use std::time::Duration;

/// A counterexample: values of the free variables that make the formula false.
#[derive(Clone, Debug, PartialEq)]
pub struct Counterexample {
    pub values: BTreeMap<String, ModelValue>,
}

impl Counterexample {
    /// The exact rational valuation, when every value is rational.
    pub fn rational_valuation(&self) -> Option<BTreeMap<String, logic::Rational>> {
        self.values
            .iter()
            .map(|(k, v)| match v {
                ModelValue::Rational(r) => Some((k.clone(), r.clone())),
                ModelValue::Algebraic { .. } => None,
            })
            .collect()
    }
}

/// The verdict on a validity question.
#[derive(Clone, Debug, PartialEq)]
pub enum Validity {
    /// The formula is true in every state (its negation is unsatisfiable).
    Valid,
    /// The formula is false in the given state.
    Invalid(Counterexample),
    /// The solver gave up (timeout, incompleteness); the reason is Z3's.
    Unknown(String),
}

/// Errors from translating or running a query (not verdicts).
#[derive(Debug, thiserror::Error)]
pub enum SmtError {
    #[error(transparent)]
    Translate(#[from] SmtLibError),
    #[error("solver error: {0}")]
    Solver(String),
}

/// Options of one query.
#[derive(Clone, Debug)]
pub struct QueryOptions {
    /// Wall-clock limit per query; `None` means no limit.
    pub timeout: Option<Duration>,
}

impl Default for QueryOptions {
    fn default() -> Self {
        QueryOptions {
            timeout: Some(Duration::from_secs(30)),
        }
    }
}

/// Decides validity of first-order real-arithmetic formulas.
pub trait ArithOracle {
    /// Is `formula` true for every value of its free variables?
    fn valid(&self, formula: &logic::Formula, opts: &QueryOptions) -> Result<Validity, SmtError>;
}
