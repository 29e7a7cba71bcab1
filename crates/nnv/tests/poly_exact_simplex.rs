//! The exact simplex of `nnv::poly::exact_simplex` against brute-force vertex enumeration in
//! rationals on random small systems (many of them thin: pairs of opposite rows that pin a
//! hyperplane, strictly or not). The reference: a bounded polytope `P` (box and rows as `<=`)
//! is non-empty iff it has a vertex; the strict rows hold somewhere on `P` iff they hold at the
//! centroid of its vertices (a relative-interior point, which avoids every proper face).

use nnv::poly::exact_simplex::{feasible, feasible_seeded, Exact};
use nnv::poly::relax::RInterval;
use nnv::spec::{LinearAtom, LinearExpr, Rel, Var};
use nnv::Rational;
use num_traits::{Signed, Zero};
use proptest::prelude::*;
use std::collections::BTreeMap;

fn q(v: i64) -> Rational {
    Rational::from_integer(v.into())
}

fn atom(coefs: &[i64], constant: i64, strict: bool) -> LinearAtom {
    let mut terms = BTreeMap::new();
    for (j, &c) in coefs.iter().enumerate() {
        if c != 0 {
            terms.insert(Var::Input(j), q(c));
        }
    }
    LinearAtom {
        expr: LinearExpr {
            terms,
            constant: q(constant),
        },
        rel: if strict { Rel::Lt } else { Rel::Le },
    }
}

fn value(a: &LinearAtom, x: &[Rational]) -> Rational {
    let mut v = a.expr.constant.clone();
    for (var, c) in &a.expr.terms {
        let Var::Input(j) = var else {
            panic!("output in test row")
        };
        v += c * &x[*j];
    }
    v
}

fn holds(a: &LinearAtom, x: &[Rational], closed: bool) -> bool {
    let v = value(a, x);
    if closed || a.rel == Rel::Le {
        !v.is_positive()
    } else {
        v.is_negative()
    }
}

fn in_box(bx: &[RInterval], x: &[Rational]) -> bool {
    x.iter().zip(bx).all(|(v, r)| *v >= r.lo && *v <= r.hi)
}

/// Solves the square system `m x = r` exactly; `None` when singular.
fn solve(mut m: Vec<Vec<Rational>>, mut r: Vec<Rational>) -> Option<Vec<Rational>> {
    let n = r.len();
    for c in 0..n {
        let p = (c..n).find(|&i| !m[i][c].is_zero())?;
        m.swap(c, p);
        r.swap(c, p);
        for i in 0..n {
            if i != c && !m[i][c].is_zero() {
                let f = &m[i][c] / &m[c][c];
                let pivot_row = m[c].clone();
                for (mij, pj) in m[i].iter_mut().zip(&pivot_row) {
                    *mij -= &f * pj;
                }
                let d = &f * &r[c];
                r[i] -= d;
            }
        }
    }
    Some((0..n).map(|i| &r[i] / &m[i][i]).collect())
}

/// Vertices of `{x in box : rows (closed)}`: every choice of `dim` tight constraints among the
/// rows and the box faces, solved exactly and kept when feasible.
fn vertices(bx: &[RInterval], rows: &[LinearAtom]) -> Vec<Vec<Rational>> {
    let dim = bx.len();
    let mut planes: Vec<(Vec<Rational>, Rational)> = Vec::new();
    for a in rows {
        let mut v = vec![Rational::zero(); dim];
        for (var, c) in &a.expr.terms {
            if let Var::Input(j) = var {
                v[*j] = c.clone();
            }
        }
        planes.push((v, -a.expr.constant.clone()));
    }
    for (j, r) in bx.iter().enumerate() {
        let mut e = vec![Rational::zero(); dim];
        e[j] = q(1);
        planes.push((e.clone(), r.lo.clone()));
        planes.push((e, r.hi.clone()));
    }
    let mut out = Vec::new();
    let mut pick = vec![0usize; dim];
    fn rec(
        k: usize,
        start: usize,
        pick: &mut Vec<usize>,
        planes: &[(Vec<Rational>, Rational)],
        bx: &[RInterval],
        rows: &[LinearAtom],
        out: &mut Vec<Vec<Rational>>,
    ) {
        if k == pick.len() {
            let m = pick.iter().map(|&i| planes[i].0.clone()).collect();
            let r = pick.iter().map(|&i| planes[i].1.clone()).collect();
            if let Some(x) = solve(m, r) {
                if in_box(bx, &x) && rows.iter().all(|a| holds(a, &x, true)) {
                    out.push(x);
                }
            }
            return;
        }
        for i in start..planes.len() {
            pick[k] = i;
            rec(k + 1, i + 1, pick, planes, bx, rows, out);
        }
    }
    rec(0, 0, &mut pick, &planes, bx, rows, &mut out);
    out
}

/// Reference answer: is the system (strict rows strict) feasible?
fn brute_force_feasible(bx: &[RInterval], rows: &[LinearAtom]) -> bool {
    let vs = vertices(bx, rows);
    if vs.is_empty() {
        return false;
    }
    let mut c = vec![Rational::zero(); bx.len()];
    for v in &vs {
        for (cj, vj) in c.iter_mut().zip(v) {
            *cj += vj;
        }
    }
    let k = q(vs.len() as i64);
    let c: Vec<Rational> = c.into_iter().map(|v| v / &k).collect();
    rows.iter().all(|a| holds(a, &c, false))
}

