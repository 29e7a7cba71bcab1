//! The Rust half of the `dlguard` Python package (`python/`): everything the package does runs
//! here, over the workspace crates, and Python only passes values through.
//!
//! Without the `python` feature this crate is pure Rust, built and tested by `cargo test
//! --workspace` without Python: the presets and highway-env config dicts ([`presets`]), one
//! environment with gymnasium's seeding ([`single`]), N environments stepped across threads into
//! flat buffers with NEXT_STEP autoreset ([`vector`]), the shield and monitor decisions
//! ([`guard`]), and verify / prove requests answered with the command line's JSON
//! ([`requests`]). With it, [`py`] is the PyO3 module `dlguard._dlguard` over them (the GIL is
//! released while Rust works; no panic crosses into Python).
//!
//! Not for new semantics: the simulator is `highway`, the monitor `shield`, the verifier
//! `nnv`, the prover `prover`; a behaviour that Python needs and the command line lacks goes
//! into those crates.

pub mod error;
pub mod guard;
pub mod presets;
pub mod requests;
pub mod single;
pub mod spin_pool;
pub mod vector;

#[cfg(feature = "python")]
pub mod py;

pub use error::{ErrorKind, GlueError};
