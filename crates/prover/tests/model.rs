//! The paper's model: its theorems prove; its NN-property entry (not a theorem) does not.
use prover::{prove_entry, ProveOptions, Status};

fn archive() -> Option<logic::Archive> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/highway/abz25.kyx"
    );
    let src = std::fs::read_to_string(path).ok()?;
    Some(logic::parse_archive(path, &src).expect("model parses"))
}

fn check(name: &str, expect: Status) {
    let Some(a) = archive() else {
        eprintln!("SKIP: model not found");
        return;
    };
    let e = a
        .entries
        .iter()
        .find(|e| e.name == name)
        .expect("entry exists");
    let r = prove_entry(e, &ProveOptions::default()).unwrap();
    eprintln!(
        "{}: {:?} in {:.2}s, {} goals, {:.2}s arith",
        r.name, r.status, r.time_s, r.goals, r.arith_s
    );
    if let Some(f) = &r.failure {
        eprintln!("{}", prover::entry::describe_failure(f));
    }
    assert_eq!(r.status, expect, "{name}");
}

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
