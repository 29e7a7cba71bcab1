//! LP answers about exact rational rows, made sound by exact dual checks.
//!
//! The LPs are solved in `f64` (fast), but nothing the float solver says is trusted for a
//! pruning or a bound: the solver's row multipliers `y >= 0` are turned into exact rationals
//! (every `f64` is one) and combined with the *exact* rows `a_i · x + k_i <= 0` (or `< 0`).
//! For every `x` of the box satisfying the rows,
//!
//! `c · x = (c + Σ y_i a_i) · x - Σ y_i a_i · x >= min_box (c + Σ y_i a_i) · x + Σ y_i k_i`,
//!
//! whatever `y >= 0` is (weak duality). So [`lower_bound`] is a valid bound for any multipliers
//! (good ones make it tight), and with `c = 0` a positive right-hand side proves the rows
//! infeasible (Farkas). A multiplier vector that is not good enough only loses precision: the
//! caller keeps the branch / the wider range.

use super::relax::RInterval;
use crate::lp::{Lp, LpOutcome, LpSolver, Row};
use crate::spec::{round_down, round_up, LinearAtom, Rel, Var};
use crate::Rational;
use num_traits::{Signed, ToPrimitive, Zero};

/// The rows as `f64` LP rows over `n` inputs (rows that mention outputs are left out; the
/// index map says which exact row each LP row came from). `margin` widens each row by a
/// relative amount (0 for the certificate LPs: the check is exact anyway).
pub fn float_rows(rows: &[LinearAtom], n: usize, margin: f64) -> (Vec<Row>, Vec<usize>) {
    let mut out = Vec::new();
    let mut index = Vec::new();
    for (i, a) in rows.iter().enumerate() {
        if a.expr.mentions_outputs() {
            continue;
        }
        let r = a.to_f64_row(n, 0);
        let scale: f64 = 1.0 + r.rhs.abs() + r.a_x.iter().map(|v| v.abs()).sum::<f64>();
        out.push(Row {
            b: r.rhs + margin * scale,
            a: r.a_x,
        });
        index.push(i);
    }
    (out, index)
}

/// Float box of exact intervals, rounded outward.
pub fn float_box(x: &[RInterval]) -> (Vec<f64>, Vec<f64>) {
    (
        x.iter().map(|r| round_down(&r.lo)).collect(),
        x.iter().map(|r| round_up(&r.hi)).collect(),
    )
}

/// `min over the box of c · x + Σ y_i k_i` with `c = objective + Σ y_i a_i` (exact), and
/// whether a strict row has a positive multiplier. `objective` is over the inputs.
fn dual_bound(
    x: &[RInterval],
    rows: &[LinearAtom],
    index: &[usize],
    objective: &[Rational],
    y: &[f64],
) -> Option<(Rational, bool)> {
    let mut c: Vec<Rational> = objective.to_vec();
    let mut constant = Rational::zero();
    let mut strict = false;
    for (yi, &ri) in y.iter().zip(index) {
        if yi.is_nan() || *yi <= 0.0 || !yi.is_finite() {
            continue;
        }
        let yr = Rational::from_float(*yi)?;
        let a = &rows[ri];
        for (v, coef) in &a.expr.terms {
            match v {
                Var::Input(j) => c[*j] += &yr * coef,
                Var::Output(_) => return None,
            }
        }
        constant += &yr * &a.expr.constant;
        strict |= a.rel == Rel::Lt;
    }
    let mut m = constant;
    for (cj, r) in c.iter().zip(x) {
        if cj.is_positive() {
            m += cj * &r.lo;
        } else if cj.is_negative() {
            m += cj * &r.hi;
        }
    }
    Some((m, strict))
}

fn solve(lp: &dyn LpSolver, problem: &Lp) -> (LpOutcome, Option<Vec<f64>>) {
    let (out, y) = lp.minimise_with_duals(problem);
    if y.is_some() {
        return (out, y);
    }
    // A backend without multipliers: the dense simplex has them.
    let (o2, y2) = crate::simplex::DenseSimplex.minimise_with_duals(problem);
    if y2.is_some() {
        (o2, y2)
    } else {
        (out, None)
    }
}

/// What [`check_infeasible`] found.
#[derive(Clone, Debug, PartialEq)]
pub enum Feasibility {
    /// Proved empty by an exact Farkas check.
    Infeasible,
    /// The float LP's point (may be slightly outside the exact rows).
    Point(Vec<f64>),
    /// Not proved either way (the LP failed, or said infeasible without a certificate that
    /// checks).
    Unknown,
}

