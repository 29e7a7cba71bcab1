//! Exact checks of LP certificates, so that an LP answer prunes the search only when it is
//! proved.
//!
//! Every `f64` is a dyadic rational `m 2^e`, so sums of products of `f64` data are computed here
//! exactly as big integers scaled by a power of two (no rounding, no gcd). An LP over
//! `lo <= x <= hi`, `A x <= b` (all `f64`, hence exact rationals) gives multipliers `y >= 0` for
//! the rows; they are used as they are (any `y >= 0` is a valid multiplier vector; only the
//! conclusion is checked):
//!
//! * Infeasibility (Farkas): every feasible `x` has `(y^T A) x <= y^T b`, so if the minimum of
//!   `(y^T A) x` over the box exceeds `y^T b`, no `x` is feasible.
//! * Lower bound: every feasible `x` has `c·x = (c + y^T A) x - (y^T A) x >= min over the box of
//!   (c + y^T A) x - y^T b`; if that is `>= -offset`, then `c·x + offset >= 0` on the polytope.
//!
//! The box minimum of a linear form with exact coefficients `r` picks `lo_j` where `r_j >= 0`
//! and `hi_j` otherwise, which is exact. A certificate that fails to check (the float
//! multipliers were not good enough) is reported as a failure; the search then keeps the
//! branch instead of pruning it.

use crate::lp::Row;
use num_bigint::BigInt;
use num_traits::{Signed, Zero};
use std::cmp::Ordering;

/// The exact value `m 2^e` of a finite `f64`, or a sum of products of them.
#[derive(Clone, Debug, PartialEq)]
pub struct Dyadic {
    m: BigInt,
    e: i32,
}

impl Dyadic {
    pub fn zero() -> Dyadic {
        Dyadic {
            m: BigInt::zero(),
            e: 0,
        }
    }

    /// The exact value of `x`; `None` for NaN and infinities.
    pub fn from_f64(x: f64) -> Option<Dyadic> {
        if !x.is_finite() {
            return None;
        }
        if x == 0.0 {
            return Some(Dyadic::zero());
        }
        let bits = x.to_bits();
        let exp_bits = ((bits >> 52) & 0x7ff) as i32;
        let frac = bits & ((1u64 << 52) - 1);
        // Normal: (2^52 + frac) 2^(exp - 1075); subnormal: frac 2^(-1074).
        let (mant, e) = if exp_bits == 0 {
            (frac, -1074)
        } else {
            (frac | (1u64 << 52), exp_bits - 1075)
        };
        let m = BigInt::from(mant);
        Some(Dyadic {
            m: if x < 0.0 { -m } else { m },
            e,
        })
    }

    pub fn is_zero(&self) -> bool {
        self.m.is_zero()
    }

    pub fn signum(&self) -> Ordering {
        if self.m.is_zero() {
            Ordering::Equal
        } else if self.m.is_positive() {
            Ordering::Greater
        } else {
            Ordering::Less
        }
    }

    pub fn mul(&self, o: &Dyadic) -> Dyadic {
        Dyadic {
            m: &self.m * &o.m,
            e: self.e + o.e,
        }
    }

    pub fn add_assign(&mut self, o: &Dyadic) {
        if o.m.is_zero() {
            return;
        }
        if self.m.is_zero() {
            *self = o.clone();
            return;
        }
        match self.e.cmp(&o.e) {
            Ordering::Equal => self.m += &o.m,
            Ordering::Greater => {
                self.m <<= (self.e - o.e) as usize;
                self.e = o.e;
                self.m += &o.m;
            }
            Ordering::Less => self.m += &o.m << ((o.e - self.e) as usize),
        }
    }

    pub fn neg(&self) -> Dyadic {
        Dyadic {
            m: -&self.m,
            e: self.e,
        }
    }
}

/// `Σ a_i b_i` exactly (`None` if some value is not finite).
fn exact_dot<'a>(pairs: impl Iterator<Item = (f64, f64)> + 'a) -> Option<Dyadic> {
    let mut acc = Dyadic::zero();
    for (a, b) in pairs {
        if a == 0.0 || b == 0.0 {
            continue;
        }
        acc.add_assign(&Dyadic::from_f64(a)?.mul(&Dyadic::from_f64(b)?));
    }
    Some(acc)
}

/// `base + y^T A` per column and `y^T b`, exactly; multipliers below zero (float noise) are
/// dropped, which keeps the certificate valid.
fn combine(
    base: Option<&[f64]>,
    rows: &[Row],
    y: &[f64],
    n: usize,
) -> Option<(Vec<Dyadic>, Dyadic)> {
    if y.len() != rows.len() {
        return None;
    }
    let used: Vec<(usize, Dyadic)> = y
        .iter()
        .enumerate()
        .filter(|(_, &v)| v > 0.0)
        .map(|(i, &v)| Dyadic::from_f64(v).map(|d| (i, d)))
        .collect::<Option<_>>()?;
    let mut r = Vec::with_capacity(n);
    for j in 0..n {
        let mut acc = match base {
            Some(c) => Dyadic::from_f64(c[j])?,
            None => Dyadic::zero(),
        };
        for (i, yi) in &used {
            let a = rows[*i].a[j];
            if a != 0.0 {
                acc.add_assign(&yi.mul(&Dyadic::from_f64(a)?));
            }
        }
        r.push(acc);
    }
    let mut yb = Dyadic::zero();
    for (i, yi) in &used {
        yb.add_assign(&yi.mul(&Dyadic::from_f64(rows[*i].b)?));
    }
    Some((r, yb))
}

