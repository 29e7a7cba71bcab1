//! A prover for differential dynamic logic over the highway model's fragment.
//!
//! * [`kernel`] — the trusted core: [`kernel::Provable`] can only be built by its rules (sequent
//!   calculus, box axioms for discrete programs, loop induction, the ODE solution axiom for
//!   nilpotent systems, differential invariants/cuts/weakening, refinement rules, and the
//!   arithmetic rule that asks the [`smt::ArithOracle`]s).
//! * [`tactic`] — untrusted proof search on top of the kernel, one module per goal kind (its
//!   module map says which).
//! * [`external`] — a second solver process for cross-checking arithmetic.
//! * [`entry`] — proving archive entries and reporting.

pub mod clear;
pub mod cpu;
pub mod entry;
pub mod external;
pub mod hints;
pub mod kernel;
pub mod ode;
pub mod profile;
pub mod syntax;
pub mod tactic;

pub use entry::{prove_entry, EntryReport, ProveOptions, Status};
pub use kernel::{Provable, Sequent};
pub use tactic::{FailReason, Failure, LemmaStore, Prover};
