//! The witness-search helpers of the polynomial decision: the inner (sufficient) linear
//! approximation of a polynomial atom on a tile, and the exact snapping of float points onto
//! thin regions. Both are checked against exact evaluation in rationals.

use nnv::poly::formula::Polynomial;
use nnv::poly::relax::{form_range, Forms, RInterval};
use nnv::poly::search::{slp, snap, Nonlinear};
use nnv::spec::{LinearAtom, LinearExpr, Rel, Var};
use nnv::Rational;
use proptest::prelude::*;

fn r(n: i64, d: i64) -> Rational {
    Rational::new(n.into(), d.into())
}

/// `p(x0, x1) = a x0^2 + b x1^2 + c (x0 + x1)^2 + d x0 x1 + e x0 + k` (inputs 0 and 1).
fn poly(a: i64, b: i64, c: i64, d: i64, e: i64, k: i64) -> Polynomial {
    let mut p = Polynomial::default();
    let mut add = |m: Vec<(usize, u32)>, v: Rational| {
        let t = p.terms.entry(m.clone()).or_default();
        *t += v;
        if *t == Rational::from_integer(0.into()) {
            p.terms.remove(&m);
        }
    };
    add(vec![(0, 2)], r(a + c, 1));
    add(vec![(1, 2)], r(b + c, 1));
    add(vec![(0, 1), (1, 1)], r(2 * c + d, 1));
    add(vec![(0, 1)], r(e, 1));
    add(vec![], r(k, 4));
    p
}

proptest! {
    /// Wherever the inner row holds on the tile, the polynomial atom holds (exactly), for
    /// convex, concave and indefinite quadratics and product terms.
    #[test]
    fn the_inner_row_implies_the_atom_on_the_tile(
        (a, b, c, d, e, k) in (-3i64..=3, -3i64..=3, -2i64..=2, -2i64..=2, -3i64..=3, -8i64..=8),
        lo in (-4i64..=0, -4i64..=0),
        w in (1i64..=4, 1i64..=4),
    ) {
        let p = poly(a, b, c, d, e, k);
        let mut forms = Forms::default();
        let dec = forms.decompose(&p, 2);
        let x = vec![
            RInterval::new(r(lo.0, 2), r(lo.0 + w.0, 2)),
            RInterval::new(r(lo.1, 2), r(lo.1 + w.1, 2)),
        ];
        let s: Vec<RInterval> = forms.forms.iter().map(|f| form_range(f, &x)).collect();
        let ranges = nnv::poly::relax::Ranges { x: &x, s: &s };
        let inner = dec.inner(&forms, &ranges, false);
        for i in 0..=6 {
            for j in 0..=6 {
                let pt = [
                    &x[0].lo + x[0].width() * r(i, 6),
                    &x[1].lo + x[1].width() * r(j, 6),
                ];
                if inner.eval(&pt, &[]) {
                    let v = p.eval(&pt);
                    prop_assert!(v <= Rational::from_integer(0.into()), "p = {v} at {pt:?}");
                }
            }
        }
    }
}

fn row(c: &[(usize, Rational)], k: Rational, rel: Rel) -> LinearAtom {
    let mut e = LinearExpr::constant(k);
    for (i, v) in c {
        e.terms.insert(Var::Input(*i), v.clone());
    }
    LinearAtom { expr: e, rel }
}

#[test]
fn snapping_lands_exactly_on_a_thin_region() {
    // x0 - x1 = 1/3 (two rows) inside the unit box: no f64 point satisfies both exactly.
    let rows = vec![
        row(&[(0, r(1, 1)), (1, r(-1, 1))], r(-1, 3), Rel::Le),
        row(&[(0, r(-1, 1)), (1, r(1, 1))], r(1, 3), Rel::Le),
    ];
    let x = vec![RInterval::new(r(0, 1), r(1, 1)); 3];
    let p = [0.5 + 1.0 / 3.0, 0.5, 0.25];
    assert!(!rows.iter().all(|a| {
        let q: Vec<Rational> = p
            .iter()
            .map(|v| Rational::from_float(*v).unwrap())
            .collect();
        a.eval(&q, &[])
    }));
    let s = snap(&rows, &x, &p, 1e-9).expect("a snapped point");
    assert!(rows.iter().all(|a| a.eval(&s, &[])), "{s:?}");
    // The input no row mentions keeps its float value.
    assert_eq!(s[2], r(1, 4));
}

#[test]
fn local_search_walks_into_a_curved_sliver() {
    // 0 < x0^2 + x1^2 - 1 <= 1/10 (an annulus of width ~1/20) with x0, x1 >= 0, started well
    // inside the inner circle.
    let outer = {
        let mut p = Polynomial::default();
        p.terms.insert(vec![(0, 2)], r(1, 1));
        p.terms.insert(vec![(1, 2)], r(1, 1));
        p.terms.insert(vec![], r(-11, 10));
        p
    };
    let inner = outer.negated();
    let mut inner = inner;
    // -(x0^2 + x1^2 - 1) < 0
    inner.terms.insert(vec![], r(1, 1));
    let nl = vec![
        Nonlinear {
            poly: outer.clone(),
        },
        Nonlinear {
            poly: inner.clone(),
        },
    ];
    let lp = nnv::simplex::DenseSimplex;
    let mut found = None;
    let ok = slp(
        &lp,
        &[0.0, 0.0],
        &[2.0, 2.0],
        &[],
        &nl,
        &[0.3, 0.2],
        8,
        &mut |p| {
            let q: Vec<Rational> = p
                .iter()
                .map(|v| Rational::from_float(*v).unwrap())
                .collect();
            let zero = Rational::from_integer(0.into());
            if outer.eval(&q) <= zero && inner.eval(&q) < zero {
                found = Some(q);
                true
            } else {
                false
            }
        },
    );
    assert!(ok, "no point found");
    assert!(found.is_some());
}
