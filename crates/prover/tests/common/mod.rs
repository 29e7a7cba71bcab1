//! Shared by the model and refinement test binaries (separate processes on purpose).
use prover::{prove_entry, ProveOptions, Status};

pub fn archive() -> Option<logic::Archive> {
    archive_at("abz25.kyx")
}

/// An archive of `models/highway/` (the model, or its NN property `abz25-nn-property.kyx`).
pub fn archive_at(file: &str) -> Option<logic::Archive> {
    let path = format!("{}/../../models/highway/{file}", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).ok()?;
    Some(logic::parse_archive(&path, &src).expect("model parses"))
}

#[allow(dead_code)] // not every test binary that includes this module uses it
pub fn check(name: &str, expect: Status) {
    check_in("abz25.kyx", name, expect)
}

/// Proves the entry of the archive `file` of `models/highway/` and checks the status.
#[allow(dead_code)]
pub fn check_in(file: &str, name: &str, expect: Status) {
    let Some(a) = archive_at(file) else {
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