/// Is `{x in box : rows}` empty? Only an exactly checked Farkas certificate says yes.
pub fn check_infeasible(
    lp: &dyn LpSolver,
    x: &[RInterval],
    rows: &[LinearAtom],
    n: usize,
) -> Feasibility {
    check_infeasible_with_hint(lp, x, rows, n).0
}

/// [`check_infeasible`], with the rows the float LP found decisive (indices into `rows`): the
/// support of its Farkas vector when that did not check exactly, else the rows tight or
/// violated at its point. A hint for an exact method ([`super::exact_simplex::feasible_seeded`]);
/// it decides nothing.
pub fn check_infeasible_with_hint(
    lp: &dyn LpSolver,
    x: &[RInterval],
    rows: &[LinearAtom],
    n: usize,
) -> (Feasibility, Vec<usize>) {
    if x.iter().any(|r| r.lo > r.hi) {
        return (Feasibility::Infeasible, Vec::new());
    }
    let rows: Vec<LinearAtom> = rows.iter().map(normalised).collect();
    let rows = &rows[..];
    let (lo, hi) = float_box(x);
    let (lp_rows, index) = float_rows(rows, n, 0.0);
    let obj = vec![0.0; n];
    let problem = Lp {
        lo: &lo,
        hi: &hi,
        rows: &lp_rows,
        objective: &obj,
    };
    match solve(lp, &problem) {
        (LpOutcome::Optimal { x, .. }, _) => {
            let tight = lp_rows
                .iter()
                .zip(&index)
                .filter(|(r, _)| {
                    let ax: f64 = r.a.iter().zip(&x).map(|(a, v)| a * v).sum();
                    let scale = 1.0 + r.b.abs() + r.a.iter().map(|v| v.abs()).sum::<f64>();
                    r.b - ax <= 1e-9 * scale
                })
                .map(|(_, &i)| i)
                .collect();
            (Feasibility::Point(x), tight)
        }
        (LpOutcome::Infeasible, Some(y)) => {
            if farkas(x, rows, &index, &y) {
                (Feasibility::Infeasible, Vec::new())
            } else {
                let support = y
                    .iter()
                    .zip(&index)
                    .filter(|(v, _)| **v > 0.0)
                    .map(|(_, &i)| i)
                    .collect();
                (Feasibility::Unknown, support)
            }
        }
        _ => (Feasibility::Unknown, Vec::new()),
    }
}

/// True when `y` proves the rows empty on the box (exact).
pub fn farkas(x: &[RInterval], rows: &[LinearAtom], index: &[usize], y: &[f64]) -> bool {
    let zero = vec![Rational::zero(); x.len()];
    match dual_bound(x, rows, index, &zero, y) {
        Some((m, strict)) => m.is_positive() || (strict && m.is_zero()),
        None => false,
    }
}

/// Exact bounds `[lo, hi]` of the linear form `objective · x` over `{x in box : rows}` from
/// two float LPs and their multipliers (always valid; the box range when the LP fails).
/// `None` when the rows are proved infeasible.
pub fn form_bounds(
    lp: &dyn LpSolver,
    x: &[RInterval],
    rows: &[LinearAtom],
    objective: &[Rational],
) -> Option<RInterval> {
    let n = x.len();
    let rows: Vec<LinearAtom> = rows.iter().map(normalised).collect();
    let rows = &rows[..];
    let (lo, hi) = float_box(x);
    let (lp_rows, index) = float_rows(rows, n, 0.0);
    let box_min = |c: &[Rational]| -> Rational {
        c.iter()
            .zip(x)
            .map(|(cj, r)| {
                if cj.is_positive() {
                    cj * &r.lo
                } else {
                    cj * &r.hi
                }
            })
            .sum()
    };
    let mut out = [Rational::zero(), Rational::zero()];
    for (side, sign) in [(0usize, 1i64), (1, -1)] {
        let c: Vec<Rational> = objective
            .iter()
            .map(|v| v * Rational::from_integer(sign.into()))
            .collect();
        let cf: Vec<f64> = c.iter().map(|v| v.to_f64().unwrap_or(0.0)).collect();
        let (o, y) = solve(
            lp,
            &Lp {
                lo: &lo,
                hi: &hi,
                rows: &lp_rows,
                objective: &cf,
            },
        );
        let mut bound = box_min(&c);
        if let Some(y) = y {
            match o {
                LpOutcome::Infeasible if farkas(x, rows, &index, &y) => return None,
                LpOutcome::Optimal { .. } => {
                    if let Some((m, _)) = dual_bound(x, rows, &index, &c, &y) {
                        if m > bound {
                            bound = m;
                        }
                    }
                }
                _ => {}
            }
        }
        out[side] = if sign > 0 { bound } else { -bound };
    }
    let [a, b] = out;
    Some(RInterval::new(a, b))
}

