//! The paper's model: its theorems prove; its NN-property entry (not a theorem) does not.
mod common;
use common::check;
use prover::Status;

/// One test, entries in sequence: the solver timeouts are wall-clock, so the theorems are not
/// proved concurrently with each other (the prover itself runs goals in parallel).
#[test]
fn model_theorems_prove() {
    for name in [
        "ABZ/safeBackT invariant",
        "ABZ/safeFrontT invariant",
        "ABZ/Safety - Back",
        "ABZ/Safety - Front",
        "ABZ/Safety Back - NN",
        "ABZ/NN controller step",
    ] {
        check(name, Status::Proved);
    }
    // The NN's outputs are unconstrained in this entry; only NN verification can establish it.
    check("ABZ/Simplified NN property", Status::NotProved);
}
