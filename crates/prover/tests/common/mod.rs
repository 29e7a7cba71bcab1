//! Shared by the model and refinement test binaries (separate processes on purpose).
use prover::{prove_entry, ProveOptions, Status};

pub fn archive() -> Option<logic::Archive> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/highway/abz25.kyx"
    );
    let src = std::fs::read_to_string(path).ok()?;
    Some(logic::parse_archive(path, &src).expect("model parses"))
}

#[allow(dead_code)] // not every test binary that includes this module uses it
pub fn check(name: &str, expect: Status) {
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
