//! The logic core of dlguard: differential dynamic logic (dL) as KeYmaera X writes it.
//!
//! * [`ast`] — terms over exact rationals, formulas, hybrid programs.
//! * [`diag`] — located diagnostics (file, line, column, underlined source).
//!
//! Everything above this crate (prover, ModelPlex, NN verification) consumes these types.

pub mod ast;
pub mod diag;
pub mod eval;
pub mod interval;
pub mod ncubev;
pub mod poly;

pub use ast::{CmpOp, Formula, Program, Rational, Term};
pub use diag::Diagnostic;
