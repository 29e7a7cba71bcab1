//! The logic core of dlguard: differential dynamic logic (dL) as KeYmaera X writes it.
//!
//! * [`ast`] — terms over exact rationals, formulas, hybrid programs.
//! * [`diag`] — located diagnostics (file, line, column, underlined source).
//!
//! Everything above this crate (prover, ModelPlex, NN verification) consumes these types.

pub mod archive;
pub mod ast;
pub mod decimal;
pub mod diag;
pub mod eval;
pub mod expand;
pub mod interval;
pub mod lexer;
pub mod ncubev;
pub mod parser;
pub mod poly;
pub mod printer;
pub mod sorts;
pub mod subst;
pub mod symbols;

pub use archive::{library, parse_archive, Archive, Entry, EntryKind};
pub use ast::{CmpOp, Formula, Program, Rational, Term};
pub use diag::Diagnostic;
pub use parser::{parse_formula, parse_program, parse_term};
