//! Closed real intervals with outward-rounded `f64` bounds.
//!
//! Soundness argument (why floats are safe here): every interval `[lo, hi]` stands for the set of
//! real numbers `lo <= x <= hi`. Each operation computes its bounds in round-to-nearest `f64`
//! and then moves them outward:
//!
//! * Addition uses Knuth's TwoSum, which yields the exact rounding error `e` of `s = a + b`
//!   (`a + b = s + e` exactly, in round-to-nearest without overflow). The sign of `e` says on
//!   which side of `s` the true sum lies, so `[s, next_up(s)]`, `[next_down(s), s]` or `[s, s]`
//!   encloses it.
//! * Multiplication, reciprocal and square root check the residual with a fused multiply-add
//!   (`fma(a, b, -p)` is the exact error of `p = a * b` when no underflow occurs); outside the
//!   range where that holds, or if anything is non-finite, both bounds are moved one ulp outward,
//!   which is always enough because a correctly rounded result is within half an ulp.
//! * Overflow: a finite true result that rounds to `+inf` is `> f64::MAX = next_down(+inf)`, so
//!   the lower bound stays sound; symmetrically for `-inf`.
//!
//! Infinite bounds stand for "unbounded" (an interval never contains an infinity itself).
//! Invariant: `lo <= hi`, neither is NaN, `lo < +inf` and `hi > -inf`. The convention
//! `0 * inf = 0` for bounds keeps multiplication an enclosure (the real operands are finite).

use crate::ast::Rational;
use num_traits::{Signed, ToPrimitive, Zero};
use std::cmp::Ordering;
use std::fmt;

/// A closed interval `[lo, hi]` of reals; see the module docs for the invariant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    lo: f64,
    hi: f64,
}

/// Below this magnitude the FMA residual of a product may be inexact (gradual underflow);
/// `2^-960` leaves a margin above the threshold `2^(emin + 53)`.
const FMA_SAFE_MIN: f64 = 1.0e-289;

/// An enclosure `(down, up)` of a real value computed as `x` with unknown rounding error.
fn widen(x: f64) -> (f64, f64) {
    (x.next_down(), x.next_up())
}

/// Enclosure of the exact sum `a + b` (bounds may be infinite: see the module docs).
fn add_bounds(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    if !s.is_finite() || !a.is_finite() || !b.is_finite() {
        return widen(s);
    }
    // TwoSum: e is the exact error, a + b = s + e.
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    if !e.is_finite() {
        return widen(s);
    }
    match e.partial_cmp(&0.0) {
        Some(Ordering::Greater) => (s, s.next_up()),
        Some(Ordering::Less) => (s.next_down(), s),
        _ => (s, s),
    }
}

/// Turns the sign of an exact residual (`true value - computed`) into an enclosure.
fn from_residual(x: f64, residual_sign: Option<Ordering>) -> (f64, f64) {
    match residual_sign {
        Some(Ordering::Greater) => (x, x.next_up()),
        Some(Ordering::Less) => (x.next_down(), x),
        Some(Ordering::Equal) => (x, x),
        None => widen(x),
    }
}

/// Enclosure of the exact product `a * b`; `0 * inf = 0` (bounds of finite reals).
fn mul_bounds(a: f64, b: f64) -> (f64, f64) {
    if a == 0.0 || b == 0.0 {
        return (0.0, 0.0);
    }
    let p = a * b;
    if !p.is_finite() || p.abs() < FMA_SAFE_MIN {
        return widen(p);
    }
    // a * b = p + e exactly here.
    let e = a.mul_add(b, -p);
    from_residual(p, e.partial_cmp(&0.0))
}

/// Enclosure of `1 / b` for `b != 0`; `1 / inf` is the limit 0.
fn recip_bounds(b: f64) -> (f64, f64) {
    if b.is_infinite() {
        return (0.0, 0.0);
    }
    let q = 1.0 / b;
    if !q.is_finite() || q.abs() < FMA_SAFE_MIN || b.abs() < FMA_SAFE_MIN {
        return widen(q);
    }
    // rho = 1 - q*b exactly; 1/b = q + rho/b, so the correction has the sign of rho*b.
    let rho = -q.mul_add(b, -1.0);
    let sign = rho
        .partial_cmp(&0.0)
        .map(|o| if b < 0.0 { o.reverse() } else { o });
    from_residual(q, sign)
}

