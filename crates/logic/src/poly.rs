//! Polynomial normal form over exact rationals.
//!
//! A [`Poly`] is a sparse sum of [`Monomial`]s with non-zero rational coefficients. Monomials map
//! [`Symbol`]s (variables `x` and constant symbols `A()`) to positive exponents; both maps are
//! ordered, so equal polynomials have equal representations (the normal form is canonical).
//!
//! Division: dividing by a non-zero *constant* multiplies by its inverse. A division by a
//! non-constant term is never rewritten as if the divisor's sign were known: [`Poly::from_term`]
//! rejects it with [`PolyError::NonConstantDivisor`], and
//! [`clear_atom`] turns an atom `p/q ~ r` into a formula with an explicit sign case split.

mod clear;
mod ratfn;
mod show;

pub use clear::{clear_atom, normalize_formula, Constraint};
pub use ratfn::RatFn;
pub use show::{show_rational, show_term};

use crate::ast::{Rational, Term};
use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, ToPrimitive, Zero};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::ops::{Add, Mul, Neg, Sub};

/// Largest natural exponent accepted when expanding `t^n`; larger ones are almost certainly
/// input errors and would make the expansion explode.
pub const MAX_EXPONENT: u32 = 4096;

/// The most monomials [`Poly::checked_pow`] may produce.
pub const MAX_EXPANSION_TERMS: u64 = 100_000;

/// An upper bound on the number of monomials of a `k`-term polynomial to the `n`:
/// `C(n+k-1, k-1)`, saturating.
fn expansion_bound(k: u64, n: u64) -> u64 {
    if k <= 1 || n == 0 {
        return 1;
    }
    // C(n+k-1, j) for j = 1..k-1, built incrementally: C(m, j) = C(m, j-1) * (m-j+1) / j.
    let m = n + k - 1;
    let mut c: u128 = 1;
    for j in 1..k {
        c = c * u128::from(m - j + 1) / u128::from(j);
        if c > u128::from(MAX_EXPANSION_TERMS) {
            return u64::MAX;
        }
    }
    c as u64
}

/// What a polynomial ranges over. `x` and `x()` are different symbols (as in KeYmaera X), with
/// different keys ([`Symbol::key`]) in valuations.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Symbol {
    /// A variable `x`, or a constant symbol written without parentheses.
    Var(String),
    /// A constant symbol written `A()` (a nullary function).
    Const(String),
}

impl Symbol {
    pub fn name(&self) -> &str {
        match self {
            Symbol::Var(n) | Symbol::Const(n) => n,
        }
    }
    pub fn to_term(&self) -> Term {
        match self {
            Symbol::Var(n) => Term::Var(n.clone()),
            Symbol::Const(n) => Term::FuncApp(n.clone(), Vec::new()),
        }
    }
    /// The valuation and SMT key ([`crate::symbols::Symbol::key`]): `x` for the variable, `x()`
    /// for the constant. Look values up by this, never by [`Symbol::name`], which is the same
    /// for both.
    pub fn key(&self) -> String {
        match self {
            Symbol::Var(n) => n.clone(),
            Symbol::Const(n) => crate::symbols::nullary_key(n),
        }
    }
}

impl fmt::Display for Symbol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Symbol::Var(n) => write!(f, "{n}"),
            Symbol::Const(n) => write!(f, "{n}()"),
        }
    }
}

/// A product of symbols with positive exponents; the empty product is 1.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Monomial(BTreeMap<Symbol, u32>);

impl Monomial {
    pub fn one() -> Monomial {
        Monomial(BTreeMap::new())
    }
    pub fn symbol(s: Symbol) -> Monomial {
        Monomial(BTreeMap::from([(s, 1)]))
    }
    /// The product of `s^e` over the pairs (repeated symbols multiply; `e = 0` is dropped).
    pub fn from_factors(factors: impl IntoIterator<Item = (Symbol, u32)>) -> Monomial {
        let mut m = BTreeMap::new();
        for (s, e) in factors {
            if e > 0 {
                *m.entry(s).or_insert(0) += e;
            }
        }
        Monomial(m)
    }
    /// Total degree.
    pub fn degree(&self) -> u32 {
        self.0.values().sum()
    }
    /// The exponent of `s` (0 if absent).
    pub fn exponent(&self, s: &Symbol) -> u32 {
        self.0.get(s).copied().unwrap_or(0)
    }
    pub fn is_one(&self) -> bool {
        self.0.is_empty()
    }
    /// `(symbol, exponent)` pairs in symbol order.
    pub fn factors(&self) -> impl Iterator<Item = (&Symbol, u32)> {
        self.0.iter().map(|(s, e)| (s, *e))
    }
    pub fn mul(&self, o: &Monomial) -> Monomial {
        let mut m = self.0.clone();
        for (s, e) in &o.0 {
            *m.entry(s.clone()).or_insert(0) += e;
        }
        Monomial(m)
    }
    fn to_term(&self) -> Term {
        let mut factors = self.0.iter().map(|(s, &e)| {
            if e == 1 {
                s.to_term()
            } else {
                Term::Pow(Box::new(s.to_term()), Box::new(Term::int(i64::from(e))))
            }
        });
        match factors.next() {
            None => Term::int(1),
            Some(first) => factors.fold(first, |acc, f| Term::Mul(Box::new(acc), Box::new(f))),
        }
    }
}

