//! The paper's Lemma: the NN controller refines ctrlT, and the NN loop refines the proven loop.
//! (Own test binary, i.e. a fresh process: see the report on Z3 state across many queries.)
mod common;
use common::check;
use prover::Status;

#[test]
fn refinement_lemmas_prove() {
    check("ABZ/Refinement Controller", Status::Proved);
    check("ABZ/Refinement modelNN", Status::Proved);
}
