//! Decimal literals with an exponent (`12`, `1.5`, `.5`, `2.`, `1e-3`, `2.5E2`), read exactly:
//! the one reader behind NCubeV's formula, fixed and mapping files and VNN-LIB. (`.kyx` follows
//! KeYmaera X, which has no exponent notation; its lexer names that rule when it sees one.)
//!
//! The rule for every specification reader: a literal is an exact rational whose magnitude is at
//! most `f64::MAX` (about 1.8e308). The verifier's float stages (bounds, LPs) take every constant
//! as a double, so a larger one would silently become an infinite bound; it is refused instead,
//! with the reason. Exponents beyond ±400 are refused before they are expanded (`1e999999999`
//! would otherwise build a billion-digit integer); a tiny nonzero literal such as `1e-400` is
//! refused too (it lies below the smallest double, 4.9e-324), so no constant changes its value
//! on the way into a float.

use crate::Rational;
use num_bigint::BigInt;
use num_traits::{One, Pow, Signed, Zero};

/// Why a literal was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DecimalError {
    #[error("malformed number")]
    Malformed,
    #[error("number with more than {MAX_DIGITS} digits")]
    TooLong,
    #[error("number out of range: its magnitude must be at most 1.8e308 (the largest finite double) and, unless zero, at least 4.9e-324 (the smallest)")]
    OutOfRange,
}

/// Largest exponent magnitude read at all (beyond it the literal is out of range whatever its
/// digits, up to a mantissa of 90 digits; longer mantissas are checked exactly after expansion).
const MAX_EXPONENT: i64 = 400;

/// Longest mantissa read (the digits are accumulated into a big integer, quadratic in their
/// number; no specification writes more than a few dozen).
pub const MAX_DIGITS: usize = 10_000;

/// Reads an unsigned decimal literal at the start of `s`; returns it and its length in bytes.
/// A literal directly followed by a letter or `_` (`1x`) is malformed.
pub fn read(s: &str) -> Result<(Rational, usize), DecimalError> {
    let b = s.as_bytes();
    let mut i = 0;
    let mut mantissa = BigInt::zero();
    let mut digits = 0;
    let mut frac_digits: i64 = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        if digits < MAX_DIGITS {
            mantissa = mantissa * 10 + (b[i] - b'0');
        }
        i += 1;
        digits += 1;
    }
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            if digits < MAX_DIGITS {
                mantissa = mantissa * 10 + (b[i] - b'0');
            }
            i += 1;
            digits += 1;
            frac_digits += 1;
        }
    }
    if digits == 0 {
        return Err(DecimalError::Malformed);
    }
    if digits > MAX_DIGITS {
        return Err(DecimalError::TooLong);
    }
    let mut exp: i64 = 0;
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        let negative = j < b.len() && b[j] == b'-';
        if j < b.len() && (b[j] == b'-' || b[j] == b'+') {
            j += 1;
        }
        let start = j;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        if j == start {
            return Err(DecimalError::Malformed);
        }
        let e: i64 = s[start..j].parse().unwrap_or(i64::MAX);
        if e > MAX_EXPONENT {
            return if mantissa.is_zero() {
                Ok((Rational::zero(), j))
            } else {
                Err(DecimalError::OutOfRange)
            };
        }
        exp = if negative { -e } else { e };
        i = j;
    }
    if i < b.len() && (b[i].is_ascii_alphabetic() || b[i] == b'_') {
        return Err(DecimalError::Malformed);
    }
    let scale = exp - frac_digits;
    let ten = BigInt::from(10);
    let r = if scale >= 0 {
        Rational::from_integer(mantissa * Pow::pow(&ten, scale as u64))
    } else {
        Rational::new(mantissa, Pow::pow(&ten, (-scale) as u64))
    };
    check_range(&r)?;
    Ok((r, i))
}

/// Reads a whole string as a decimal literal with an optional sign (`-0.25`, `+2E4`).
pub fn parse_signed(s: &str) -> Result<Rational, DecimalError> {
    let (neg, body) = match s.as_bytes().first() {
        Some(b'-') => (true, &s[1..]),
        Some(b'+') => (false, &s[1..]),
        _ => (false, s),
    };
    let (r, len) = read(body)?;
    if len != body.len() {
        return Err(DecimalError::Malformed);
    }
    Ok(if neg { -r } else { r })
}

