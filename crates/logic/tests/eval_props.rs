//! Property tests of interval evaluation against exact evaluation: the exact value at any point
//! of a box lies in the interval, and a formula reported True/False on a box has that value at
//! every point of the box where it is defined.

mod poly_common;

use logic::ast::{CmpOp, Formula, Rational, Term};
use logic::eval::{
    eval_formula_exact, eval_formula_f64, eval_formula_interval, eval_term_exact, eval_term_f64,
    eval_term_interval, EvalError, Tri,
};
use logic::interval::Interval;
use num_traits::ToPrimitive;
use poly_common::*;
use proptest::prelude::*;
use std::collections::BTreeMap;

fn interval_box(b: &BTreeMap<String, (Rational, Rational)>) -> BTreeMap<String, Interval> {
    b.iter()
        .map(|(k, (lo, hi))| (k.clone(), Interval::from_rational_bounds(lo, hi).unwrap()))
        .collect()
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 600,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn exact_values_lie_in_the_interval(t in term(true), b in rational_box(), ts in fractions()) {
        let ib = interval_box(&b);
        let enclosure = eval_term_interval(&t, &ib);
        for pt in points_in(&b, &ts) {
            match (eval_term_exact(&t, &pt), &enclosure) {
                (Ok(v), Ok(i)) => prop_assert!(i.contains(&v), "{} not in {} for {:?}", v, i, t),
                // [0, 0] divisor: undefined at every point, so also here.
                (Ok(v), Err(e)) => {
                    return Err(TestCaseError::fail(format!("exact {v} but interval error {e}")))
                }
                (Err(_), _) => {}
            }
        }
    }

    #[test]
    fn decided_formulas_agree_with_exact_points(f in formula(true), b in rational_box(), ts in fractions()) {
        let ib = interval_box(&b);
        let Ok(verdict) = eval_formula_interval(&f, &ib) else { return Ok(()) };
        for pt in points_in(&b, &ts) {
            match eval_formula_exact(&f, &pt) {
                Ok(v) => match verdict {
                    Tri::True => prop_assert!(v, "interval says True, false at {:?}", pt),
                    Tri::False => prop_assert!(!v, "interval says False, true at {:?}", pt),
                    Tri::Unknown => {}
                },
                Err(EvalError::DivisionByZero(_)) => {}
                Err(e) => return Err(TestCaseError::fail(format!("unexpected {e}"))),
            }
        }
    }

    /// On a point box the interval answer is never wrong, and it is decided unless the point
    /// is not representable or the comparison is an equality of inexact values.
    #[test]
    fn point_boxes(f in formula(false), pt in point()) {
        let ib: BTreeMap<String, Interval> =
            pt.iter().map(|(k, v)| (k.clone(), Interval::from_rational(v))).collect();
        let exact = eval_formula_exact(&f, &pt).unwrap();
        match eval_formula_interval(&f, &ib).unwrap() {
            Tri::True => prop_assert!(exact),
            Tri::False => prop_assert!(!exact),
            Tri::Unknown => {}
        }
    }

    /// `t^(1/2)` in intervals encloses the square root (checked at perfect squares).
    #[test]
    fn square_root_encloses(n in 0i64..2000, d in 1i64..200, w in 0i64..50) {
        let root = q(n, d);
        let x = &root * &root;
        let half = Term::Div(Box::new(Term::int(1)), Box::new(Term::int(2)));
        let t = Term::Pow(Box::new(Term::var("x")), Box::new(half));
        let lo = &x - q(w, 7);
        let b = BTreeMap::from([("x".to_string(), Interval::from_rational_bounds(&lo, &x).unwrap())]);
        let i = eval_term_interval(&t, &b).unwrap();
        prop_assert!(i.contains(&root), "{} not in {}", root, i);
    }

    /// f64 evaluation is approximate, but on small division-free terms it is close.
    #[test]
    fn f64_is_close_to_exact(t in term(false), pt in point()) {
        let exact = eval_term_exact(&t, &pt).unwrap().to_f64().unwrap();
        let fpt: BTreeMap<String, f64> = pt.iter().map(|(k, v)| (k.clone(), v.to_f64().unwrap())).collect();
        let approx = eval_term_f64(&t, &fpt).unwrap();
        prop_assert!((approx - exact).abs() <= 1e-6 * (1.0 + exact.abs()), "{} vs {}", approx, exact);
    }
}

