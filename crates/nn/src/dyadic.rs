//! Exact dyadic arithmetic in fixed 256-bit integers: the fast path of the exact passes.
//!
//! Weights read from ONNX are `f32`/`f64` values, and the points the verifiers check are
//! mostly `f64` values: all of them are *dyadic* rationals `n / 2^e`. A vector of dyadics over
//! one shared exponent can be pushed through a layer with integer multiply-adds and shifts, with
//! no gcd at all; and for the networks of interest the numerators stay far below 2^255 (the
//! first ABZ network, 25-256-256-3 with 41-bit weight numerators, needs about 200 bits). This
//! module does that in [`ethnum::I256`], which needs no allocation per operation, where
//! `BigInt` allocates on every product.
//!
//! Nothing here rounds. Before each layer a bound on the result's bit length is computed from
//! the operands' bit lengths (`bits(sum of n products) <= bits(a) + bits(b) + ceil(log2 n)`,
//! plus the bias alignment shift); when it could exceed 254 bits, or when a value is not
//! dyadic, the caller gets `None` and falls back to the `BigInt` path, so the answer is exact
//! either way.

use crate::Rational;
use ethnum::{I256, U256};
use num_bigint::{BigInt, BigUint, Sign};
use num_traits::Zero;

/// Largest magnitude bit length an intermediate may reach (the sign needs the 256th bit).
const MAX_BITS: u32 = 254;

/// `nums[i] / 2^exp`.
#[derive(Clone, Debug, PartialEq)]
pub struct DyadicVec {
    pub nums: Vec<I256>,
    pub exp: u32,
}

/// A layer's exact weights as dyadics: `w / 2^w_exp`, `b / 2^b_exp`, with their bit lengths.
#[derive(Clone, Debug)]
pub struct DyadicLayer {
    pub w: Vec<I256>,
    pub w_exp: u32,
    pub w_bits: u32,
    pub b: Vec<I256>,
    pub b_exp: u32,
    pub b_bits: u32,
}

/// Magnitude bit length.
pub fn bits(v: &I256) -> u32 {
    256 - v.unsigned_abs().leading_zeros()
}

/// Largest magnitude bit length in `v`.
pub fn max_bits(v: &[I256]) -> u32 {
    v.iter().map(bits).max().unwrap_or(0)
}

/// `ceil(log2(n))` for `n >= 1` (0 for `n <= 1`).
pub fn log2_ceil(n: usize) -> u32 {
    if n <= 1 {
        0
    } else {
        usize::BITS - (n - 1).leading_zeros()
    }
}

/// The `I256` value of a `BigInt` of at most [`MAX_BITS`] bits.
pub fn from_bigint(v: &BigInt) -> Option<I256> {
    if v.bits() > MAX_BITS as u64 {
        return None;
    }
    let (sign, digits) = v.to_u64_digits();
    let mut w = [0u64; 4];
    w[..digits.len()].copy_from_slice(&digits);
    let lo = (w[0] as u128) | ((w[1] as u128) << 64);
    let hi = (w[2] as u128) | ((w[3] as u128) << 64);
    let mag = U256::from_words(hi, lo).as_i256();
    Some(if sign == Sign::Minus { -mag } else { mag })
}

/// The `BigInt` value of an `I256`.
pub fn to_bigint(v: &I256) -> BigInt {
    let (hi, lo) = v.unsigned_abs().into_words();
    let mag = (BigUint::from(hi) << 128usize) | BigUint::from(lo);
    let sign = if v.is_negative() {
        Sign::Minus
    } else {
        Sign::Plus
    };
    BigInt::from_biguint(sign, mag)
}

/// The exponent `e` with `r.denom() == 2^e`, or `None` when the denominator is not a power of
/// two.
fn dyadic_exp(r: &Rational) -> Option<u32> {
    let d = r.denom();
    let tz = d.trailing_zeros().unwrap_or(0);
    (d.bits() == tz + 1).then_some(tz as u32)
}

impl DyadicVec {
    /// The vector over a shared exponent, or `None` if an entry is not dyadic or too large.
    pub fn from_rationals(v: &[Rational]) -> Option<DyadicVec> {
        let exps: Vec<u32> = v.iter().map(dyadic_exp).collect::<Option<_>>()?;
        let exp = exps.iter().copied().max().unwrap_or(0);
        let nums = v
            .iter()
            .zip(&exps)
            .map(|(r, &e)| {
                let n = from_bigint(r.numer())?;
                let shift = exp - e;
                (bits(&n) + shift <= MAX_BITS).then(|| n << shift)
            })
            .collect::<Option<_>>()?;
        Some(DyadicVec { nums, exp })
    }

    /// Entry `i` as a reduced rational.
    pub fn rational(&self, i: usize) -> Rational {
        to_rational(&self.nums[i], self.exp)
    }

    pub fn to_rationals(&self) -> Vec<Rational> {
        (0..self.nums.len()).map(|i| self.rational(i)).collect()
    }

    /// Removes the common power of two (keeps the numbers small; no gcd needed).
    pub fn normalise(&mut self) {
        let shift = common_twos(&self.nums).min(self.exp);
        if shift > 0 {
            for n in &mut self.nums {
                *n >>= shift;
            }
            self.exp -= shift;
        }
    }
}

