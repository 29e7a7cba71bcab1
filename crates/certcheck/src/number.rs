//! Exact numbers: [`Dyadic`] `m 2^e` for everything derived from the network (weights, layer
//! maps, relaxations, which stay dyadic because every bound is rounded to an `f64`), rationals
//! for what the specification brings in (decimals), the three number forms of a certificate,
//! and the exact rounding of a value to the nearest `f64` below or above it.

use num_bigint::{BigInt, Sign};
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};
use std::cmp::Ordering;

/// `|E|` of a certificate's `MpE` is at most this (an `f64` needs about 1,100).
pub const MAX_BIN_EXP: i64 = 10_000;
/// `|e|` of a decimal exponent (`1e-5`) is at most this.
pub const MAX_DEC_EXP: i64 = 10_000;

/// A mantissa: inline while it fits in an `i128` (weights, bounds, slopes and their products
/// do), so that the common products and sums need no allocation.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
enum Mant {
    S(i128),
    B(BigInt),
}

/// The exact value `m 2^e`; `m` is odd, or zero with `e = 0`, and inline when it fits, so
/// equal values are equal.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Dyadic {
    m: Mant,
    e: i64,
}

impl Dyadic {
    pub fn zero() -> Dyadic {
        Dyadic {
            m: Mant::S(0),
            e: 0,
        }
    }

    pub fn new(m: BigInt, e: i64) -> Dyadic {
        let t = m.trailing_zeros().unwrap_or(0);
        let m = if t == 0 { m } else { m >> t };
        match m.to_i128() {
            Some(s) => Dyadic::small(s, e + t as i64),
            None => Dyadic {
                m: Mant::B(m),
                e: e + t as i64,
            },
        }
    }

    fn small(m: i128, e: i64) -> Dyadic {
        match m.trailing_zeros() {
            128 => Dyadic::zero(),
            t => Dyadic {
                m: Mant::S(m >> t),
                e: e + i64::from(t),
            },
        }
    }

    pub fn int(i: impl Into<BigInt>) -> Dyadic {
        Dyadic::new(i.into(), 0)
    }

    /// The `f64` of exactly this value, if there is one (`None` when it would need rounding).
    pub fn to_f64(&self) -> Option<f64> {
        let Mant::S(m) = self.m else { return None };
        let (m, e) = (i64::try_from(m).ok()?, self.e);
        if m.unsigned_abs() >= 1 << 53 || !(-1074..=971).contains(&e) {
            return None;
        }
        // m 2^e with |m| < 2^53 and the result in range: first a normal intermediate, then
        // (only for tiny values) a power of two whose product is exact when it is representable.
        let (e1, e2) = if e < -1022 { (e + 600, -600) } else { (e, 0) };
        let v = (m as f64) * pow2(e1) * pow2(e2);
        (Dyadic::from_f64(v).as_ref() == Some(self)).then_some(v)
    }

    /// The exact value of a finite `f64`.
    pub fn from_f64(x: f64) -> Option<Dyadic> {
        if !x.is_finite() {
            return None;
        }
        let bits = x.to_bits();
        let (exp, frac) = (
            ((bits >> 52) & 0x7ff) as i64,
            (bits & ((1u64 << 52) - 1)) as i64,
        );
        let (m, e) = if exp == 0 {
            (frac, -1074)
        } else {
            (frac | (1i64 << 52), exp - 1075)
        };
        Some(Dyadic::small(i128::from(if x < 0.0 { -m } else { m }), e))
    }

    /// The exact value of a finite `f32` (every `f32` is an `f64`).
    pub fn from_f32(x: f32) -> Option<Dyadic> {
        Dyadic::from_f64(f64::from(x))
    }

    /// `q` as a dyadic when its denominator is a power of two.
    pub fn from_rational(q: &BigRational) -> Option<Dyadic> {
        let d = q.denom();
        let t = d.trailing_zeros()?;
        (d.bits() == t + 1).then(|| Dyadic::new(q.numer().clone(), -(t as i64)))
    }