#[test]
fn three_modes_on_a_simple_formula() {
    // x^2 - 2 < 0 at x = 1.4 (true), 1.5 (false); sqrt(2) is irrational so intervals decide.
    let f = Formula::Cmp(
        CmpOp::Lt,
        Term::Sub(
            Box::new(Term::Pow(Box::new(Term::var("x")), Box::new(Term::int(2)))),
            Box::new(Term::int(2)),
        ),
        Term::int(0),
    );
    for (x, expected) in [(q(14, 10), true), (q(15, 10), false)] {
        let pt = BTreeMap::from([("x".to_string(), x.clone())]);
        assert_eq!(eval_formula_exact(&f, &pt).unwrap(), expected);
        let fpt = BTreeMap::from([("x".to_string(), x.to_f64().unwrap())]);
        assert_eq!(eval_formula_f64(&f, &fpt).unwrap(), expected);
        let ipt = BTreeMap::from([("x".to_string(), Interval::from_rational(&x))]);
        assert_eq!(
            eval_formula_interval(&f, &ipt).unwrap(),
            Tri::from_bool(expected)
        );
    }
    // On the box [1, 2] the answer depends on the point.
    let b = BTreeMap::from([("x".to_string(), Interval::new(1.0, 2.0).unwrap())]);
    assert_eq!(eval_formula_interval(&f, &b).unwrap(), Tri::Unknown);
}

#[test]
fn equality_of_decimals_is_not_claimed_from_rounded_bounds() {
    // 0.1 + 0.2 = 0.3 holds exactly; in intervals it is Unknown, never False.
    let sum = Term::Add(
        Box::new(Term::Number(q(1, 10))),
        Box::new(Term::Number(q(2, 10))),
    );
    let f = Formula::Cmp(CmpOp::Eq, sum, Term::Number(q(3, 10)));
    let none: BTreeMap<String, Interval> = BTreeMap::new();
    assert_ne!(eval_formula_interval(&f, &none).unwrap(), Tri::False);
    let none_q: BTreeMap<String, Rational> = BTreeMap::new();
    assert!(eval_formula_exact(&f, &none_q).unwrap());
}

#[test]
fn division_by_a_straddling_interval_is_unknown() {
    let f = Formula::Cmp(
        CmpOp::Gt,
        Term::Div(Box::new(Term::int(1)), Box::new(Term::var("x"))),
        Term::int(0),
    );
    let b = BTreeMap::from([("x".to_string(), Interval::new(-1.0, 1.0).unwrap())]);
    assert_eq!(eval_formula_interval(&f, &b).unwrap(), Tri::Unknown);
    let z = BTreeMap::from([("x".to_string(), Interval::point(0.0).unwrap())]);
    assert!(matches!(
        eval_formula_interval(&f, &z),
        Err(EvalError::DivisionByZero(_))
    ));
}

proptest! {
    /// Rational-to-interval conversion is tight and sound for arbitrary fractions (the fast
    /// path for small numerators/denominators and the exact search for large ones).
    #[test]
    fn rational_enclosures_are_tight(n in any::<i64>(), d in 1i64..=i64::MAX, scale in 0u32..3) {
        let big = num_bigint::BigInt::from(10).pow(scale * 20);
        let r = Rational::new(num_bigint::BigInt::from(n) * &big, num_bigint::BigInt::from(d));
        let i = Interval::from_rational(&r);
        prop_assert!(i.contains(&r));
        if !i.is_point() && i.lo().is_finite() && i.hi().is_finite() {
            prop_assert_eq!(i.hi(), i.lo().next_up());
        }
    }
}
