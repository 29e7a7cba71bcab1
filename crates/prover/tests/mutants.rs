//! Mutation tests: weakened versions of the model, built from its text, must NOT be proved, and
//! the counterexample must really violate the goal (re-checked here by exact evaluation).
use prover::{prove_entry, FailReason, ProveOptions, Status};
use std::collections::BTreeMap;

fn model_text() -> Option<String> {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/highway/abz25.kyx"
    ))
    .ok()
}

/// Applies `from -> to` (which must occur in the text) and proves `entry`.
fn mutant(from: &str, to: &str, entry: &str) {
    mutant_n(from, to, entry, 1)
}

/// As [`mutant`], replacing the first `n` occurrences (`usize::MAX`: all).
fn mutant_n(from: &str, to: &str, entry: &str, n: usize) {
    let Some(text) = model_text() else {
        eprintln!("SKIP: model not found");
        return;
    };
    assert!(
        text.contains(from),
        "mutation anchor {from:?} not in the model"
    );
    let mutated = text.replacen(from, to, n);
    let archive = logic::parse_archive("mutant.kyx", &mutated).expect("mutant parses");
    let e = archive
        .entries
        .iter()
        .find(|e| e.name == entry)
        .expect("entry");
    let r = prove_entry(e, &ProveOptions::default()).unwrap();
    eprintln!("{entry}: {:?} ({:.2}s)", r.status, r.time_s);
    assert_eq!(r.status, Status::NotProved, "the mutant must not be proved");
    let f = r.failure.expect("a failure report");
    eprintln!("{}", prover::entry::describe_failure(&f));
    let FailReason::Counterexample { values, confirmed } = &*f.reason else {
        panic!("no counterexample: {:?}", f.reason)
    };
    assert_eq!(*confirmed, Some(true));
    // Independent re-check: the failing goal evaluates to false at the counterexample (Kleene
    // logic: atoms dividing by zero are unknown, and the goal must be false regardless).
    let mut env: BTreeMap<String, logic::Rational> = BTreeMap::new();
    for (k, v) in values {
        if let smt::ModelValue::Rational(q) = v {
            env.insert(k.clone(), q.clone());
        }
    }
    for n in logic::symbols::arith_keys(&f.goal.as_formula()) {
        env.entry(n)
            .or_insert_with(|| logic::Rational::from_integer(0.into()));
    }
    let mut atoms_false_or_true = 0;
    let verdict = kleene(&f.goal.as_formula(), &env, &mut atoms_false_or_true);
    assert_eq!(
        verdict,
        Some(false),
        "the counterexample does not violate the goal"
    );
}

fn kleene(
    f: &logic::Formula,
    env: &BTreeMap<String, logic::Rational>,
    n: &mut usize,
) -> Option<bool> {
    use logic::Formula as F;
    match f {
        F::True => Some(true),
        F::False => Some(false),
        F::Cmp(..) => {
            *n += 1;
            logic::eval::eval_formula_exact(f, env).ok()
        }
        F::Not(a) => kleene(a, env, n).map(|b| !b),
        F::And(a, b) => match (kleene(a, env, n), kleene(b, env, n)) {
            (Some(false), _) | (_, Some(false)) => Some(false),
            (Some(true), Some(true)) => Some(true),
            _ => None,
        },
        F::Or(a, b) => match (kleene(a, env, n), kleene(b, env, n)) {
            (Some(true), _) | (_, Some(true)) => Some(true),
            (Some(false), Some(false)) => Some(false),
            _ => None,
        },
        F::Imply(a, b) => kleene(&F::Or(Box::new(F::Not(a.clone())), b.clone()), env, n),
        _ => None,
    }
}

fn too_optimistic_braking_bound() {
    // The hard-brake case assumes the ego car always brakes with Bmax.
    mutant(
        "(-Bmax <= af & af <= -Bmin & dist(xf, vf, Bmin) + L < dist(xl, vl, Bmax))",
        "(-Bmax <= af & af <= -Bmin & dist(xf, vf, Bmax) + L < dist(xl, vl, Bmax))",
        "ABZ/safeBackT invariant",
    );
}

fn missing_case_in_safe_back() {
    // Drop the hard-brake case: the fallback brake is then no longer justified.
    mutant(
        "( (-Bmax <= af & af <= -Bmin & dist(xf, vf, Bmin) + L < dist(xl, vl, Bmax))\n    | (-Bmin",
        "( (-Bmin",
        "ABZ/NN controller step",
    );
}

fn invariant_without_time_shift() {
    mutant(
        "safeBackT(xf, vf, af, xl, vl, t0 + T - t);",
        "safeBackT(xf, vf, af, xl, vl, T);",
        "ABZ/safeBackT invariant",
    );
}

fn controller_test_removed() {
    // The NN's fallback no longer checks that the chosen acceleration brakes (in every copy of
    // NNctrl in the archive).
    mutant_n(
        "?(xf <= xl & -Bmax <= af & af <= -Bmin);",
        "?(xf <= xl);",
        "ABZ/NN controller step",
        usize::MAX,
    );
}

/// One test, mutants in sequence (solver timeouts are wall-clock; see tests/model.rs).
#[test]
fn weakened_models_are_not_proved() {
    too_optimistic_braking_bound();
    missing_case_in_safe_back();
    invariant_without_time_shift();
    controller_test_removed();
}