/// Enclosure of `sqrt(x)` for `x >= 0`.
fn sqrt_bounds(x: f64) -> (f64, f64) {
    let s = x.sqrt();
    if !s.is_finite() || s < FMA_SAFE_MIN {
        return widen(s);
    }
    // x - s^2 exactly; sqrt(x) > s iff x > s^2.
    let rho = -s.mul_add(s, -x);
    from_residual(s, rho.partial_cmp(&0.0))
}

/// Upper bound of `x^n` for `x >= 0`.
fn pow_up(x: f64, n: u32) -> f64 {
    let mut r = 1.0;
    for _ in 0..n {
        r = mul_bounds(r, x).1;
    }
    r
}

/// Lower bound of `x^n` for `x >= 0`.
fn pow_down(x: f64, n: u32) -> f64 {
    let mut r = 1.0;
    for _ in 0..n {
        r = mul_bounds(r, x).0.max(0.0);
    }
    r
}

/// Why an interval operation has no interval result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntervalError {
    /// The divisor is exactly `[0, 0]`: the quotient is undefined at every point.
    DivisionByZero,
    /// The operation is undefined at every point (e.g. the square root of a negative interval).
    Undefined,
}

impl Interval {
    /// All reals.
    pub const ENTIRE: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// `[lo, hi]`, or `None` if the bounds violate the invariant (NaN, `lo > hi`, `lo = +inf`,
    /// `hi = -inf`).
    pub fn new(lo: f64, hi: f64) -> Option<Interval> {
        if lo.is_nan() || hi.is_nan() || lo > hi || lo == f64::INFINITY || hi == f64::NEG_INFINITY {
            return None;
        }
        Some(Interval { lo, hi })
    }

    /// The point interval `[x, x]` for a finite `x`.
    pub fn point(x: f64) -> Option<Interval> {
        if x.is_finite() {
            Some(Interval { lo: x, hi: x })
        } else {
            None
        }
    }

    pub fn lo(&self) -> f64 {
        self.lo
    }
    pub fn hi(&self) -> f64 {
        self.hi
    }

    /// The tightest `f64` enclosure of an exact rational (a point interval when `r` is a float).
    pub fn from_rational(r: &Rational) -> Interval {
        Interval {
            lo: rational_down(r),
            hi: rational_up(r),
        }
    }

    /// An enclosure of the exact rational interval `[lo, hi]`; `None` if `lo > hi`.
    pub fn from_rational_bounds(lo: &Rational, hi: &Rational) -> Option<Interval> {
        if lo > hi {
            return None;
        }
        Some(Interval {
            lo: rational_down(lo),
            hi: rational_up(hi),
        })
    }

    /// Whether the exact rational `r` lies in the interval.
    pub fn contains(&self, r: &Rational) -> bool {
        let above_lo = match Rational::from_float(self.lo) {
            Some(lo) => lo <= *r,
            None => true, // -inf
        };
        let below_hi = match Rational::from_float(self.hi) {
            Some(hi) => *r <= hi,
            None => true, // +inf
        };
        above_lo && below_hi
    }

    /// Whether the interval contains 0.
    pub fn contains_zero(&self) -> bool {
        self.lo <= 0.0 && 0.0 <= self.hi
    }

    /// Whether the interval is a single (finite) point.
    pub fn is_point(&self) -> bool {
        self.lo == self.hi
    }

    pub fn neg(&self) -> Interval {
        Interval {
            lo: -self.hi,
            hi: -self.lo,
        }
    }

    pub fn add(&self, o: &Interval) -> Interval {
        Interval {
            lo: add_bounds(self.lo, o.lo).0,
            hi: add_bounds(self.hi, o.hi).1,
        }
    }

    pub fn sub(&self, o: &Interval) -> Interval {
        self.add(&o.neg())
    }

    pub fn mul(&self, o: &Interval) -> Interval {
        let c = [
            mul_bounds(self.lo, o.lo),
            mul_bounds(self.lo, o.hi),
            mul_bounds(self.hi, o.lo),
            mul_bounds(self.hi, o.hi),
        ];
        let lo = c.iter().map(|b| b.0).fold(f64::INFINITY, f64::min);
        let hi = c.iter().map(|b| b.1).fold(f64::NEG_INFINITY, f64::max);
        Interval { lo, hi }
    }