/// The largest `k` with `2^k` dividing every entry (256 when all are zero).
pub fn common_twos(v: &[I256]) -> u32 {
    v.iter()
        .filter(|n| **n != I256::ZERO)
        .map(|n| n.trailing_zeros())
        .min()
        .unwrap_or(256)
}

/// `n / 2^e` as a reduced `Rational` (built without a gcd: only powers of two can cancel).
pub fn to_rational(n: &I256, e: u32) -> Rational {
    if *n == I256::ZERO {
        return Rational::zero();
    }
    let s = n.trailing_zeros().min(e);
    let num = to_bigint(&(*n >> s));
    let den = BigInt::from(1) << (e - s) as usize;
    Rational::new_raw(num, den)
}

impl DyadicLayer {
    /// The layer's weights as dyadics, or `None` when one is not dyadic or too large.
    pub fn new(w: &[Rational], b: &[Rational]) -> Option<DyadicLayer> {
        let mut w = DyadicVec::from_rationals(w)?;
        let mut b = DyadicVec::from_rationals(b)?;
        w.normalise();
        b.normalise();
        Some(DyadicLayer {
            w_bits: max_bits(&w.nums),
            b_bits: max_bits(&b.nums),
            w: w.nums,
            w_exp: w.exp,
            b: b.nums,
            b_exp: b.exp,
        })
    }

    /// `W v + b` for `v` whose entries have at most `v_bits` bits over `2^v_exp`, with
    /// `rows_of(o)` giving the `inputs` entries multiplied by row `o` of `W`: returns the
    /// numerators over the result's exponent, or `None` when the bound exceeds 254 bits.
    ///
    /// Written for both the forward pass (one column) and the affine map of a region
    /// (`cols` columns: input coefficients and the constant; the bias goes to the last one).
    pub fn affine(
        &self,
        inputs: usize,
        outputs: usize,
        v: &[I256],
        cols: usize,
        v_exp: u32,
        v_bits: u32,
    ) -> Option<(Vec<I256>, u32)> {
        let e = self.w_exp + v_exp;
        let acc_bits = self.w_bits + v_bits + log2_ceil(inputs);
        // Align the bias with the products: shift whichever has the smaller exponent.
        let (exp, acc_shift, b_shift) = if self.b_exp <= e {
            (e, 0, e - self.b_exp)
        } else {
            (self.b_exp, self.b_exp - e, 0)
        };
        let bound = (acc_bits + acc_shift).max(self.b_bits + b_shift) + 1;
        if bound > MAX_BITS {
            return None;
        }
        let mut out = vec![I256::ZERO; outputs * cols];
        for o in 0..outputs {
            let acc = &mut out[o * cols..(o + 1) * cols];
            for (i, w) in self.w[o * inputs..(o + 1) * inputs].iter().enumerate() {
                if *w == I256::ZERO {
                    continue;
                }
                for (a, x) in acc.iter_mut().zip(&v[i * cols..(i + 1) * cols]) {
                    if *x != I256::ZERO {
                        // Within the bound above: no overflow.
                        *a += *w * *x;
                    }
                }
            }
            if acc_shift > 0 {
                acc.iter_mut().for_each(|a| *a <<= acc_shift);
            }
            acc[cols - 1] += self.b[o] << b_shift;
        }
        Some((out, exp))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_traits::Signed;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn bigint_round_trip(hi in any::<i128>(), lo in any::<u64>(), shift in 0u32..100) {
            let v = (BigInt::from(hi) << 64usize) + BigInt::from(lo);
            let v = v << shift as usize;
            match from_bigint(&v) {
                Some(x) => prop_assert_eq!(to_bigint(&x), v),
                None => prop_assert!(v.bits() > MAX_BITS as u64),
            }
        }

        #[test]
        fn rationals_round_trip(vals in proptest::collection::vec(any::<f64>(), 0..8)) {
            let rs: Vec<Rational> = vals
                .iter()
                .filter_map(|&v| Rational::from_float(v))
                .filter(|r| r.numer().bits() < 200)
                .collect();
            if let Some(d) = DyadicVec::from_rationals(&rs) {
                prop_assert_eq!(d.to_rationals(), rs.clone());
                let mut n = d.clone();
                n.normalise();
                prop_assert_eq!(n.to_rationals(), rs);
            }
        }
    }

    #[test]
    fn non_dyadic_values_are_refused() {
        let third = Rational::new(1.into(), 3.into());
        assert!(DyadicVec::from_rationals(&[third]).is_none());
        let big = Rational::from_integer(BigInt::from(1) << 300usize);
        assert!(DyadicVec::from_rationals(&[big]).is_none());
        let ok = Rational::new(5.into(), 8.into());
        assert_eq!(
            DyadicVec::from_rationals(std::slice::from_ref(&ok))
                .unwrap()
                .to_rationals(),
            vec![ok]
        );
    }

    #[test]
    fn to_rational_is_reduced() {
        let r = to_rational(&I256::new(12), 4);
        assert_eq!(r, Rational::new(3.into(), 4.into()));
        assert_eq!(*r.denom(), BigInt::from(4));
        let r = to_rational(&I256::new(-7), 0);
        assert_eq!(r, Rational::from_integer((-7).into()));
        assert!(r.is_negative());
    }
}