impl fmt::Display for Monomial {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return write!(f, "1");
        }
        let parts: Vec<String> = self
            .0
            .iter()
            .map(|(s, &e)| {
                if e == 1 {
                    s.to_string()
                } else {
                    format!("{s}^{e}")
                }
            })
            .collect();
        write!(f, "{}", parts.join("*"))
    }
}

/// Why a term has no polynomial normal form.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PolyError {
    /// `term` divides by `divisor`, which is not a constant; its sign is unknown.
    #[error("division by the non-constant term `{}` in `{}` (its sign is unknown; clear the denominator with a sign case split)", show_term(.divisor), show_term(.term))]
    NonConstantDivisor { divisor: Box<Term>, term: Box<Term> },
    /// A division by a term that is the constant 0.
    #[error("division by zero in `{}`", show_term(.0))]
    DivisionByZero(Box<Term>),
    /// An exponent that is not a natural number (after evaluating it as a constant).
    #[error("exponent in `{}` is not a natural number", show_term(.0))]
    NonNaturalExponent(Box<Term>),
    /// An exponent larger than [`MAX_EXPONENT`].
    #[error("exponent in `{}` is larger than {MAX_EXPONENT}", show_term(.0))]
    ExponentTooLarge(Box<Term>),
    /// A construct that is not polynomial arithmetic (function application, differential, dot).
    #[error("`{}` is not a polynomial term", show_term(.0))]
    NotPolynomial(Box<Term>),
    /// A formula construct that has no arithmetic normal form (modality, predicate, ...).
    #[error("{0} cannot be normalised to polynomial atoms")]
    NotArithmetic(String),
}

/// A polynomial with rational coefficients in canonical sparse form (no zero coefficients).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Default)]
pub struct Poly {
    terms: BTreeMap<Monomial, Rational>,
}

impl Poly {
    pub fn zero() -> Poly {
        Poly::default()
    }
    pub fn one() -> Poly {
        Poly::constant(Rational::one())
    }
    pub fn constant(c: Rational) -> Poly {
        let mut p = Poly::zero();
        if !c.is_zero() {
            p.terms.insert(Monomial::one(), c);
        }
        p
    }
    pub fn integer(n: i64) -> Poly {
        Poly::constant(Rational::from_integer(BigInt::from(n)))
    }
    pub fn symbol(s: Symbol) -> Poly {
        Poly {
            terms: BTreeMap::from([(Monomial::symbol(s), Rational::one())]),
        }
    }
    /// The variable `x`.
    pub fn var(name: &str) -> Poly {
        Poly::symbol(Symbol::Var(name.to_string()))
    }

    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    /// The value if the polynomial is constant.
    pub fn as_constant(&self) -> Option<Rational> {
        match self.terms.len() {
            0 => Some(Rational::zero()),
            1 => self.terms.get(&Monomial::one()).cloned(),
            _ => None,
        }
    }

    /// `(monomial, coefficient)` pairs in canonical order.
    pub fn terms(&self) -> impl Iterator<Item = (&Monomial, &Rational)> {
        self.terms.iter()
    }

    /// The coefficient of `m` (0 if absent).
    pub fn coefficient(&self, m: &Monomial) -> Rational {
        self.terms.get(m).cloned().unwrap_or_else(Rational::zero)
    }

    /// Total degree; the zero polynomial has degree 0.
    pub fn degree(&self) -> u32 {
        self.terms.keys().map(Monomial::degree).max().unwrap_or(0)
    }

    /// The symbols that occur.
    pub fn symbols(&self) -> BTreeSet<Symbol> {
        self.terms
            .keys()
            .flat_map(|m| m.0.keys().cloned())
            .collect()
    }