    /// Quotient. A divisor that contains 0 but is not `[0, 0]` gives [`Interval::ENTIRE`]: the
    /// quotient is undefined at some points of the box and unbounded near them.
    pub fn div(&self, o: &Interval) -> Result<Interval, IntervalError> {
        if o.lo == 0.0 && o.hi == 0.0 {
            return Err(IntervalError::DivisionByZero);
        }
        if o.contains_zero() {
            return Ok(Interval::ENTIRE);
        }
        let recip = Interval {
            lo: recip_bounds(o.hi).0,
            hi: recip_bounds(o.lo).1,
        };
        Ok(self.mul(&recip))
    }

    /// `self^n` for a natural `n`; `x^0 = 1` (including `0^0`, as in exact arithmetic).
    pub fn powu(&self, n: u32) -> Interval {
        if n == 0 {
            return Interval { lo: 1.0, hi: 1.0 };
        }
        let (lo, hi) = (self.lo, self.hi);
        if n.is_multiple_of(2) {
            if lo >= 0.0 {
                Interval {
                    lo: pow_down(lo, n),
                    hi: pow_up(hi, n),
                }
            } else if hi <= 0.0 {
                Interval {
                    lo: pow_down(-hi, n),
                    hi: pow_up(-lo, n),
                }
            } else {
                Interval {
                    lo: 0.0,
                    hi: pow_up((-lo).max(hi), n),
                }
            }
        } else {
            let l = if lo < 0.0 {
                -pow_up(-lo, n)
            } else {
                pow_down(lo, n)
            };
            let h = if hi < 0.0 {
                -pow_down(-hi, n)
            } else {
                pow_up(hi, n)
            };
            Interval { lo: l, hi: h }
        }
    }

    /// `self^n` for an integer `n`; negative exponents divide.
    pub fn powi(&self, n: i64) -> Result<Interval, IntervalError> {
        let m = u32::try_from(n.unsigned_abs()).map_err(|_| IntervalError::Undefined)?;
        let p = self.powu(m);
        if n >= 0 {
            Ok(p)
        } else {
            Interval { lo: 1.0, hi: 1.0 }.div(&p)
        }
    }

    /// Square root, restricted to the non-negative part of the interval (the points where it
    /// is defined).
    pub fn sqrt(&self) -> Result<Interval, IntervalError> {
        if self.hi < 0.0 {
            return Err(IntervalError::Undefined);
        }
        let lo = if self.lo <= 0.0 {
            0.0
        } else {
            sqrt_bounds(self.lo).0.max(0.0)
        };
        let hi = if self.hi == f64::INFINITY {
            f64::INFINITY
        } else {
            sqrt_bounds(self.hi).1
        };
        Ok(Interval { lo, hi })
    }

    /// The smallest interval containing both.
    pub fn hull(&self, o: &Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// Midpoint (finite intervals); used for splitting, not for soundness.
    pub fn mid(&self) -> f64 {
        self.lo / 2.0 + self.hi / 2.0
    }
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{:e}, {:e}]", self.lo, self.hi)
    }
}

/// Fast path for rationals `n/d` with `|n|, d <= 2^53` (both exact in `f64`): the quotient
/// `q = n/d` is correctly rounded and the residual `n - q*d` is exact (FMA, no underflow), so its
/// sign says on which side of `q` the rational lies. `None` when the fast path does not apply.
fn small_rational_bounds(r: &Rational) -> Option<(f64, f64)> {
    const LIMIT: i64 = 1 << 53;
    let n = r.numer().to_i64().filter(|n| n.abs() <= LIMIT)?;
    let d = r.denom().to_i64().filter(|d| *d <= LIMIT)?;
    let (n, d) = (n as f64, d as f64);
    if d == 1.0 {
        return Some((n, n));
    }
    let q = n / d;
    if q == 0.0 || q.abs() < FMA_SAFE_MIN {
        return None;
    }
    // d > 0 (denominators are positive), so sign(n/d - q) = sign(n - q*d).
    let rho = -q.mul_add(d, -n);
    Some(from_residual(q, rho.partial_cmp(&0.0)))
}

/// The largest `f64` that is `<= r` (or `-inf`).
pub fn rational_down(r: &Rational) -> f64 {
    if let Some((lo, _)) = small_rational_bounds(r) {
        return lo;
    }
    let mut f = approx(r);
    if f == f64::INFINITY {
        f = f64::MAX;
    }
    // Step down until exact comparison confirms the bound; approx is within an ulp or two.
    loop {
        match Rational::from_float(f) {
            None => return f, // -inf
            Some(q) if q <= *r => return f,
            Some(_) => f = f.next_down(),
        }
    }
}

