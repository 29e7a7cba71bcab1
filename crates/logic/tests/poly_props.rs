//! Property tests of the polynomial normal form: evaluation agrees with direct exact term
//! evaluation, the algebraic laws hold, and clearing denominators preserves the meaning of atoms.

mod poly_common;

use logic::ast::{Formula, Rational, Term};
use logic::eval::{eval_formula_exact, eval_term_exact, EvalError};
use logic::poly::{clear_atom, normalize_formula, Poly, PolyError, RatFn, Symbol};
use num_traits::Zero;
use poly_common::*;
use proptest::prelude::*;
use std::collections::BTreeMap;

fn eval_poly(p: &Poly, pt: &BTreeMap<String, Rational>) -> Rational {
    p.eval(|s: &Symbol| pt.get(&s.key()).cloned())
        .expect("all symbols are assigned")
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 400,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn normal_form_evaluates_like_the_term(t in term(false), pt in point()) {
        let p = Poly::from_term(&t).expect("division-free terms have a normal form");
        let direct = eval_term_exact(&t, &pt).expect("polynomial terms are total");
        prop_assert_eq!(eval_poly(&p, &pt), direct);
    }

    #[test]
    fn to_term_round_trips(t in term(false)) {
        let p = Poly::from_term(&t).unwrap();
        let back = Poly::from_term(&p.to_term()).unwrap();
        prop_assert_eq!(back, p);
    }

    #[test]
    fn ring_laws(a in term(false), b in term(false), c in term(false), n in 0u32..4, m in 0u32..4) {
        let (a, b, c) = (
            Poly::from_term(&a).unwrap(),
            Poly::from_term(&b).unwrap(),
            Poly::from_term(&c).unwrap(),
        );
        prop_assert_eq!(&(&a + &b) * &c, &(&a * &c) + &(&b * &c));
        prop_assert_eq!(&a * &b, &b * &a);
        prop_assert_eq!(&(&a + &b) + &c, &a + &(&b + &c));
        prop_assert_eq!(&(&a * &b) * &c, &a * &(&b * &c));
        prop_assert_eq!(&(&a + &b) - &b, a.clone());
        prop_assert!((&a - &a).is_zero());
        prop_assert_eq!(a.pow(n + m), &a.pow(n) * &a.pow(m));
        prop_assert_eq!(&a * &Poly::one(), a.clone());
        if !a.is_zero() && !b.is_zero() {
            prop_assert_eq!((&a * &b).degree(), a.degree() + b.degree());
        }
    }

    #[test]
    fn affine_form_agrees_when_degree_at_most_one(t in term(false), pt in point()) {
        let p = Poly::from_term(&t).unwrap();
        match p.as_affine() {
            Some(aff) => {
                prop_assert!(p.degree() <= 1);
                let mut v = aff.constant.clone();
                for (s, c) in &aff.coefficients {
                    v += c * &pt[&s.key()];
                }
                prop_assert_eq!(v, eval_poly(&p, &pt));
            }
            None => prop_assert!(p.degree() >= 2),
        }
    }

    /// Where the term is defined, `num/den` is its value and all divisor conditions hold;
    /// where it is not, some divisor condition vanishes.
    #[test]
    fn rational_function_form_is_faithful(t in term(true), pt in point()) {
        let r = match RatFn::from_term(&t) {
            Ok(r) => r,
            Err(PolyError::DivisionByZero(_)) => {
                // A constant zero divisor: undefined everywhere.
                prop_assert!(eval_term_exact(&t, &pt).is_err());
                return Ok(());
            }
            Err(e) => return Err(TestCaseError::fail(format!("unexpected {e}"))),
        };
        let conditions_hold = r.nonzero.iter().all(|c| !eval_poly(c, &pt).is_zero());
        match eval_term_exact(&t, &pt) {
            Ok(v) => {
                prop_assert!(conditions_hold);
                let den = eval_poly(&r.den, &pt);
                prop_assert!(!den.is_zero());
                prop_assert_eq!(eval_poly(&r.num, &pt) / den, v);
            }
            Err(EvalError::DivisionByZero(_)) => prop_assert!(!conditions_hold),
            Err(e) => return Err(TestCaseError::fail(format!("unexpected {e}"))),
        }
    }

    /// The cleared atom has the atom's truth value where the atom is defined, and is false
    /// where a divisor vanishes. Its terms are polynomials (no division left).
    #[test]
    fn clearing_denominators_is_sound(op in cmp_op(), a in term(true), b in term(true), pt in point()) {
        let cleared = match clear_atom(op, &a, &b) {
            Ok(f) => f,
            Err(PolyError::DivisionByZero(_)) => return Ok(()),
            Err(e) => return Err(TestCaseError::fail(format!("unexpected {e}"))),
        };
        prop_assert!(division_free(&cleared), "division left in {:?}", cleared);
        let original = Formula::Cmp(op, a, b);
        let cleared_value = eval_formula_exact(&cleared, &pt).expect("cleared atoms are total");
        match eval_formula_exact(&original, &pt) {
            Ok(v) => prop_assert_eq!(cleared_value, v),
            Err(EvalError::DivisionByZero(_)) => prop_assert!(!cleared_value),
            Err(e) => return Err(TestCaseError::fail(format!("unexpected {e}"))),
        }
    }

    #[test]
    fn normalised_formulas_agree_where_defined(f in formula(false), pt in point()) {
        let n = normalize_formula(&f).unwrap();
        prop_assert_eq!(eval_formula_exact(&n, &pt).unwrap(), eval_formula_exact(&f, &pt).unwrap());
    }
}