    fn add_term(&mut self, m: Monomial, c: Rational) {
        if c.is_zero() {
            return;
        }
        use std::collections::btree_map::Entry;
        match self.terms.entry(m) {
            Entry::Vacant(v) => {
                v.insert(c);
            }
            Entry::Occupied(mut o) => {
                *o.get_mut() += c;
                if o.get().is_zero() {
                    o.remove();
                }
            }
        }
    }

    pub fn scale(&self, c: &Rational) -> Poly {
        if c.is_zero() {
            return Poly::zero();
        }
        Poly {
            terms: self.terms.iter().map(|(m, k)| (m.clone(), k * c)).collect(),
        }
    }

    /// `self^n` by repeated squaring.
    pub fn pow(&self, n: u32) -> Poly {
        let mut result = Poly::one();
        let mut base = self.clone();
        let mut e = n;
        while e > 0 {
            if e & 1 == 1 {
                result = &result * &base;
            }
            e >>= 1;
            if e > 0 {
                base = &base * &base;
            }
        }
        result
    }

    /// `self^n`, refused when the expansion could have more than [`MAX_EXPANSION_TERMS`]
    /// monomials (a `k`-term polynomial to the `n` has at most `C(n+k-1, k-1)`).
    pub fn checked_pow(&self, n: u32, at: &Term) -> Result<Poly, PolyError> {
        if expansion_bound(self.terms.len() as u64, u64::from(n)) > MAX_EXPANSION_TERMS {
            return Err(PolyError::ExponentTooLarge(Box::new(at.clone())));
        }
        Ok(self.pow(n))
    }

    /// The affine form `c0 + sum ci*xi` when the degree is at most 1.
    pub fn as_affine(&self) -> Option<Affine> {
        let mut coefficients = BTreeMap::new();
        let mut constant = Rational::zero();
        for (m, c) in &self.terms {
            match m.degree() {
                0 => constant = c.clone(),
                1 => {
                    let (s, _) = m.0.iter().next()?;
                    coefficients.insert(s.clone(), c.clone());
                }
                _ => return None,
            }
        }
        Some(Affine {
            coefficients,
            constant,
        })
    }

    /// The exact value under a valuation of symbol names.
    pub fn eval<F>(&self, value: F) -> Option<Rational>
    where
        F: Fn(&Symbol) -> Option<Rational>,
    {
        let mut sum = Rational::zero();
        for (m, c) in &self.terms {
            let mut prod = c.clone();
            for (s, &e) in &m.0 {
                let v = value(s)?;
                prod *= pow_rational(&v, e);
            }
            sum += prod;
        }
        Some(sum)
    }

    /// The normal form of an arithmetic term. `x` and `A()` become symbols; division only by
    /// non-zero constants; exponents must be constant natural numbers.
    pub fn from_term(t: &Term) -> Result<Poly, PolyError> {
        Ok(match t {
            Term::Number(r) => Poly::constant(r.clone()),
            Term::Var(x) => Poly::symbol(Symbol::Var(x.clone())),
            // An interpreted constant (`kyx.math.pi()`) is not a free symbol: not polynomial.
            Term::FuncApp(f, args)
                if args.is_empty() && crate::symbols::interpreted(f).is_none() =>
            {
                Poly::symbol(Symbol::Const(f.clone()))
            }
            Term::Neg(a) => -Poly::from_term(a)?,
            Term::Add(a, b) => Poly::from_term(a)? + Poly::from_term(b)?,
            Term::Sub(a, b) => Poly::from_term(a)? - Poly::from_term(b)?,
            Term::Mul(a, b) => &Poly::from_term(a)? * &Poly::from_term(b)?,
            Term::Div(a, b) => {
                let divisor = Poly::from_term(b)?;
                let Some(c) = divisor.as_constant() else {
                    return Err(PolyError::NonConstantDivisor {
                        divisor: b.clone(),
                        term: Box::new(t.clone()),
                    });
                };
                if c.is_zero() {
                    return Err(PolyError::DivisionByZero(Box::new(t.clone())));
                }
                Poly::from_term(a)?.scale(&c.recip())
            }
            Term::Pow(a, e) => {
                let base = Poly::from_term(a)?;
                match integer_exponent(e, t)? {
                    n if n >= 0 => base.checked_pow(n as u32, t)?,
                    n => {
                        // A negative exponent divides: only a non-zero constant base is allowed.
                        let Some(c) = base.as_constant() else {
                            return Err(PolyError::NonConstantDivisor {
                                divisor: a.clone(),
                                term: Box::new(t.clone()),
                            });
                        };
                        if c.is_zero() {
                            return Err(PolyError::DivisionByZero(Box::new(t.clone())));
                        }
                        Poly::constant(pow_rational(&c.recip(), n.unsigned_abs() as u32))
                    }
                }
            }
            Term::FuncApp(..)
            | Term::DiffSymbol(_)
            | Term::Dot(_)
            | Term::Differential(_)
            | Term::Pair(..) => return Err(PolyError::NotPolynomial(Box::new(t.clone()))),
        })
    }