/// The row scaled exactly by a power of two so that its largest input coefficient is in
/// `[1, 2)`: the same constraint, but well scaled for `f64` LPs. Rows whose coefficients are
/// tiny differences of network weights (nearly tied outputs: `y_2 - y_1` with `|M_2 - M_1|`
/// around `1e-15`) are otherwise treated as zero by the float solvers' tolerances.
pub fn normalised(a: &LinearAtom) -> LinearAtom {
    let max = a
        .expr
        .terms
        .values()
        .map(|c| c.abs().to_f64().unwrap_or(0.0))
        .fold(0.0f64, f64::max);
    if max.is_nan() || max <= 0.0 || !max.is_finite() || (1.0..2.0).contains(&max) {
        return a.clone();
    }
    let k = max.log2().floor() as i64;
    let mut expr = a.expr.clone();
    for c in expr.terms.values_mut() {
        *c = times_pow2(c, -k);
    }
    expr.constant = times_pow2(&expr.constant, -k);
    LinearAtom { expr, rel: a.rel }
}

/// `r * 2^k`, reduced without a gcd: in a reduced `p / q` only the powers of two moved between
/// numerator and denominator can cancel.
pub fn times_pow2(r: &Rational, k: i64) -> Rational {
    let (p, q) = (r.numer(), r.denom());
    if p.is_zero() || k == 0 {
        return r.clone();
    }
    let k_abs = k.unsigned_abs();
    if k > 0 {
        let s = q.trailing_zeros().unwrap_or(0).min(k_abs);
        Rational::new_raw(p << (k_abs - s) as usize, q >> s as usize)
    } else {
        let s = p.trailing_zeros().unwrap_or(0).min(k_abs);
        Rational::new_raw(p >> s as usize, q << (k_abs - s) as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::LinearExpr;
    use proptest::prelude::*;

    fn r(n: i64, d: i64) -> Rational {
        Rational::new(n.into(), d.into())
    }

    proptest! {
        /// The gcd-free power-of-two scaling equals the rational product and stays reduced.
        #[test]
        fn times_pow2_is_the_reduced_product(p in -10_000i64..10_000, q in 1i64..10_000, k in -70i64..70) {
            let x = r(p, q);
            let two = Rational::from_integer(2.into());
            let want = x.clone() * num_traits::pow(if k >= 0 { two.clone() } else { Rational::from_integer(1.into()) / two }, k.unsigned_abs() as usize);
            let got = times_pow2(&x, k);
            prop_assert_eq!(got.numer(), want.numer());
            prop_assert_eq!(got.denom(), want.denom());
        }
    }

    /// `sum c_i x_i + k (rel) 0`.
    fn row(c: &[(usize, Rational)], k: Rational, rel: Rel) -> LinearAtom {
        let mut e = LinearExpr::constant(k);
        for (i, v) in c {
            e.terms.insert(Var::Input(*i), v.clone());
        }
        LinearAtom { expr: e, rel }
    }

    /// An LP "solver" that claims every problem is infeasible, with a made-up ray.
    struct LyingLp;
    impl LpSolver for LyingLp {
        fn minimise(&self, _: &Lp) -> LpOutcome {
            LpOutcome::Infeasible
        }
        fn name(&self) -> &'static str {
            "lying"
        }
        fn minimise_with_duals(&self, lp: &Lp) -> (LpOutcome, Option<Vec<f64>>) {
            (LpOutcome::Infeasible, Some(vec![1.0; lp.rows.len()]))
        }
    }

    fn unit_box(n: usize) -> Vec<RInterval> {
        vec![RInterval::new(r(0, 1), r(1, 1)); n]
    }

    #[test]
    fn a_lying_lp_cannot_prune_a_feasible_system() {
        // x0 + x1 <= 1, x0 - x1 <= 0: feasible (the origin).
        let rows = vec![
            row(&[(0, r(1, 1)), (1, r(1, 1))], r(-1, 1), Rel::Le),
            row(&[(0, r(1, 1)), (1, r(-1, 1))], r(0, 1), Rel::Le),
        ];
        assert_ne!(
            check_infeasible(&LyingLp, &unit_box(2), &rows, 2),
            Feasibility::Infeasible
        );
        // The skeleton's pruning test goes through the same check.
        assert!(!crate::poly::skeleton::lp_infeasible(
            &LyingLp,
            &unit_box(2),
            &rows,
            2
        ));
        // Bounds from lying multipliers are still valid: x0 ranges over [0, 1/2] here.
        let b = form_bounds(&LyingLp, &unit_box(2), &rows, &[r(1, 1), r(0, 1)]).unwrap();
        assert!(b.lo <= r(0, 1) && b.hi >= r(1, 2), "{b:?}");
    }

    #[test]
    fn an_infeasible_system_is_proved_and_strictness_counts() {
        let lp = crate::simplex::DenseSimplex;
        // x0 >= 3/4 and x0 <= 1/4.
        let rows = vec![
            row(&[(0, r(-1, 1))], r(3, 4), Rel::Le),
            row(&[(0, r(1, 1))], r(-1, 4), Rel::Le),
        ];
        assert_eq!(
            check_infeasible(&lp, &unit_box(1), &rows, 1),
            Feasibility::Infeasible
        );
        // x0 >= 1/2 and x0 < 1/2: empty only because of the strict row; x0 <= 1/2 is not.
        let strict = vec![
            row(&[(0, r(-1, 1))], r(1, 2), Rel::Le),
            row(&[(0, r(1, 1))], r(-1, 2), Rel::Lt),
        ];
        let weak = vec![strict[0].clone(), row(&[(0, r(1, 1))], r(-1, 2), Rel::Le)];
        assert_ne!(
            check_infeasible(&lp, &unit_box(1), &weak, 1),
            Feasibility::Infeasible
        );
        // The Farkas combination of the strict pair sums to `0 < 0`.
        assert!(farkas(&unit_box(1), &strict, &[0, 1], &[1.0, 1.0]));
        assert!(!farkas(&unit_box(1), &weak, &[0, 1], &[1.0, 1.0]));
    }

    #[test]
    fn tiny_rows_are_rescaled_exactly() {
        // 1e-15 scale coefficients (differences of nearly tied outputs).
        let a = row(
            &[(0, r(3, 1 << 52)), (1, r(-1, 1 << 50))],
            r(1, 1 << 53),
            Rel::Lt,
        );
        let b = normalised(&a);
        let max = b.expr.terms.values().map(|c| c.abs()).max().unwrap();
        assert!(max >= r(1, 1) && max < r(2, 1));
        // Same constraint: the ratio of every coefficient and the constant is kept.
        let k = &b.expr.constant / &a.expr.constant;
        assert!(k.is_positive());
        for (v, c) in &a.expr.terms {
            assert_eq!(&b.expr.terms[v], &(c * &k));
        }
        assert_eq!(b.rel, a.rel);
    }

    proptest! {
        /// Exact bounds of a form over random rows contain the form's value at every feasible
        /// grid point (checked in rationals), and "infeasible" is never said of a system with a
        /// feasible grid point.
        #[test]
        fn bounds_contain_every_feasible_point(
            coefs in proptest::collection::vec((-4i64..=4, -4i64..=4, -6i64..=6), 1..5),
            obj in (-3i64..=3, -3i64..=3),
        ) {
            let lp = crate::simplex::DenseSimplex;
            let rows: Vec<LinearAtom> = coefs
                .iter()
                .map(|(a, b, k)| row(&[(0, r(*a, 1)), (1, r(*b, 1))], r(*k, 4), Rel::Le))
                .collect();
            let x = unit_box(2);
            let o = [r(obj.0, 1), r(obj.1, 1)];
            let bounds = form_bounds(&lp, &x, &rows, &o);
            let infeasible = check_infeasible(&lp, &x, &rows, 2) == Feasibility::Infeasible;
            for i in 0..=8 {
                for j in 0..=8 {
                    let p = [r(i, 8), r(j, 8)];
                    if rows.iter().all(|a| a.eval(&p, &[])) {
                        prop_assert!(!infeasible);
                        let v = &o[0] * &p[0] + &o[1] * &p[1];
                        let b = bounds.clone().expect("feasible, so not proved empty");
                        prop_assert!(b.lo <= v && v <= b.hi, "{v} not in {b:?}");
                    }
                }
            }
        }
    }
}
