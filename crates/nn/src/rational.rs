//! Exact numbers at the float boundary: the exact value of an `f64`, outward `f64` enclosures of
//! rationals, and rational vectors over one common denominator (the representation the exact
//! forward pass computes in). Not the forward passes themselves (`crate::exact`, `crate::dyadic`).

use crate::Rational;
use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, ToPrimitive, Zero};

/// The exact value of a finite `f64` (`None` for NaN and infinities).
pub fn to_rational(x: f64) -> Option<Rational> {
    Rational::from_float(x)
}

/// `(lo, nearest, hi)` with `lo <= r <= hi` as reals, `lo == hi` iff `r` is an `f64`.
pub fn rational_to_f64_enclosure(r: &Rational) -> (f64, f64, f64) {
    let m = if r.is_zero() {
        0.0
    } else {
        r.to_f64().unwrap_or(f64::NAN)
    };
    if !m.is_finite() {
        return (f64::NEG_INFINITY, m, f64::INFINITY);
    }
    let mr = Rational::from_float(m).expect("finite");
    if &mr == r {
        return (m, m, m);
    }
    let (mut lo, mut hi) = if &mr < r {
        (m, m.next_up())
    } else {
        (m.next_down(), m)
    };
    // `to_f64` is within an ulp; the loops make the enclosure hold even if it were not.
    while lo.is_finite() && &Rational::from_float(lo).expect("finite") > r {
        lo = lo.next_down();
    }
    while hi.is_finite() && &Rational::from_float(hi).expect("finite") < r {
        hi = hi.next_up();
    }
    (lo, m, hi)
}

/// A vector of rationals `nums[i] / den` sharing one positive denominator.
#[derive(Clone, Debug, PartialEq)]
pub struct ExactVector {
    pub nums: Vec<BigInt>,
    pub den: BigInt,
}

impl ExactVector {
    pub fn from_rationals(v: &[Rational]) -> ExactVector {
        let den = v.iter().fold(BigInt::one(), |acc, r| acc.lcm(r.denom()));
        let nums = v.iter().map(|r| r.numer() * (&den / r.denom())).collect();
        ExactVector { nums, den }
    }

    pub fn to_rationals(&self) -> Vec<Rational> {
        self.nums
            .iter()
            .map(|n| Rational::new(n.clone(), self.den.clone()))
            .collect()
    }

    /// Divides numerators and denominator by their common gcd.
    pub(crate) fn reduce(&mut self) {
        let mut g = self.den.clone();
        for n in &self.nums {
            if g.is_one() {
                return;
            }
            if !n.is_zero() {
                g = g.gcd(n);
            }
        }
        if !g.is_one() {
            for n in &mut self.nums {
                *n = &*n / &g;
            }
            self.den = &self.den / &g;
        }
    }
}

/// A layer's exact weights as integers over common denominators (cached on the layer).
#[derive(Clone, Debug)]
pub struct IntegerLayer {
    pub(crate) w: Vec<BigInt>,
    pub(crate) w_den: BigInt,
    pub(crate) b: Vec<BigInt>,
    pub(crate) b_den: BigInt,
}

impl IntegerLayer {
    pub(crate) fn new(w: &[Rational], b: &[Rational]) -> IntegerLayer {
        let w = ExactVector::from_rationals(w);
        let b = ExactVector::from_rationals(b);
        IntegerLayer {
            w: w.nums,
            w_den: w.den,
            b: b.nums,
            b_den: b.den,
        }
    }
}