    /// A term for this polynomial: monomials by descending degree, then canonical order;
    /// negative coefficients become subtraction. Non-decimal rationals print as `p/q`.
    pub fn to_term(&self) -> Term {
        let mut ordered: Vec<(&Monomial, &Rational)> = self.terms.iter().collect();
        ordered.sort_by(|a, b| b.0.degree().cmp(&a.0.degree()).then(a.0.cmp(b.0)));
        let mut acc: Option<Term> = None;
        for (m, c) in ordered {
            let magnitude = monomial_term(m, &c.abs());
            acc = Some(match acc {
                None if c.is_negative() => Term::Neg(Box::new(magnitude)),
                None => magnitude,
                Some(a) if c.is_negative() => Term::Sub(Box::new(a), Box::new(magnitude)),
                Some(a) => Term::Add(Box::new(a), Box::new(magnitude)),
            });
        }
        acc.unwrap_or_else(|| Term::int(0))
    }
}

/// `c * m` for `c > 0`.
fn monomial_term(m: &Monomial, c: &Rational) -> Term {
    if m.is_one() {
        return rational_term(c);
    }
    if c.is_one() {
        m.to_term()
    } else {
        Term::Mul(Box::new(rational_term(c)), Box::new(m.to_term()))
    }
}

/// A term for a rational: a literal when it has a finite decimal expansion (so a printer can
/// write it exactly as a decimal), otherwise the quotient `p/q` of two integer literals.
pub fn rational_term(c: &Rational) -> Term {
    let negative = c.is_negative();
    let a = c.abs();
    let t = if has_finite_decimal(a.denom()) {
        Term::Number(a)
    } else {
        Term::Div(
            Box::new(Term::Number(Rational::from_integer(a.numer().clone()))),
            Box::new(Term::Number(Rational::from_integer(a.denom().clone()))),
        )
    };
    if negative {
        Term::Neg(Box::new(t))
    } else {
        t
    }
}

fn has_finite_decimal(d: &BigInt) -> bool {
    let mut d = d.clone();
    for p in [2, 5] {
        let p = BigInt::from(p);
        while !d.is_zero() && d.is_multiple_of(&p) {
            d /= &p;
        }
    }
    d.is_one()
}

/// `r^n` for a natural `n` (`0^0 = 1`).
pub fn pow_rational(r: &Rational, n: u32) -> Rational {
    num_traits::pow::pow(r.clone(), n as usize)
}

/// Evaluates an exponent term to an integer in `[-MAX_EXPONENT, MAX_EXPONENT]`.
fn integer_exponent(e: &Term, whole: &Term) -> Result<i64, PolyError> {
    let p =
        Poly::from_term(e).map_err(|_| PolyError::NonNaturalExponent(Box::new(whole.clone())))?;
    let c = p
        .as_constant()
        .ok_or_else(|| PolyError::NonNaturalExponent(Box::new(whole.clone())))?;
    if !c.is_integer() {
        return Err(PolyError::NonNaturalExponent(Box::new(whole.clone())));
    }
    let n = c
        .to_integer()
        .to_i64()
        .filter(|n| n.unsigned_abs() <= u64::from(MAX_EXPONENT))
        .ok_or_else(|| PolyError::ExponentTooLarge(Box::new(whole.clone())))?;
    Ok(n)
}

/// `constant + sum coefficients[s] * s`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Affine {
    pub coefficients: BTreeMap<Symbol, Rational>,
    pub constant: Rational,
}

impl fmt::Display for Poly {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", show_term(&self.to_term()))
    }
}

impl Add for &Poly {
    type Output = Poly;
    fn add(self, o: &Poly) -> Poly {
        let mut r = self.clone();
        for (m, c) in &o.terms {
            r.add_term(m.clone(), c.clone());
        }
        r
    }
}

impl Add for Poly {
    type Output = Poly;
    fn add(mut self, o: Poly) -> Poly {
        for (m, c) in o.terms {
            self.add_term(m, c);
        }
        self
    }
}

impl Neg for Poly {
    type Output = Poly;
    fn neg(mut self) -> Poly {
        for c in self.terms.values_mut() {
            *c = -c.clone();
        }
        self
    }
}