fn division_free(f: &Formula) -> bool {
    fn term_ok(t: &Term) -> bool {
        match t {
            // `rational_term` writes non-decimal constants as `p/q` of two literals.
            Term::Div(a, b) => matches!(**a, Term::Number(_)) && matches!(**b, Term::Number(_)),
            Term::Neg(a) => term_ok(a),
            Term::Add(a, b) | Term::Sub(a, b) | Term::Mul(a, b) | Term::Pow(a, b) => {
                term_ok(a) && term_ok(b)
            }
            _ => true,
        }
    }
    match f {
        Formula::Cmp(_, a, b) => term_ok(a) && term_ok(b),
        Formula::Not(a) => division_free(a),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            division_free(a) && division_free(b)
        }
        _ => true,
    }
}

#[test]
fn sign_split_for_a_non_constant_denominator() {
    // 1/x < 2  becomes  x > 0 & 1 - 2x < 0  |  x < 0 & 1 - 2x > 0.
    let t = Term::Div(Box::new(Term::int(1)), Box::new(Term::var("x")));
    let f = clear_atom(logic::CmpOp::Lt, &t, &Term::int(2)).unwrap();
    let Formula::Or(pos, neg) = &f else {
        panic!("expected a case split, got {f:?}")
    };
    assert!(matches!(**pos, Formula::And(..)));
    assert!(matches!(**neg, Formula::And(..)));
    let at = |x: i64| BTreeMap::from([("x".to_string(), q(x, 1))]);
    assert!(!eval_formula_exact(&f, &at(0)).unwrap());
    assert!(eval_formula_exact(&f, &at(-1)).unwrap());
    assert!(eval_formula_exact(&f, &at(1)).unwrap());
    assert!(!eval_formula_exact(&f, &BTreeMap::from([("x".to_string(), q(1, 4))])).unwrap());
}

#[test]
fn non_constant_divisor_is_named() {
    let div = Term::Add(Box::new(Term::var("x")), Box::new(Term::int(1)));
    let t = Term::Div(Box::new(Term::var("y")), Box::new(div.clone()));
    let err = Poly::from_term(&t).unwrap_err();
    assert_eq!(
        err,
        PolyError::NonConstantDivisor {
            divisor: Box::new(div),
            term: Box::new(t)
        }
    );
    assert!(err.to_string().contains("x + 1"), "{err}");
}