    pub fn mantissa(&self) -> BigInt {
        match &self.m {
            Mant::S(s) => BigInt::from(*s),
            Mant::B(b) => b.clone(),
        }
    }

    pub fn exponent(&self) -> i64 {
        self.e
    }

    fn sign(&self) -> Ordering {
        match &self.m {
            Mant::S(s) => s.cmp(&0),
            Mant::B(b) => b.sign().cmp(&Sign::NoSign),
        }
    }

    pub fn is_zero(&self) -> bool {
        self.sign().is_eq()
    }

    pub fn is_positive(&self) -> bool {
        self.sign().is_gt()
    }

    pub fn is_negative(&self) -> bool {
        self.sign().is_lt()
    }

    pub fn neg(&self) -> Dyadic {
        match &self.m {
            Mant::S(s) if *s != i128::MIN => Dyadic {
                m: Mant::S(-s),
                e: self.e,
            },
            _ => Dyadic::new(-self.mantissa(), self.e),
        }
    }

    /// Products of odd mantissas are odd.
    pub fn mul(&self, o: &Dyadic) -> Dyadic {
        match (&self.m, &o.m) {
            (Mant::S(a), Mant::S(b)) if a.checked_mul(*b).is_some() => {
                Dyadic::small(a * b, self.e + o.e)
            }
            _ => Dyadic::new(self.mul_mant(o), self.e + o.e),
        }
    }

    fn mul_mant(&self, o: &Dyadic) -> BigInt {
        match (&self.m, &o.m) {
            (Mant::S(a), Mant::S(b)) => BigInt::from(*a) * BigInt::from(*b),
            (Mant::B(a), Mant::S(b)) | (Mant::S(b), Mant::B(a)) => a * BigInt::from(*b),
            (Mant::B(a), Mant::B(b)) => a * b,
        }
    }

    pub fn mul_int(&self, i: &BigInt) -> Dyadic {
        Dyadic::new(self.mantissa() * i, self.e)
    }

    pub fn add(&self, o: &Dyadic) -> Dyadic {
        sum([self.clone(), o.clone()])
    }

    pub fn sub(&self, o: &Dyadic) -> Dyadic {
        sum([self.clone(), o.neg()])
    }

    pub fn cmp_to(&self, o: &Dyadic) -> Ordering {
        self.sub(o).sign()
    }

    /// The exact rational (already in lowest terms: `m` is odd).
    pub fn to_rational(&self) -> BigRational {
        if self.e >= 0 {
            BigRational::from_integer(self.mantissa() << self.e as u64)
        } else {
            BigRational::new_raw(self.mantissa(), BigInt::one() << (-self.e) as u64)
        }
    }
}

/// `m << sh` when that fits in an `i128` with room for a sum.
fn shl(m: i128, sh: i64) -> Option<i128> {
    let sh = u32::try_from(sh).ok().filter(|sh| *sh < 126)?;
    (m.unsigned_abs().leading_zeros() >= sh + 2).then(|| m << sh)
}

/// An exact running sum `m 2^e`, kept in an `i128` while it fits (the common case for `f32`
/// weights: no allocation) and in a `BigInt` from the first overflow on.
#[derive(Clone, Debug, Default)]
pub struct Sum {
    e: i64,
    small: i128,
    big: Option<BigInt>,
}

impl Sum {
    fn add_small(&mut self, m: i128, e: i64) {
        if self.big.is_none() {
            if self.small == 0 {
                (self.small, self.e) = (m, e);
                return;
            }
            let (hi, lo, e0) = if e >= self.e {
                (m, self.small, self.e)
            } else {
                (self.small, m, e)
            };
            if let Some(v) = shl(hi, (e - self.e).abs()).and_then(|h| h.checked_add(lo)) {
                (self.small, self.e) = (v, e0);
                return;
            }
        }
        self.add_big(BigInt::from(m), e);
    }

