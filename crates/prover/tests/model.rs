//! The paper's model: its theorems prove; its NN-property entry (not a theorem) does not.
use prover::{prove_entry, ProveOptions, Status};

fn archive() -> Option<logic::Archive> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/highway/abz25.kyx");
    let src = std::fs::read_to_string(path).ok()?;
    Some(logic::parse_archive(path, &src).expect("model parses"))
}

fn check(name: &str, expect: Status) {
    let Some(a) = archive() else {
        eprintln!("SKIP: model not found");
        return;
    };
    let e = a.entries.iter().find(|e| e.name == name).expect("entry exists");
    let r = prove_entry(e, &ProveOptions::default()).unwrap();
    eprintln!("{}: {:?} in {:.2}s, {} goals, {:.2}s arith", r.name, r.status, r.time_s, r.goals, r.arith_s);
    if let Some(f) = &r.failure {
        eprintln!("{}", prover::entry::describe_failure(f));
    }
    assert_eq!(r.status, expect, "{name}");
}

#[test]
fn safe_back_invariant() {
    check("ABZ/safeBackT invariant", Status::Proved);
}
#[test]
fn safe_front_invariant() {
    check("ABZ/safeFrontT invariant", Status::Proved);
}
#[test]
fn safety_back() {
    check("ABZ/Safety - Back", Status::Proved);
}
#[test]
fn safety_front() {
    check("ABZ/Safety - Front", Status::Proved);
}
#[test]
fn refinement_controller() {
    check("ABZ/Refinement Controller", Status::Proved);
}
#[test]
fn refinement_model_nn() {
    check("ABZ/Refinement modelNN", Status::Proved);
}
#[test]
fn safety_back_nn() {
    check("ABZ/Safety Back - NN", Status::Proved);
}
#[test]
fn nn_controller_step() {
    check("ABZ/NN controller step", Status::Proved);
}
