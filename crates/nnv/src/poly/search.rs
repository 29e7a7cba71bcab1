//! Float local search for witness *candidates* inside a leaf region: sequential linear
//! programming with a trust region that maximises the smallest normalised slack of all
//! constraints (linear rows and the linearised polynomial literals), i.e. it walks towards a
//! point deep inside the region's unsafe part.
//!
//! Nothing here is trusted: every candidate is handed to the caller, which converts it to
//! rationals (exactly: every `f64` is a rational) and runs the full exact check. Floats only
//! decide *where to look*, so they cannot make a region certain by mistake.

use super::formula::Polynomial;
use crate::lp::{Lp, LpOutcome, LpSolver, Row};

/// A constraint `p(x) <= 0` (`< 0` is treated the same: the search aims for positive slack).
pub struct Nonlinear {
    pub poly: Polynomial,
}

/// Value and gradient of `p` at `x` (every variable of `p` must be `< x.len()`).
pub fn value_gradient(p: &Polynomial, x: &[f64]) -> (f64, Vec<f64>) {
    let n = x.len();
    let mut v = 0.0;
    let mut g = vec![0.0; n];
    for (m, c) in &p.terms {
        let c = num_traits::ToPrimitive::to_f64(c).unwrap_or(f64::NAN);
        let mut t = c;
        for &(var, e) in m {
            t *= x[var].powi(e as i32);
        }
        v += t;
        for (k, &(var, e)) in m.iter().enumerate() {
            let mut d = c * e as f64 * x[var].powi(e as i32 - 1);
            for (k2, &(w, f)) in m.iter().enumerate() {
                if k2 != k {
                    d *= x[w].powi(f as i32);
                }
            }
            g[var] += d;
        }
    }
    (v, g)
}

fn norm(a: &[f64]) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Smallest normalised slack at `x` (positive: every constraint holds with room).
pub fn merit(rows: &[Row], nl: &[Nonlinear], x: &[f64]) -> f64 {
    let mut m = f64::INFINITY;
    for r in rows {
        let a = norm(&r.a);
        if a > 0.0 {
            let dot: f64 = r.a.iter().zip(x).map(|(p, q)| p * q).sum();
            m = m.min((r.b - dot) / a);
        }
    }
    for c in nl {
        let (v, g) = value_gradient(&c.poly, x);
        let gn = norm(&g);
        m = m.min(if gn > 0.0 {
            -v / gn
        } else {
            -v * f64::INFINITY
        });
    }
    if m.is_nan() {
        f64::NEG_INFINITY
    } else {
        m
    }
}

/// Runs up to `iterations` trust-region SLP steps from `start` inside the box `[lo, hi]`,
/// offering every iterate to `accept` (which stops the search by returning `true`).
#[allow(clippy::too_many_arguments)]
pub fn slp(
    lp: &dyn LpSolver,
    lo: &[f64],
    hi: &[f64],
    rows: &[Row],
    nl: &[Nonlinear],
    start: &[f64],
    iterations: usize,
    accept: &mut dyn FnMut(&[f64]) -> bool,
) -> bool {
    let n = lo.len();
    let mut x: Vec<f64> = start
        .iter()
        .zip(lo.iter().zip(hi))
        .map(|(v, (l, h))| {
            if v.is_finite() {
                v.clamp(*l, *h)
            } else {
                (l + h) / 2.0
            }
        })
        .collect();
    let mut m = merit(rows, nl, &x);
    let mut radius: Vec<f64> = lo.iter().zip(hi).map(|(l, h)| (h - l) / 4.0).collect();
    let mut stalled = 0;
    for _ in 0..iterations {
        let mut lp_rows: Vec<Row> = Vec::with_capacity(rows.len() + nl.len());
        for r in rows {
            let a = norm(&r.a);
            if a == 0.0 {
                continue;
            }
            let mut av = r.a.clone();
            av.push(a);
            lp_rows.push(Row { a: av, b: r.b });
        }
        for c in nl {
            // p(x_k) + g (x - x_k) + |g| t <= 0
            let (v, g) = value_gradient(&c.poly, &x);
            let gn = norm(&g);
            if !v.is_finite() || !gn.is_finite() || gn == 0.0 {
                continue;
            }
            let b: f64 = g.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() - v;
            let mut av = g;
            av.push(gn);
            lp_rows.push(Row { a: av, b });
        }
        let mut l2: Vec<f64> = (0..n).map(|j| lo[j].max(x[j] - radius[j])).collect();
        let mut h2: Vec<f64> = (0..n).map(|j| hi[j].min(x[j] + radius[j])).collect();
        // The margin variable: bounded so the LP is always bounded; negative allowed so it is
        // always feasible.
        l2.push(-1e6);
        h2.push(1.0);
        let mut obj = vec![0.0; n];
        obj.push(-1.0);
        let LpOutcome::Optimal { x: sol, .. } = lp.minimise(&Lp {
            lo: &l2,
            hi: &h2,
            rows: &lp_rows,
            objective: &obj,
        }) else {
            return false;
        };
        let next: Vec<f64> = sol[..n].to_vec();
        if accept(&next) {
            return true;
        }
        let m2 = merit(rows, nl, &next);
        if m2 > m {
            x = next;
            m = m2;
            stalled = 0;
            for r in &mut radius {
                *r *= 1.5;
            }
        } else {
            // Two steps without progress: the region is too thin to move in.
            stalled += 1;
            if stalled >= 2 {
                return false;
            }
            for r in &mut radius {
                *r /= 4.0;
            }
        }
    }
    false
}