    fn add_big(&mut self, m: BigInt, e: i64) {
        let acc = self.big.take().unwrap_or_else(|| BigInt::from(self.small));
        self.small = 0;
        self.big = Some(if acc.is_zero() {
            self.e = e;
            m
        } else if e >= self.e {
            acc + (m << (e - self.e) as u64)
        } else {
            let a = acc << (self.e - e) as u64;
            self.e = e;
            a + m
        });
    }

    pub fn add(&mut self, d: &Dyadic) {
        match &d.m {
            Mant::S(0) => {}
            Mant::S(m) => self.add_small(*m, d.e),
            Mant::B(m) => self.add_big(m.clone(), d.e),
        }
    }

    /// Adds `a b`.
    pub fn add_product(&mut self, a: &Dyadic, b: &Dyadic) {
        match (&a.m, &b.m) {
            (Mant::S(0), _) | (_, Mant::S(0)) => {}
            (Mant::S(x), Mant::S(y)) => match x.checked_mul(*y) {
                Some(p) => self.add_small(p, a.e + b.e),
                None => self.add_big(a.mul_mant(b), a.e + b.e),
            },
            _ => self.add_big(a.mul_mant(b), a.e + b.e),
        }
    }

    pub fn finish(self) -> Dyadic {
        match self.big {
            Some(b) => Dyadic::new(b, self.e),
            None => Dyadic::small(self.small, self.e),
        }
    }
}

/// The exact sum.
pub fn sum(terms: impl IntoIterator<Item = Dyadic>) -> Dyadic {
    let mut s = Sum::default();
    for t in terms {
        s.add(&t);
    }
    s.finish()
}

/// `Σ a_i b_i`, exact.
pub fn dot<'a>(pairs: impl IntoIterator<Item = (&'a Dyadic, &'a Dyadic)>) -> Dyadic {
    let mut s = Sum::default();
    for (a, b) in pairs {
        s.add_product(a, b);
    }
    s.finish()
}

/// A certificate number: dyadic where it can be (the fast path), rational otherwise.
#[derive(Clone, Debug, PartialEq)]
pub enum Num {
    D(Dyadic),
    Q(BigRational),
}

impl Num {
    pub fn to_rational(&self) -> BigRational {
        match self {
            Num::D(d) => d.to_rational(),
            Num::Q(q) => q.clone(),
        }
    }

    pub fn is_positive(&self) -> bool {
        match self {
            Num::D(d) => d.is_positive(),
            Num::Q(q) => q.is_positive(),
        }
    }
}

fn digits(s: &str) -> Option<BigInt> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

fn signed(s: &str) -> Option<BigInt> {
    match s.strip_prefix('-') {
        Some(r) => digits(r).map(|v| -v),
        None => digits(s.strip_prefix('+').unwrap_or(s)),
    }
}

fn small_exp(s: &str, limit: i64) -> Option<i64> {
    let v = signed(s)?;
    let v: i64 = (&v).try_into().ok()?;
    (v.abs() <= limit).then_some(v)
}

/// A decimal literal `[+-]d*[.d*][e[+-]d+]` with at least one digit, exactly.
pub fn parse_decimal(s: &str) -> Option<BigRational> {
    let (mant, exp) = match s.find(['e', 'E']) {
        Some(i) => (&s[..i], small_exp(&s[i + 1..], MAX_DEC_EXP)?),
        None => (s, 0),
    };
    let (neg, mant) = match mant.strip_prefix('-') {
        Some(r) => (true, r),
        None => (false, mant.strip_prefix('+').unwrap_or(mant)),
    };
    let (int, frac) = mant.split_once('.').unwrap_or((mant, ""));
    if int.is_empty() && frac.is_empty() {
        return None;
    }
    let all = format!("{int}{frac}");
    let m = digits(&all)?;
    let e = exp - frac.len() as i64;
    let ten = BigInt::from(10u32);
    let p = num_traits::pow(ten, e.unsigned_abs() as usize);
    let q = if e >= 0 {
        BigRational::from_integer(m * p)
    } else {
        BigRational::new(m, p)
    };
    Some(if neg { -q } else { q })
}

