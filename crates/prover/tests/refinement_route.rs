//! The NN theorem proved as the paper proves it: from the refinement lemma (`ABZ/Refinement
//! modelNN`) and the safety of the proven loop (`ABZ/Safety - Back`) by the kernel's refinement
//! rule, in one archive run; and a mutant whose NN controller does not refine ctrlT, where the
//! route is unavailable and the theorem is not proved. (The direct proof of the same entry,
//! without stored lemmas, is in tests/model.rs.)
mod common;
use prover::{prove_entry, FailReason, LemmaStore, ProveOptions, Status};
use std::sync::Arc;

fn run(archive: &logic::Archive, names: &[&str]) -> Vec<prover::EntryReport> {
    let opts = ProveOptions {
        lemmas: Some(Arc::new(LemmaStore::new())),
        ..ProveOptions::default()
    };
    names
        .iter()
        .map(|n| {
            let e = archive
                .entries
                .iter()
                .find(|e| e.name == *n)
                .expect("entry");
            let r = prove_entry(e, &opts).unwrap();
            eprintln!(
                "{n}: {:?} in {:.2} s ({:.2} s CPU), {} goals, {} refinements used",
                r.status, r.time_s, r.cpu_s, r.goals, r.refinements_used
            );
            r
        })
        .collect()
}

const ROUTE: [&str; 3] = [
    "ABZ/Safety - Back",
    "ABZ/Refinement modelNN",
    "ABZ/Safety Back - NN",
];

#[test]
fn nn_theorem_follows_from_the_refinement_lemma() {
    let Some(a) = common::archive() else {
        eprintln!("SKIP: model not found");
        return;
    };
    let rs = run(&a, &ROUTE);
    assert!(rs.iter().all(|r| r.status == Status::Proved));
    let nn = &rs[2];
    assert_eq!(nn.refinements_used, 1, "the refinement rule was not used");
    // Nothing about the NN loop is re-proved: no arithmetic at all.
    assert_eq!(nn.goals, 0);
}

#[test]
fn nn_controller_that_does_not_refine_breaks_the_route() {
    let Some(text) = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/highway/abz25.kyx"
    ))
    .ok() else {
        eprintln!("SKIP: model not found");
        return;
    };
    // The NN's fallback no longer checks that the chosen acceleration brakes (every copy of
    // NNctrl; ctrlT is unchanged).
    let anchor = "?(xf <= xl & -Bmax <= af & af <= -Bmin);";
    assert!(text.contains(anchor));
    let mutated = text.replace(anchor, "?(xf <= xl);");
    let a = logic::parse_archive("mutant.kyx", &mutated).expect("mutant parses");
    let rs = run(&a, &ROUTE);
    assert_eq!(rs[0].status, Status::Proved, "ctrlT's theorem is unchanged");
    assert_eq!(rs[1].status, Status::NotProved, "the lemma must fail");
    let nn = &rs[2];
    assert_eq!(nn.refinements_used, 0);
    assert_eq!(nn.status, Status::NotProved);
    let f = nn.failure.as_ref().expect("a failure report");
    eprintln!("{}", prover::entry::describe_failure(f));
    assert!(
        matches!(
            &*f.reason,
            FailReason::Counterexample {
                confirmed: Some(true),
                ..
            }
        ),
        "expected a confirmed counterexample: {:?}",
        f.reason
    );
}