/// The smallest `f64` that is `>= r` (or `+inf`).
pub fn rational_up(r: &Rational) -> f64 {
    if let Some((_, hi)) = small_rational_bounds(r) {
        return hi;
    }
    let mut f = approx(r);
    if f == f64::NEG_INFINITY {
        f = f64::MIN;
    }
    loop {
        match Rational::from_float(f) {
            None => return f, // +inf
            Some(q) if q >= *r => return f,
            Some(_) => f = f.next_up(),
        }
    }
}

/// A nearby `f64` for a rational; ±inf when its magnitude exceeds the `f64` range.
fn approx(r: &Rational) -> f64 {
    if r.is_zero() {
        return 0.0;
    }
    match r.to_f64() {
        Some(f) if !f.is_nan() => f,
        _ => {
            if r.is_negative() {
                f64::NEG_INFINITY
            } else {
                f64::INFINITY
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_bigint::BigInt;

    fn q(n: i64, d: i64) -> Rational {
        Rational::new(BigInt::from(n), BigInt::from(d))
    }

    #[test]
    fn one_tenth_is_enclosed_strictly() {
        let i = Interval::from_rational(&q(1, 10));
        assert!(i.lo() < i.hi());
        assert!(i.contains(&q(1, 10)));
        assert_eq!(i.hi(), i.lo().next_up());
    }

    #[test]
    fn exact_operations_stay_points() {
        let a = Interval::point(1.5).unwrap();
        let b = Interval::point(0.25).unwrap();
        assert!(a.add(&b).is_point());
        assert!(a.mul(&b).is_point());
        assert!(a.div(&b).unwrap().is_point());
    }

    #[test]
    fn inexact_sum_is_widened() {
        let a = Interval::point(0.1).unwrap();
        let b = Interval::point(0.2).unwrap();
        let s = a.add(&b);
        let exact = Rational::from_float(0.1).unwrap() + Rational::from_float(0.2).unwrap();
        assert!(s.contains(&exact));
        assert!(!s.is_point());
    }

    #[test]
    fn division_by_zero_interval() {
        let a = Interval::point(1.0).unwrap();
        let z = Interval::point(0.0).unwrap();
        assert_eq!(a.div(&z), Err(IntervalError::DivisionByZero));
        let s = Interval::new(-1.0, 1.0).unwrap();
        assert_eq!(a.div(&s), Ok(Interval::ENTIRE));
    }

    #[test]
    fn even_power_of_straddling_interval() {
        let s = Interval::new(-2.0, 1.0).unwrap();
        let p = s.powu(2);
        assert_eq!(p.lo(), 0.0);
        assert_eq!(p.hi(), 4.0);
    }

    #[test]
    fn unbounded_times_zero() {
        let z = Interval::new(0.0, 1.0).unwrap();
        let p = z.mul(&Interval::ENTIRE);
        assert_eq!(p, Interval::ENTIRE);
        let zero = Interval::point(0.0).unwrap();
        assert_eq!(zero.mul(&Interval::ENTIRE), zero);
    }

    #[test]
    fn fast_and_slow_rational_bounds_agree() {
        // The fast path must give the tightest bounds, as the exact search does.
        for (n, d) in [
            (1, 10),
            (-1, 3),
            (2, 7),
            (123456789, 1000),
            (-5, 8),
            (1, 1 << 40),
        ] {
            let r = q(n, d);
            let (lo, hi) = small_rational_bounds(&r).unwrap();
            let exact_lo = Rational::from_float(lo).unwrap();
            let exact_hi = Rational::from_float(hi).unwrap();
            assert!(exact_lo <= r && r <= exact_hi, "{n}/{d}");
            if lo != hi {
                assert_eq!(hi, lo.next_up(), "{n}/{d} not tight");
            } else {
                assert_eq!(exact_lo, r);
            }
        }
    }

    #[test]
    fn huge_rationals_overflow_soundly() {
        let big = Rational::from_integer(BigInt::from(10).pow(400));
        let i = Interval::from_rational(&big);
        assert_eq!(i.lo(), f64::MAX);
        assert_eq!(i.hi(), f64::INFINITY);
        assert!(i.contains(&big));
    }
}