/// One of the three forms of docs/certificate.md: `MpE`, `P/Q` (`Q > 0`) or a decimal.
pub fn parse(s: &str) -> Result<Num, String> {
    let bad = || format!("malformed number `{}`", s.escape_debug());
    if let Some((m, e)) = s.split_once('p') {
        let m = signed(m).ok_or_else(bad)?;
        let e = small_exp(e, MAX_BIN_EXP).ok_or_else(|| {
            format!(
                "`{}`: exponent missing or over {MAX_BIN_EXP}",
                s.escape_debug()
            )
        })?;
        return Ok(Num::D(Dyadic::new(m, e)));
    }
    let q = if let Some((p, q)) = s.split_once('/') {
        let (p, q) = (signed(p).ok_or_else(bad)?, digits(q).ok_or_else(bad)?);
        if q.is_zero() {
            return Err(format!("`{s}`: zero denominator"));
        }
        BigRational::new(p, q)
    } else {
        parse_decimal(s).ok_or_else(bad)?
    };
    Ok(match Dyadic::from_rational(&q) {
        Some(d) => Num::D(d),
        None => Num::Q(q),
    })
}

/// A certificate number as a rational.
pub fn parse_rational(s: &str) -> Result<BigRational, String> {
    parse(s).map(|n| n.to_rational())
}

/// Rounding direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dir {
    Down,
    Up,
}

/// The `f64` nearest to `n / d * 2^s` in direction `dir` (`d > 0`), exactly; `None` when that
/// is an infinity (it cannot serve as a bound).
pub fn round(n: &BigInt, d: &BigInt, s: i64, dir: Dir) -> Option<Dyadic> {
    if n.is_zero() {
        return Some(Dyadic::zero());
    }
    if !d.is_positive() {
        return None;
    }
    let a = n.abs();
    // Toward zero for positive values rounded down and negative ones rounded up.
    let away = (dir == Dir::Up) == n.is_positive();
    let mut e = (a.bits() as i64 - d.bits() as i64 + s - 53).max(-1074);
    let lo = BigInt::one() << 52u32;
    let hi = BigInt::one() << 53u32;
    for _ in 0..4 {
        let (num, den) = if s >= e {
            (&a << (s - e) as u64, d.clone())
        } else {
            (a.clone(), d << (e - s) as u64)
        };
        let (q, r) = num.div_rem(&den);
        if q >= hi {
            e += 1;
            continue;
        }
        if q < lo && e > -1074 {
            e -= 1;
            continue;
        }
        let q = if away && !r.is_zero() { q + 1 } else { q };
        let (q, e) = match q.bits() as i64 + e > 1024 {
            true if away => return None,
            true => ((BigInt::one() << 53u32) - 1, 971), // f64::MAX
            false => (q, e),
        };
        return Some(Dyadic::new(if n.is_negative() { -q } else { q }, e));
    }
    None // unreachable: the estimate is off by at most one step
}

pub fn round_rational(q: &BigRational, dir: Dir) -> Option<Dyadic> {
    round(q.numer(), q.denom(), 0, dir)
}

pub fn round_dyadic(x: &Dyadic, dir: Dir) -> Option<Dyadic> {
    let m = x.mantissa();
    if m.bits() <= 53 && x.e >= -1074 && m.bits() as i64 + x.e <= 1024 {
        return Some(x.clone());
    }
    round(&m, &BigInt::one(), x.e, dir)
}

/// `2^e` for `-1022 <= e <= 1023` (exact: built from its bits).
fn pow2(e: i64) -> f64 {
    f64::from_bits(((e + 1023) as u64) << 52)
}
