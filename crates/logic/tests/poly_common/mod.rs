//! Random terms, formulas, points and boxes shared by the polynomial and evaluation property
//! tests.
#![allow(dead_code)]

use logic::ast::{CmpOp, Formula, Rational, Term};
use num_bigint::BigInt;
use proptest::prelude::*;
use std::collections::BTreeMap;

pub const VARS: [&str; 3] = ["x", "y", "z"];

pub fn q(n: i64, d: i64) -> Rational {
    Rational::new(BigInt::from(n), BigInt::from(d))
}

/// Small rationals, zero included often (to exercise divisions by zero).
pub fn small_rational() -> impl Strategy<Value = Rational> {
    prop_oneof![
        2 => Just(q(0, 1)),
        4 => (-6i64..=6).prop_map(|n| q(n, 1)),
        3 => (-20i64..=20, 1i64..=8).prop_map(|(n, d)| q(n, d)),
    ]
}

fn leaf() -> impl Strategy<Value = Term> {
    prop_oneof![
        3 => small_rational().prop_map(Term::Number),
        2 => Just(Term::var("x")),
        2 => Just(Term::var("y")),
        1 => Just(Term::var("z")),
        // A constant symbol `a()`; valuations assign it under the name `a`.
        1 => Just(Term::FuncApp("a".into(), vec![])),
    ]
}

/// Random terms over x, y, z, a(); with `divisions` the divisors may be arbitrary terms,
/// otherwise they are non-zero constants.
pub fn term(divisions: bool) -> impl Strategy<Value = Term> {
    leaf().prop_recursive(5, 40, 2, move |inner| {
        let nonzero_const = (1i64..=5, prop::bool::ANY)
            .prop_map(|(n, neg)| Term::Number(q(if neg { -n } else { n }, 3)));
        let divisor = if divisions {
            inner.clone().boxed()
        } else {
            nonzero_const.boxed()
        };
        let exponent = if divisions {
            (-2i64..=3).boxed()
        } else {
            (0i64..=3).boxed()
        };
        prop_oneof![
            inner.clone().prop_map(|a| Term::Neg(Box::new(a))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Term::Add(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Term::Sub(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Term::Mul(Box::new(a), Box::new(b))),
            (inner.clone(), divisor).prop_map(|(a, b)| Term::Div(Box::new(a), Box::new(b))),
            (inner, exponent).prop_map(|(a, n)| {
                let e = if n < 0 {
                    Term::Neg(Box::new(Term::int(-n)))
                } else {
                    Term::int(n)
                };
                Term::Pow(Box::new(a), Box::new(e))
            }),
        ]
    })
}

pub fn cmp_op() -> impl Strategy<Value = CmpOp> {
    prop_oneof![
        Just(CmpOp::Eq),
        Just(CmpOp::Ne),
        Just(CmpOp::Lt),
        Just(CmpOp::Le),
        Just(CmpOp::Gt),
        Just(CmpOp::Ge),
    ]
}

pub fn atom(divisions: bool) -> impl Strategy<Value = Formula> {
    (cmp_op(), term(divisions), term(divisions)).prop_map(|(op, a, b)| Formula::Cmp(op, a, b))
}

pub fn formula(divisions: bool) -> impl Strategy<Value = Formula> {
    atom(divisions).prop_recursive(3, 12, 2, |inner| {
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

/// A point assigning x, y, z and a.
pub fn point() -> impl Strategy<Value = BTreeMap<String, Rational>> {
    prop::collection::vec(small_rational(), 4).prop_map(|v| {
        ["x", "y", "z", "a()"]
            .iter()
            .map(|s| s.to_string())
            .zip(v)
            .collect()
    })
}

/// A box: for each of x, y, z, a an exact rational interval [lo, hi].
pub fn rational_box() -> impl Strategy<Value = BTreeMap<String, (Rational, Rational)>> {
    prop::collection::vec(
        (
            small_rational(),
            prop_oneof![
                Just(q(0, 1)),
                (0i64..=12, 1i64..=4).prop_map(|(n, d)| q(n, d))
            ],
        ),
        4,
    )
    .prop_map(|v| {
        ["x", "y", "z", "a()"]
            .iter()
            .map(|s| s.to_string())
            .zip(v.into_iter().map(|(lo, w)| (lo.clone(), lo + w)))
            .collect()
    })
}

/// Points inside a box: `lo + t*(hi - lo)` for fractions `t` in [0, 1] (the ends included).
pub fn points_in(
    b: &BTreeMap<String, (Rational, Rational)>,
    fractions: &[Vec<Rational>],
) -> Vec<BTreeMap<String, Rational>> {
    fractions
        .iter()
        .map(|ts| {
            b.iter()
                .zip(ts)
                .map(|((k, (lo, hi)), t)| (k.clone(), lo + t * (hi - lo)))
                .collect()
        })
        .collect()
}

pub fn fractions() -> impl Strategy<Value = Vec<Vec<Rational>>> {
    let t = prop_oneof![
        Just(q(0, 1)),
        Just(q(1, 1)),
        (0i64..=16).prop_map(|n| q(n, 16)),
        (0i64..=1000).prop_map(|n| q(n, 1000)),
    ];
    prop::collection::vec(prop::collection::vec(t, 4), 1..6)
}