/// Exact minimum of `r · x` over the box.
fn box_min(r: &[Dyadic], lo: &[f64], hi: &[f64]) -> Option<Dyadic> {
    let mut acc = Dyadic::zero();
    for (j, rj) in r.iter().enumerate() {
        let v = match rj.signum() {
            Ordering::Equal => continue,
            Ordering::Greater => lo[j],
            Ordering::Less => hi[j],
        };
        acc.add_assign(&rj.mul(&Dyadic::from_f64(v)?));
    }
    Some(acc)
}

/// True if `y` proves `{lo <= x <= hi, A x <= b}` empty (exact check; see the module comment).
pub fn certifies_infeasible(lo: &[f64], hi: &[f64], rows: &[Row], y: &[f64]) -> bool {
    let n = lo.len();
    if (0..n).any(|j| lo[j] > hi[j]) {
        return true;
    }
    let Some((r, yb)) = combine(None, rows, y, n) else {
        return false;
    };
    let Some(mut m) = box_min(&r, lo, hi) else {
        return false;
    };
    m.add_assign(&yb.neg());
    m.signum() == Ordering::Greater
}

/// True if `y` proves `objective · x + Σ offset >= 0` on `{lo <= x <= hi, A x <= b}` (exact).
pub fn certifies_lower_bound(
    lo: &[f64],
    hi: &[f64],
    rows: &[Row],
    objective: &[f64],
    offset: &[f64],
    y: &[f64],
) -> bool {
    let n = lo.len();
    let Some((r, yb)) = combine(Some(objective), rows, y, n) else {
        return false;
    };
    let Some(mut m) = box_min(&r, lo, hi) else {
        return false;
    };
    m.add_assign(&yb.neg());
    let Some(off) = exact_dot(offset.iter().map(|&v| (v, 1.0))) else {
        return false;
    };
    m.add_assign(&off);
    m.signum() != Ordering::Less
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Rational;
    use proptest::prelude::*;

    fn to_rational(d: &Dyadic) -> Rational {
        let two = Rational::from_integer(BigInt::from(2));
        let p = num_traits::pow::Pow::pow(&two, d.e);
        Rational::from_integer(d.m.clone()) * p
    }

    proptest! {
        /// Dyadic sums of products equal the rational ones.
        #[test]
        fn dyadic_arithmetic_is_exact(v in proptest::collection::vec((-1e6f64..1e6, -1e-6f64..1e6), 1..12)) {
            let d = exact_dot(v.iter().copied()).unwrap();
            let q: Rational = v
                .iter()
                .map(|&(a, b)| Rational::from_float(a).unwrap() * Rational::from_float(b).unwrap())
                .sum();
            prop_assert_eq!(to_rational(&d), q);
        }
    }

    #[test]
    fn subnormals_and_signs() {
        for x in [5e-324, -5e-324, 1.5, -0.1, f64::MAX, f64::MIN_POSITIVE] {
            let d = Dyadic::from_f64(x).unwrap();
            assert_eq!(to_rational(&d), Rational::from_float(x).unwrap(), "{x}");
        }
        assert!(Dyadic::from_f64(f64::NAN).is_none());
    }

    #[test]
    fn certificates() {
        // x + y <= -1 on [0, 1]^2 is empty: y = (1) certifies it, y = (0) does not.
        let rows = [Row {
            a: vec![1.0, 1.0],
            b: -1.0,
        }];
        assert!(certifies_infeasible(
            &[0.0, 0.0],
            &[1.0, 1.0],
            &rows,
            &[1.0]
        ));
        assert!(!certifies_infeasible(
            &[0.0, 0.0],
            &[1.0, 1.0],
            &rows,
            &[0.0]
        ));
        // -x - y >= -1 under x + y <= 1: min of (-1, -1)·x is -1; with offset 1 it is >= 0.
        let rows = [Row {
            a: vec![1.0, 1.0],
            b: 1.0,
        }];
        let (lo, hi) = ([0.0, 0.0], [2.0, 2.0]);
        assert!(certifies_lower_bound(
            &lo,
            &hi,
            &rows,
            &[-1.0, -1.0],
            &[1.0],
            &[1.0]
        ));
        assert!(!certifies_lower_bound(
            &lo,
            &hi,
            &rows,
            &[-1.0, -1.0],
            &[0.9],
            &[1.0]
        ));
        // Without the row's multiplier only the box bound -4 is proved.
        assert!(!certifies_lower_bound(
            &lo,
            &hi,
            &rows,
            &[-1.0, -1.0],
            &[1.0],
            &[0.0]
        ));
        assert!(certifies_lower_bound(
            &lo,
            &hi,
            &rows,
            &[-1.0, -1.0],
            &[4.0],
            &[0.0]
        ));
    }
}
