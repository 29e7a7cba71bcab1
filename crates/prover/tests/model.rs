//! The paper's model: its theorems and the refinement lemma prove; its NN property (not a theorem,
//! in its own file) does not.
mod common;
use common::{archive, check, check_in};
use prover::{prove_entry, LemmaStore, ProveOptions, Status};
use std::sync::Arc;

/// One test, entries in sequence: the solver timeouts are wall-clock, so the theorems are not
/// proved concurrently with each other (the prover itself runs goals in parallel). Each entry is
/// proved on its own here (no lemmas shared between entries). The refinement lemma runs in the
/// same process as the theorems: it used to come back undecided after many queries in one
/// process (Z3's shared thread-local context and its timer), which fresh contexts fixed.
#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn model_theorems_prove() {
    for name in [
        "ABZ/safeBackT invariant",
        "ABZ/safeFrontT invariant",
        "ABZ/Safety - Back",
        "ABZ/Safety - Front",
        "ABZ/Refinement Controller",
        "ABZ/Refinement modelNN",
        "ABZ/Safety Back - NN",
        "ABZ/NN controller step",
    ] {
        check(name, Status::Proved);
    }
    // The NN's outputs are unconstrained in this entry; only NN verification can establish it.
    check_in(
        "abz25-nn-property.kyx",
        "ABZ/Simplified NN property",
        Status::NotProved,
    );
}

/// In an archive run the safety theorems reuse the ODE invariance lemma that the invariant entry
/// proved (closed by weakening in the kernel), and are still proved.
#[test]
fn safety_theorems_reuse_the_invariance_lemma() {
    let Some(a) = archive() else {
        eprintln!("SKIP: model not found");
        return;
    };
    let store = Arc::new(LemmaStore::new());
    let opts = ProveOptions {
        lemmas: Some(store.clone()),
        ..ProveOptions::default()
    };
    let entry = |n: &str| a.entries.iter().find(|e| e.name == n).expect("entry");
    let first = prove_entry(entry("ABZ/safeBackT invariant"), &opts).unwrap();
    assert_eq!(first.status, Status::Proved);
    assert_eq!(first.lemmas_reused, 0, "nothing to reuse yet");
    assert!(!store.is_empty());
    for name in ["ABZ/Safety - Back", "ABZ/Safety Back - NN"] {
        let r = prove_entry(entry(name), &opts).unwrap();
        // No refinement lemma in the store: the NN loop is proved directly (by its invariant).
        assert_eq!(r.refinements_used, 0);
        eprintln!(
            "{name}: {:?}, {} goals, {} lemmas reused",
            r.status, r.goals, r.lemmas_reused
        );
        assert_eq!(r.status, Status::Proved, "{name}");
        assert!(r.lemmas_reused >= 1, "{name} did not reuse the ODE lemma");
    }
}