/// Snaps a float point onto the exact affine hull of the rows it (nearly) makes tight: the
/// non-strict rows with normalised slack below `tol` (independent ones, found by exact Gaussian
/// elimination) hold with equality at the result, inputs within `tol` of a box bound sit on it
/// exactly, the other inputs keep their (rationalised) float values. Leaf regions of nearly tied
/// network outputs are often thinner than `f64` can resolve (or lower-dimensional), so no float
/// point lies in them, while such an exact point does. Only a candidate: the caller checks it.
pub fn snap(
    rows: &[crate::spec::LinearAtom],
    x: &[super::relax::RInterval],
    p: &[f64],
    tol: f64,
) -> Option<Vec<crate::Rational>> {
    use crate::spec::{Rel, Var};
    use crate::Rational;
    use num_traits::{ToPrimitive, Zero};
    let n = x.len();
    let mut fixed: Vec<Option<Rational>> = vec![None; n];
    for j in 0..n {
        let (lo, hi) = (&x[j].lo, &x[j].hi);
        let (l, h) = (lo.to_f64()?, hi.to_f64()?);
        if lo == hi || (p[j] - l).abs() <= tol * (1.0 + l.abs()) {
            fixed[j] = Some(lo.clone());
        } else if (p[j] - h).abs() <= tol * (1.0 + h.abs()) {
            fixed[j] = Some(hi.clone());
        }
    }
    // Tight rows, tightest first.
    let mut tight: Vec<(f64, usize)> = Vec::new();
    for (i, a) in rows.iter().enumerate() {
        if a.rel == Rel::Lt || a.expr.mentions_outputs() {
            continue;
        }
        let r = a.to_f64_row(n, 0);
        let nn = norm(&r.a_x);
        if nn == 0.0 {
            continue;
        }
        let dot: f64 = r.a_x.iter().zip(p).map(|(u, v)| u * v).sum();
        let s = (r.rhs - dot) / nn;
        if s.abs() < tol {
            tight.push((s.abs(), i));
        }
    }
    tight.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Echelon rows over the unfixed inputs: (pivot, coefficients, rhs) with a = rhs.
    let mut ech: Vec<(usize, Vec<Rational>, Rational)> = Vec::new();
    for (_, i) in tight {
        let a = &rows[i];
        let mut c = vec![Rational::zero(); n];
        let mut rhs = -a.expr.constant.clone();
        for (v, k) in &a.expr.terms {
            if let Var::Input(j) = v {
                match &fixed[*j] {
                    Some(val) => rhs -= k * val,
                    None => c[*j] = k.clone(),
                }
            }
        }
        for (piv, pc, pr) in &ech {
            if !c[*piv].is_zero() {
                let f = &c[*piv] / &pc[*piv];
                for j in 0..n {
                    if !pc[j].is_zero() {
                        let d = &f * &pc[j];
                        c[j] -= d;
                    }
                }
                rhs -= &f * pr;
            }
        }
        if let Some(piv) = (0..n).find(|&j| !c[j].is_zero()) {
            ech.push((piv, c, rhs));
        }
    }
    // Non-pivot free inputs keep their float values; pivots are solved from the last row up.
    let pivots: Vec<usize> = ech.iter().map(|e| e.0).collect();
    let mut val: Vec<Rational> = (0..n)
        .map(|j| match &fixed[j] {
            Some(v) => Some(v.clone()),
            None if pivots.contains(&j) => Some(Rational::zero()),
            None => Rational::from_float(p[j]),
        })
        .collect::<Option<Vec<_>>>()?;
    for (piv, c, rhs) in ech.iter().rev() {
        let mut acc = rhs.clone();
        for j in 0..n {
            if j != *piv && !c[j].is_zero() {
                acc -= &c[j] * &val[j];
            }
        }
        val[*piv] = acc / &c[*piv];
    }
    Some(val)
}
