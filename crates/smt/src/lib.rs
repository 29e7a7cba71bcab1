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
pub use z3oracle::{QueryCost, Z3Oracle};

use std::collections::BTreeMap;
use std::time::Duration;

/// A counterexample: values of the free variables that make the formula false.
#[derive(Clone, Debug, PartialEq)]
pub struct Counterexample {
    pub values: BTreeMap<String, ModelValue>,
}

/// `x = 1/2, y = -3` (dL numbers; algebraic values as Z3 printed them).
impl std::fmt::Display for Counterexample {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, (k, v)) in self.values.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{k} = {v}")?;
        }
        Ok(())
    }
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

/// A deterministic amount of solver work, in Z3's resource units (`rlimit`). Unlike a wall-clock
/// timeout, a query limited by effort gets the same answer on an idle and on a loaded machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Effort(pub u64);

impl Effort {
    /// Z3 resource units per second of nlsat work: a conservative figure for the 2-core
    /// development machine (measured rates range from 0.06 to 5.6 million units per second,
    /// mostly 1-3 million, because not all of nlsat's work is counted). Only used to express
    /// efforts in familiar units; nothing depends on its accuracy.
    pub const UNITS_PER_SECOND: u64 = 1_000_000;

    /// The effort that takes about `seconds` on the reference machine.
    pub fn reference_seconds(seconds: f64) -> Effort {
        Effort((seconds.max(0.0) * Self::UNITS_PER_SECOND as f64) as u64)
    }
}

/// Decides validity of first-order real-arithmetic formulas.
pub trait ArithOracle {
    /// Is `formula` true for every value of its free variables?
    fn valid(&self, formula: &logic::Formula, opts: &QueryOptions) -> Result<Validity, SmtError>;

    /// [`ArithOracle::valid`], giving up after `effort` (when the oracle can measure work
    /// deterministically; others ignore it and use only the wall-clock timeout).
    fn valid_within(
        &self,
        formula: &logic::Formula,
        opts: &QueryOptions,
        effort: Option<Effort>,
    ) -> Result<Validity, SmtError> {
        let _ = effort;
        self.valid(formula, opts)
    }
}