/// Magnitude within the finite doubles (zero, or between the smallest subnormal and `f64::MAX`).
fn check_range(r: &Rational) -> Result<(), DecimalError> {
    if r.is_zero() {
        return Ok(());
    }
    // f64::MAX = 2^1024 - 2^971 and the smallest subnormal 2^-1074, exactly; built once, not
    // per literal.
    static BOUNDS: std::sync::OnceLock<(Rational, Rational)> = std::sync::OnceLock::new();
    let (max, min) = BOUNDS.get_or_init(|| {
        let p2 = |n: u32| Pow::pow(BigInt::from(2), n);
        (
            Rational::from_integer(p2(1024) - p2(971)),
            Rational::new(BigInt::from(1), p2(1074)),
        )
    });
    let a = r.abs();
    if a > *max || a < *min {
        Err(DecimalError::OutOfRange)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(s: &str) -> Rational {
        s.parse().unwrap()
    }

    #[test]
    fn literals_are_exact() {
        assert_eq!(read("0.1 ").unwrap(), (q("1/10"), 3));
        assert_eq!(read("1e-3").unwrap().0, q("1/1000"));
        assert_eq!(read("2.5E2").unwrap().0, q("250"));
        assert_eq!(read(".5").unwrap().0, q("1/2"));
        assert_eq!(read("2.").unwrap().0, q("2"));
        assert_eq!(parse_signed("-0.25").unwrap(), q("-1/4"));
        assert_eq!(parse_signed("+2E2").unwrap(), q("200"));
        for bad in ["1x", ".", "1e", "x1", "-", "1e+", ""] {
            assert_eq!(parse_signed(bad), Err(DecimalError::Malformed), "{bad}");
        }
    }

    #[test]
    fn the_range_is_that_of_finite_doubles() {
        // f64::MAX itself (printed exactly by Rust's shortest round-trip form) is accepted, and
        // every literal read agrees with the double nearest to it.
        assert!(parse_signed("1.7976931348623157e308").is_ok());
        assert!(parse_signed("1e308").is_ok());
        assert!(parse_signed("5e-324").is_ok());
        for big in [
            "1.8e308",
            "1e309",
            "-1e400",
            "1e999999999",
            "99999999999e999999999",
        ] {
            assert_eq!(parse_signed(big), Err(DecimalError::OutOfRange), "{big}");
        }
        for tiny in ["1e-400", "2e-324"] {
            assert_eq!(parse_signed(tiny), Err(DecimalError::OutOfRange), "{tiny}");
        }
        assert_eq!(
            parse_signed(&"1".repeat(MAX_DIGITS + 1)),
            Err(DecimalError::TooLong)
        );
        // Zero with any exponent is zero.
        assert_eq!(parse_signed("0e999999").unwrap(), q("0"));
    }
}

/// The exact text of a rational, the one form every JSON output writes numbers in: an integer
/// (`5`, `-2`), a finite decimal where there is one (`0.3`, `-1.25`), else `p/q` (`-1/3`).
/// [`parse_exact_text`] reads it back to the same value.
pub fn exact_text(r: &Rational) -> String {
    if r.denom().is_one() {
        return r.numer().to_string();
    }
    finite_decimal(r).unwrap_or_else(|| format!("{}/{}", r.numer(), r.denom()))
}

/// `r` as a finite decimal, if its reduced denominator has no prime factors but 2 and 5.
fn finite_decimal(r: &Rational) -> Option<String> {
    use num_integer::Integer;
    let mut den = r.denom().clone();
    let (mut twos, mut fives) = (0u32, 0u32);
    while den.is_even() {
        den /= 2;
        twos += 1;
    }
    while (&den % 5u32) == BigInt::from(0) {
        den /= 5;
        fives += 1;
    }
    if !den.is_one() {
        return None;
    }
    let digits = twos.max(fives);
    let scaled = (r.abs() * Rational::from_integer(BigInt::from(10).pow(digits))).to_integer();
    let s = format!(
        "{:0>width$}",
        scaled.to_string(),
        width = digits as usize + 1
    );
    let (int, frac) = s.split_at(s.len() - digits as usize);
    let sign = if r.is_negative() { "-" } else { "" };
    Some(format!("{sign}{int}.{frac}"))
}

/// Reads what [`exact_text`] writes: `-?digits(.digits)?` or `-?p/q`, exactly, with at most
/// [`MAX_DIGITS`] digits and no range limit (an AST number may be any rational).
pub fn parse_exact_text(s: &str) -> Result<Rational, DecimalError> {
    if s.contains('/') {
        return parse_fraction(s);
    }
    let body = s.strip_prefix('-').unwrap_or(s);
    let (int, frac) = body.split_once('.').unwrap_or((body, ""));
    let all_digits = |t: &str| t.bytes().all(|b| b.is_ascii_digit());
    if int.is_empty()
        || !all_digits(int)
        || !all_digits(frac)
        || (body.contains('.') && frac.is_empty())
    {
        return Err(DecimalError::Malformed);
    }
    if int.len() + frac.len() > MAX_DIGITS {
        return Err(DecimalError::TooLong);
    }
    let mantissa: BigInt = format!("{int}{frac}")
        .parse()
        .map_err(|_| DecimalError::Malformed)?;
    let r = Rational::new(mantissa, Pow::pow(&BigInt::from(10), frac.len() as u64));
    Ok(if s.starts_with('-') { -r } else { r })
}

/// Serde for exact numbers as [`exact_text`] strings (`#[serde(with = "crate::decimal::serde_exact")]`),
/// so that JSON readers see `"1/3"`, not a big integer's limb arrays.
pub mod serde_exact {
    use super::{exact_text, parse_exact_text};
    use crate::Rational;

    pub fn serialize<S: serde::Serializer>(r: &Rational, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&exact_text(r))
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Rational, D::Error> {
        let text = <std::borrow::Cow<'de, str> as serde::Deserialize>::deserialize(d)?;
        parse_exact_text(&text)
            .map_err(|e| serde::de::Error::custom(format!("number `{text}`: {e}")))
    }
}

#[cfg(test)]
mod exact_text_tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn exact_text_is_integer_decimal_or_fraction() {
        let q = |p: i64, d: i64| Rational::new(p.into(), d.into());
        assert_eq!(exact_text(&q(5, 1)), "5");
        assert_eq!(exact_text(&q(-3, 10)), "-0.3");
        assert_eq!(exact_text(&q(1, 3)), "1/3");
        assert_eq!(exact_text(&q(-7, 6)), "-7/6");
        assert_eq!(exact_text(&q(1, 40)), "0.025");
        for bad in [
            "", "-", "1.", ".5", "1/0", "1e3", "+1", "0x1", "1.2.3", "- 1",
        ] {
            assert!(parse_exact_text(bad).is_err(), "{bad}");
        }
    }

    proptest! {
        #[test]
        fn exact_text_reads_back_to_the_same_value(p in any::<i64>(), d in 1i64..=i64::MAX, k in 0u32..40) {
            let r = Rational::new(p.into(), BigInt::from(d) * BigInt::from(10).pow(k));
            prop_assert_eq!(parse_exact_text(&exact_text(&r)).unwrap(), r);
        }
    }
}

