//! Cross-check mode: Z3 decides, second solver processes confirm; only a disagreement fails.
#[allow(dead_code)] // `check` is for the model tests
mod common;
use logic::ast::{CmpOp, Formula, Term};
use prover::external::{ProcessOracle, SolverKind};
use prover::kernel::{self, KernelError, Sequent};
use prover::{prove_entry, ProveOptions, Status};
use smt::{ArithOracle, Counterexample, QueryOptions, SmtError, Validity, Z3Oracle};
use std::collections::BTreeMap;

/// An oracle with a fixed answer, standing in for a second solver.
struct Fixed(Validity);
impl ArithOracle for Fixed {
    fn valid(&self, _: &Formula, _: &QueryOptions) -> Result<Validity, SmtError> {
        Ok(self.0.clone())
    }
}

fn squares_nonneg() -> Sequent {
    let x = Term::var("x");
    Sequent::new(
        vec![],
        Formula::Cmp(
            CmpOp::Ge,
            Term::Mul(Box::new(x.clone()), Box::new(x)),
            Term::int(0),
        ),
    )
}

#[test]
fn second_opinions_block_only_by_disagreeing() {
    let z3 = Z3Oracle::new();
    let opts = QueryOptions::default();
    let refuting = Fixed(Validity::Invalid(Counterexample {
        values: BTreeMap::new(),
    }));
    let undecided = Fixed(Validity::Unknown("gave up".into()));
    let g = squares_nonneg();
    assert!(kernel::close_arith(&g, &[("z3", &z3)], &opts, None).is_ok());
    assert!(kernel::close_arith(&g, &[("z3", &z3), ("u", &undecided)], &opts, None).is_ok());
    assert!(matches!(
        kernel::close_arith(
            &g,
            &[("z3", &z3), ("u", &undecided), ("r", &refuting)],
            &opts,
            None
        ),
        Err(KernelError::Disagree(_))
    ));
    // The first oracle decides: a second "valid" cannot make an undecided goal proved.
    let valid = Fixed(Validity::Valid);
    assert!(matches!(
        kernel::close_arith(&g, &[("u", &undecided), ("v", &valid)], &opts, None),
        Err(KernelError::Unknown(_))
    ));
}

fn available(kind: SolverKind) -> Option<ProcessOracle> {
    ProcessOracle::detect_all()
        .into_iter()
        .find(|o| o.kind == kind)
}

/// Each second solver, on its own, proves a valid goal and refutes an invalid one.
#[test]
fn second_solvers_answer_like_z3_on_easy_goals() {
    let g = squares_nonneg().as_formula();
    let x = Term::var("x");
    let bad = Formula::Cmp(
        CmpOp::Gt,
        Term::Mul(Box::new(x.clone()), Box::new(x)),
        Term::int(0),
    );
    for kind in [SolverKind::Cvc5, SolverKind::Z3SmtCore] {
        let Some(o) = available(kind) else {
            eprintln!("SKIP: {kind:?} not on the PATH");
            continue;
        };
        let opts = QueryOptions::default();
        assert_eq!(o.valid(&g, &opts).unwrap(), Validity::Valid, "{kind:?}");
        assert!(
            matches!(o.valid(&bad, &opts).unwrap(), Validity::Invalid(_)),
            "{kind:?}"
        );
    }
}

#[test]
fn refinement_lemma_is_confirmed_by_the_second_solvers() {
    if ProcessOracle::detect_all().is_empty() {
        eprintln!("SKIP: neither cvc5 nor z3 on the PATH");
        return;
    }
    let Some(a) = common::archive() else {
        eprintln!("SKIP: model not found");
        return;
    };
    let e = a
        .entries
        .iter()
        .find(|e| e.name == "ABZ/Refinement Controller")
        .unwrap();
    let r = prove_entry(
        e,
        &ProveOptions {
            cross_check: true,
            ..ProveOptions::default()
        },
    )
    .unwrap();
    let c = r.cross_check.expect("counts in cross-check mode");
    eprintln!("{c:?}");
    assert_eq!(r.status, Status::Proved);
    assert_eq!(c.disagree, 0);
    assert!(c.agree > 0);
    assert_eq!(c.confirmed_by.values().sum::<usize>(), c.agree);
}