impl Neg for &Poly {
    type Output = Poly;
    fn neg(self) -> Poly {
        -self.clone()
    }
}

impl Sub for &Poly {
    type Output = Poly;
    fn sub(self, o: &Poly) -> Poly {
        self + &(-o)
    }
}

impl Sub for Poly {
    type Output = Poly;
    fn sub(self, o: Poly) -> Poly {
        self + (-o)
    }
}

impl Mul for &Poly {
    type Output = Poly;
    fn mul(self, o: &Poly) -> Poly {
        let mut r = Poly::zero();
        for (m1, c1) in &self.terms {
            for (m2, c2) in &o.terms {
                r.add_term(m1.mul(m2), c1 * c2);
            }
        }
        r
    }
}

impl Mul for Poly {
    type Output = Poly;
    fn mul(self, o: Poly) -> Poly {
        &self * &o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x() -> Poly {
        Poly::var("x")
    }
    fn y() -> Poly {
        Poly::var("y")
    }

    #[test]
    fn binomial_square() {
        let p = (x() + y()).pow(2);
        let expected = x().pow(2) + Poly::integer(2) * x() * y() + y().pow(2);
        assert_eq!(p, expected);
        assert_eq!(p.degree(), 2);
    }

    #[test]
    fn cancellation_gives_zero() {
        let p = &(x() + y()) - &(y() + x());
        assert!(p.is_zero());
        assert_eq!(p.to_term(), Term::int(0));
    }

    #[test]
    fn var_and_const_symbol_differ() {
        let a = Poly::from_term(&Term::Var("A".into())).unwrap();
        let b = Poly::from_term(&Term::FuncApp("A".into(), vec![])).unwrap();
        assert_ne!(a, b);
        assert!((a.clone() - a).is_zero());
    }

    #[test]
    fn division_by_constant_and_non_constant() {
        let t = Term::Div(Box::new(Term::var("x")), Box::new(Term::int(4)));
        let p = Poly::from_term(&t).unwrap();
        assert_eq!(
            p.coefficient(&Monomial::symbol(Symbol::Var("x".into()))),
            Rational::new(1.into(), 4.into())
        );
        let t = Term::Div(Box::new(Term::int(1)), Box::new(Term::var("x")));
        match Poly::from_term(&t) {
            Err(PolyError::NonConstantDivisor { divisor, .. }) => {
                assert_eq!(*divisor, Term::var("x"))
            }
            other => panic!("expected NonConstantDivisor, got {other:?}"),
        }
        let t = Term::Div(
            Box::new(Term::int(1)),
            Box::new(Term::Sub(
                Box::new(Term::var("x")),
                Box::new(Term::var("x")),
            )),
        );
        assert!(matches!(
            Poly::from_term(&t),
            Err(PolyError::DivisionByZero(_))
        ));
    }

    #[test]
    fn expansion_size_is_bounded() {
        assert_eq!(expansion_bound(2, 3), 4); // (a+b)^3 has 4 monomials
        assert_eq!(expansion_bound(3, 2), 6); // (a+b+c)^2 has 6
        let sum = Term::Add(
            Box::new(Term::Add(
                Box::new(Term::var("a")),
                Box::new(Term::var("b")),
            )),
            Box::new(Term::Add(
                Box::new(Term::var("c")),
                Box::new(Term::var("d")),
            )),
        );
        let huge = Term::Pow(Box::new(sum.clone()), Box::new(Term::int(4000)));
        assert!(matches!(
            Poly::from_term(&huge),
            Err(PolyError::ExponentTooLarge(_))
        ));
        let ok = Term::Pow(Box::new(sum), Box::new(Term::int(4)));
        assert_eq!(Poly::from_term(&ok).unwrap().terms().count(), 35);
    }

    #[test]
    fn affine_extraction() {
        let p = Poly::integer(3) * x() - y() + Poly::integer(7);
        let a = p.as_affine().unwrap();
        assert_eq!(a.constant, Rational::from_integer(7.into()));
        assert_eq!(
            a.coefficients[&Symbol::Var("y".into())],
            Rational::from_integer((-1).into())
        );
        assert!(x().pow(2).as_affine().is_none());
    }

    #[test]
    fn rational_literals_in_to_term() {
        let third = Rational::new(1.into(), 3.into());
        assert!(matches!(rational_term(&third), Term::Div(..)));
        let tenth = Rational::new(1.into(), 10.into());
        assert_eq!(rational_term(&tenth), Term::Number(tenth));
    }
}