/// An exact fraction `p/q` or integer `p` (optionally `-`), the form the verifiers print exact
/// values in (`Rational`'s `Display`), with at most [`MAX_DIGITS`] digits in each part (a
/// megabyte of digits would otherwise take quadratic time to convert). No range limit: an exact
/// witness may be any rational.
pub fn parse_fraction(s: &str) -> Result<Rational, DecimalError> {
    let body = s.strip_prefix('-').unwrap_or(s);
    let (p, q) = match body.split_once('/') {
        Some((p, q)) => (p, Some(q)),
        None => (body, None),
    };
    let digits = |t: &str| -> Result<BigInt, DecimalError> {
        if t.is_empty() || !t.bytes().all(|b| b.is_ascii_digit()) {
            return Err(DecimalError::Malformed);
        }
        if t.len() > MAX_DIGITS {
            return Err(DecimalError::TooLong);
        }
        t.parse().map_err(|_| DecimalError::Malformed)
    };
    let p = digits(p)?;
    let q = match q {
        Some(q) => digits(q)?,
        None => BigInt::from(1),
    };
    if q.is_zero() {
        return Err(DecimalError::Malformed);
    }
    let r = Rational::new(p, q);
    Ok(if s.starts_with('-') { -r } else { r })
}

#[cfg(test)]
mod fraction_tests {
    use super::*;

    #[test]
    fn fractions_read_exactly_and_refuse_what_is_not_one() {
        assert_eq!(
            parse_fraction("-3/6").unwrap(),
            Rational::new((-1).into(), 2.into())
        );
        assert_eq!(
            parse_fraction("7").unwrap(),
            Rational::from_integer(7.into())
        );
        for bad in [
            "", "-", "1/", "/2", "1/0", "1.5", "1e3", "+1", "1/-2", "--1", " 1",
        ] {
            assert!(parse_fraction(bad).is_err(), "{bad:?}");
        }
        let long = "9".repeat(MAX_DIGITS + 1);
        assert_eq!(parse_fraction(&long), Err(DecimalError::TooLong));
        // Every printed rational reads back as itself.
        for (p, q) in [(0i64, 1i64), (-5, 3), (12345678901234, 977), (1, 1 << 40)] {
            let r = Rational::new(p.into(), q.into());
            assert_eq!(parse_fraction(&r.to_string()).unwrap(), r);
        }
    }
}
