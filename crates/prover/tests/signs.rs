//! The kernel's oracle-free rule for Boolean-linear abstractions (`close_by_signs`), checked
//! against Z3: on sign formulas both must agree exactly, and on polynomial sequents every
//! sequent the rule closes must be valid according to Z3.
use logic::ast::{CmpOp, Formula, Term};
use proptest::prelude::*;
use prover::kernel::{self, Sequent, SignVerdict};
use smt::{ArithOracle, QueryOptions, Validity, Z3Oracle};

fn f(s: &str) -> Formula {
    logic::parse_formula(s).unwrap()
}

fn op() -> impl Strategy<Value = CmpOp> {
    prop_oneof![
        Just(CmpOp::Eq),
        Just(CmpOp::Ne),
        Just(CmpOp::Lt),
        Just(CmpOp::Le),
        Just(CmpOp::Gt),
        Just(CmpOp::Ge),
    ]
}

/// Formulas over the atoms `t ~ 0` for the given terms.
fn formula(terms: Vec<Term>) -> impl Strategy<Value = Formula> {
    let atom = (0..terms.len(), op())
        .prop_map(move |(i, o)| Formula::Cmp(o, terms[i].clone(), Term::int(0)));
    atom.prop_recursive(3, 12, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| Formula::Not(Box::new(a))),
            (inner.clone(), inner.clone())
                .prop_map(|(a, b)| Formula::And(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Formula::Or(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone())
                .prop_map(|(a, b)| Formula::Imply(Box::new(a), Box::new(b))),
            (inner.clone(), inner).prop_map(|(a, b)| Formula::Equiv(Box::new(a), Box::new(b))),
        ]
    })
}

fn sequent(terms: Vec<Term>) -> impl Strategy<Value = Sequent> {
    (
        prop::collection::vec(formula(terms.clone()), 0..4),
        formula(terms),
    )
        .prop_map(|(ante, succ)| Sequent::new(ante, succ))
}

fn z3_valid(s: &Sequent) -> Validity {
    Z3Oracle::new()
        .valid(&s.as_formula(), &QueryOptions::default())
        .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Sign formulas: the search decides them, exactly as Z3 does.
    #[test]
    fn sign_formulas_agree_with_z3(s in sequent(vec![Term::var("a"), Term::var("b"), Term::var("c")])) {
        let ours = kernel::abstraction_verdict(&s);
        let z3 = z3_valid(&s);
        match z3 {
            Validity::Valid => prop_assert_eq!(ours, SignVerdict::Valid),
            Validity::Invalid(_) => prop_assert_eq!(ours, SignVerdict::Invalid),
            Validity::Unknown(r) => panic!("z3 undecided on a sign formula: {r}"),
        }
        prop_assert_eq!(kernel::close_by_signs(&s).is_ok(), ours == SignVerdict::Valid);
    }

    /// Polynomial atoms (some sharing a canonical form up to scaling): whatever the rule closes
    /// is valid.
    #[test]
    fn closed_polynomial_sequents_are_valid(s in sequent(vec![
        f("x*y - 1 > 0").atom_lhs(),
        f("2*x*y - 2 > 0").atom_lhs(),
        f("x + y > 0").atom_lhs(),
        f("-x - y > 0").atom_lhs(),
        f("x^2 > 0").atom_lhs(),
    ])) {
        if kernel::close_by_signs(&s).is_ok() {
            prop_assert_eq!(z3_valid(&s), Validity::Valid);
        }
    }
}

trait AtomLhs {
    fn atom_lhs(&self) -> Term;
}
impl AtomLhs for Formula {
    fn atom_lhs(&self) -> Term {
        match self {
            Formula::Cmp(_, l, _) => l.clone(),
            _ => panic!("not an atom"),
        }
    }
}

#[test]
fn scaled_forms_share_a_sign_and_arithmetic_is_not_guessed() {
    // The same polynomial up to a positive factor and a sign flip: decided by signs.
    let same = Sequent::new(vec![f("2*x > 2*y")], f("y - x < 0"));
    assert!(kernel::close_by_signs(&same).is_ok());
    // Needs arithmetic (x+1 is another polynomial than x): refused, though valid.
    let arith = Sequent::new(vec![f("x > 0")], f("x + 1 > 0"));
    assert!(kernel::close_by_signs(&arith).is_err());
    // Not valid at all.
    let wrong = Sequent::new(vec![f("x >= 0")], f("x > 0"));
    assert_eq!(kernel::abstraction_verdict(&wrong), SignVerdict::Invalid);
    assert!(kernel::close_by_signs(&wrong).is_err());
    // Modalities are not arithmetic.
    let modal = Sequent::new(vec![], f("[x := 1;]x > 0"));
    assert!(kernel::close_by_signs(&modal).is_err());
}