fn check(bx: &[RInterval], rows: &[LinearAtom]) -> Result<(), TestCaseError> {
    check_seeded(bx, rows, &[])
}

/// [`check`] with the constraint generation seeded by the rows `seed` (any seed gives the
/// same, correct answer).
fn check_seeded(
    bx: &[RInterval],
    rows: &[LinearAtom],
    seed: &[usize],
) -> Result<(), TestCaseError> {
    let expected = brute_force_feasible(bx, rows);
    let got = if seed.is_empty() {
        feasible(bx, rows)
    } else {
        feasible_seeded(bx, rows, seed)
    };
    match got {
        Exact::Empty => prop_assert!(!expected, "simplex says empty, a point exists"),
        Exact::Point(p) => {
            prop_assert!(expected, "simplex found a point, reference says empty");
            prop_assert!(in_box(bx, &p), "point outside the box");
            for a in rows {
                prop_assert!(holds(a, &p, false), "point violates a row exactly");
            }
        }
        Exact::Unknown => prop_assert!(false, "simplex gave up on a tiny system"),
    }
    Ok(())
}

/// A box over 3 inputs: input 1 is fixed (lo == hi), the others free.
fn boxed(his: &[i64; 3], fixed: i64) -> Vec<RInterval> {
    vec![
        RInterval {
            lo: q(0),
            hi: q(his[0]),
        },
        RInterval {
            lo: q(fixed),
            hi: q(fixed),
        },
        RInterval {
            lo: q(-his[2]),
            hi: q(his[2]),
        },
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn agrees_with_vertex_enumeration(
        his in prop::array::uniform3(1i64..4),
        fixed in -2i64..3,
        rows in prop::collection::vec((prop::array::uniform3(-3i64..4), -6i64..7, any::<bool>()), 0..6),
        thin in prop::collection::vec((prop::array::uniform3(-3i64..4), -4i64..5, any::<bool>(), any::<bool>()), 0..3),
    ) {
        let bx = boxed(&his, fixed);
        let mut all: Vec<LinearAtom> = rows.iter().map(|(c, k, s)| atom(c, *k, *s)).collect();
        // Opposite pairs `e <= 0`, `-e <= 0` (or strict): a hyperplane, or exactly nothing.
        for (c, k, s1, s2) in &thin {
            let neg: Vec<i64> = c.iter().map(|v| -v).collect();
            all.push(atom(c, *k, *s1));
            all.push(atom(&neg, -*k, *s2));
        }
        check(&bx, &all)?;
    }

    #[test]
    fn seeded_agrees_with_vertex_enumeration(
        his in prop::array::uniform3(1i64..4),
        fixed in -2i64..3,
        rows in prop::collection::vec((prop::array::uniform3(-3i64..4), -6i64..7, any::<bool>()), 1..7),
        seed in prop::collection::vec(0usize..10, 1..5),
    ) {
        let bx = boxed(&his, fixed);
        let all: Vec<LinearAtom> = rows.iter().map(|(c, k, s)| atom(c, *k, *s)).collect();
        // Indices past the rows are ignored, as are duplicates.
        check_seeded(&bx, &all, &seed)?;
    }
}

#[test]
fn thin_empty_polytope_is_refuted() {
    // x0 - x2 <= 1/1000 and x0 - x2 >= 1/1000 + 10^-30: a slab of negative width.
    let bx = boxed(&[1, 0, 1], 0);
    let big = Rational::new(1.into(), num_bigint::BigInt::from(10).pow(30));
    let mut lo = atom(&[1, 0, -1], 0, false);
    lo.expr.constant = -Rational::new(1.into(), 1000.into());
    let mut hi = atom(&[-1, 0, 1], 0, false);
    hi.expr.constant = Rational::new(1.into(), 1000.into()) + big;
    let rows = vec![lo.clone(), hi];
    assert_eq!(feasible(&bx, &rows), Exact::Empty);
    // Touching strictly: `x0 - x2 < 1/1000` and `x0 - x2 >= 1/1000` is empty too.
    let mut strict = lo;
    strict.rel = Rel::Lt;
    let mut ge = atom(&[-1, 0, 1], 0, false);
    ge.expr.constant = Rational::new(1.into(), 1000.into());
    assert_eq!(feasible(&bx, &[strict, ge]), Exact::Empty);
}

#[test]
fn thin_feasible_polytope_yields_an_exact_point() {
    // The hyperplane x0 - x2 = 1/1000 (width 0) and x0 + x2 < 1/3, with x1 fixed at 2.
    let bx = boxed(&[1, 0, 1], 2);
    let mut lo = atom(&[1, 0, -1], 0, false);
    lo.expr.constant = -Rational::new(1.into(), 1000.into());
    let mut hi = atom(&[-1, 0, 1], 0, false);
    hi.expr.constant = Rational::new(1.into(), 1000.into());
    let mut sum = atom(&[1, 3, 1], 0, true);
    sum.expr.constant = -q(6) - Rational::new(1.into(), 3.into());
    let rows = vec![lo, hi, sum];
    let Exact::Point(p) = feasible(&bx, &rows) else {
        panic!("a point exists: x0 = 1/1000, x2 = 0");
    };
    assert_eq!(p[1], q(2), "fixed input kept");
    assert!(in_box(&bx, &p));
    for a in &rows {
        assert!(holds(a, &p, false), "row violated at {p:?}");
    }
}
