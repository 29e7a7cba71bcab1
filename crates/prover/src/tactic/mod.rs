//! The proof search (untrusted): decomposes goals with the kernel's rules, splits cases, clears
//! denominators with certified signs, and hands first-order leaves to the oracles in parallel.
//! Nothing here can forge a proof: every [`Provable`](crate::kernel::Provable) comes out of
//! [`crate::kernel`].
//!
//! Not for: deciding what is sound (the kernel checks every step), reading archives or reporting
//! entries ([`crate::entry`]), or finding invariants beyond the candidates in [`crate::hints`].
//!
//! # Module map
//!
//! One module per goal kind over a shared bottom layer, listed from the top down; a module uses
//! only modules below it.
//!
//! * `dispatch` — the dispatcher: looks at a goal's kind and calls the module for it, after the
//!   steps every goal gets first (∧L, closing by an assumption, the lemma store); builds
//!   [`Prover`]s ([`Prover::new`]) that recurse into it.
//! * `propositional` — →R, ∧R, ↔R, ∀R, ∧L; hiding the facts an arithmetic goal cannot use.
//! * `boxes` — discrete box goals: `[:=]` (long runs as one block), `[:*]`, `[?]`, `[++]`, `[;]`
//!   (an ODE at the end by a cut of the postcondition), `if`, program constants.
//! * `loops` — loop induction: the given invariant, else the tactic's and the prover's
//!   candidates in turn.
//! * `ode` — ODE goals: the solution axiom where it applies, else differential invariants, cuts
//!   and weakening, with `old(e)` ghosts. Uses `ode_solution`.
//! * `ode_solution` — the solution axiom's premise, conjunct by conjunct (lemmas, splits on the
//!   sign of the time derivative, goals generalized to the state at `τ`).
//! * `refine` — refinement goals `a <= b`; box goals through a stored refinement.
//! * `arith` — first-order goals before the oracles: trivial facts, `=L`, `abs`/`min`/`max`
//!   cases, ∨L, chaining an order goal through a hypothesis. Uses `close`.
//! * `close` — first-order leaves: the cache, the abstraction (sign classes), contradictory
//!   facts, denominators with certified signs, and the oracle calls.
//! * `search` — the shared context [`Prover`] (settings, caches, counters) and the steps every
//!   tactic uses: [`Prover::prove`], parallel pairs, memoised goals, fresh names, failures from
//!   kernel errors.
//! * `lemmas` — [`LemmaStore`], proved modal and refinement lemmas shared across entries.
//! * `failure` — [`Failure`] and [`FailReason`]; the exact re-check of counterexamples
//!   ([`confirm`]).
//! * `path` — [`Path`] (a goal's steps and query limits), the quick-attempt limits, short labels.
//!
//! Dependency order, bottom first: `path`, `failure`, `lemmas` (no other tactic module) →
//! `search` → `close` → `arith`; `propositional`, `boxes`, `loops`, `refine` and `ode_solution`
//! use only the bottom layer (`search` and below) → `ode` (also `ode_solution`) → `dispatch` (every
//! goal-kind module) → this module (re-exports).
//!
//! Recursion without a module circle: a tactic proves its sub-goals with [`Prover::prove`],
//! defined in `search`, which calls the dispatcher through the function pointer the prover was
//! built with. Only `dispatch` names the goal-kind modules, and no goal-kind module names
//! `dispatch`.

mod arith;
mod boxes;
mod close;
mod dispatch;
mod failure;
mod lemmas;
mod loops;
mod ode;
mod ode_solution;
mod path;
mod propositional;
mod refine;
mod search;

pub use arith::ordered;
pub use failure::{confirm, FailReason, Failure};
pub use lemmas::LemmaStore;
pub use path::{short, Path, QUICK_MS, QUICK_WALL_FACTOR};
pub use search::Prover;
