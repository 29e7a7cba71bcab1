//! Rational functions `num / den` together with the divisors that must not vanish.

use super::{integer_exponent, Poly, PolyError, Symbol};
use crate::ast::{Rational, Term};
use num_traits::{One, Zero};

/// A term as a quotient of polynomials. Wherever every polynomial in `nonzero` is non-zero, the
/// term is defined and equals `num / den`; where one of them vanishes, the term divides by zero.
/// `den` is a product of members of `nonzero` (so `den != 0` there), and it is the constant 1
/// when the term has no non-constant divisor. No cancellation is attempted: `x/x` stays `x/x`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RatFn {
    pub num: Poly,
    pub den: Poly,
    pub nonzero: Vec<Poly>,
}

impl RatFn {
    pub fn poly(p: Poly) -> RatFn {
        RatFn {
            num: p,
            den: Poly::one(),
            nonzero: Vec::new(),
        }
    }

    /// `Some(p)` when the denominator is 1 and no divisor condition remains.
    pub fn as_poly(&self) -> Option<&Poly> {
        (self.den.as_constant() == Some(Rational::one()) && self.nonzero.is_empty())
            .then_some(&self.num)
    }

    fn merge_conditions(a: &[Poly], b: &[Poly]) -> Vec<Poly> {
        let mut out = a.to_vec();
        for p in b {
            if !out.contains(p) {
                out.push(p.clone());
            }
        }
        out
    }

    /// Folds a constant denominator into the numerator.
    fn normalised(mut self) -> RatFn {
        if let Some(c) = self.den.as_constant() {
            if !c.is_one() && !c.is_zero() {
                self.num = self.num.scale(&c.recip());
                self.den = Poly::one();
            }
        }
        self
    }

    fn negate(self) -> RatFn {
        RatFn {
            num: -self.num,
            ..self
        }
    }

    fn plus(self, o: RatFn) -> RatFn {
        let nonzero = Self::merge_conditions(&self.nonzero, &o.nonzero);
        if self.den == o.den {
            return RatFn {
                num: self.num + o.num,
                den: self.den,
                nonzero,
            };
        }
        RatFn {
            num: &self.num * &o.den + &o.num * &self.den,
            den: &self.den * &o.den,
            nonzero,
        }
        .normalised()
    }

    fn times(self, o: RatFn) -> RatFn {
        RatFn {
            num: &self.num * &o.num,
            den: &self.den * &o.den,
            nonzero: Self::merge_conditions(&self.nonzero, &o.nonzero),
        }
        .normalised()
    }

    /// `self / o`; `whole` is the division term, for the error message.
    pub fn div(self, o: RatFn, whole: &Term) -> Result<RatFn, PolyError> {
        let mut nonzero = Self::merge_conditions(&self.nonzero, &o.nonzero);
        match o.num.as_constant() {
            Some(c) if c.is_zero() => {
                return Err(PolyError::DivisionByZero(Box::new(whole.clone())))
            }
            Some(_) => {}
            None => {
                if !nonzero.contains(&o.num) {
                    nonzero.push(o.num.clone());
                }
            }
        }
        Ok(RatFn {
            num: &self.num * &o.den,
            den: &self.den * &o.num,
            nonzero,
        }
        .normalised())
    }

    pub fn pow(self, n: i64, whole: &Term) -> Result<RatFn, PolyError> {
        let m = n.unsigned_abs() as u32;
        let p = RatFn {
            num: self.num.checked_pow(m, whole)?,
            den: self.den.checked_pow(m, whole)?,
            nonzero: self.nonzero,
        };
        if n >= 0 {
            Ok(p)
        } else {
            RatFn::poly(Poly::one()).div(p, whole)
        }
    }

    /// The rational-function form of any arithmetic term (divisions by anything allowed).
    pub fn from_term(t: &Term) -> Result<RatFn, PolyError> {
        Ok(match t {
            Term::Number(r) => RatFn::poly(Poly::constant(r.clone())),
            Term::Var(x) => RatFn::poly(Poly::symbol(Symbol::Var(x.clone()))),
            Term::FuncApp(f, args) if args.is_empty() => {
                RatFn::poly(Poly::symbol(Symbol::Const(f.clone())))
            }
            Term::Neg(a) => -RatFn::from_term(a)?,
            Term::Add(a, b) => RatFn::from_term(a)? + RatFn::from_term(b)?,
            Term::Sub(a, b) => RatFn::from_term(a)? - RatFn::from_term(b)?,
            Term::Mul(a, b) => RatFn::from_term(a)? * RatFn::from_term(b)?,
            Term::Div(a, b) => RatFn::from_term(a)?.div(RatFn::from_term(b)?, t)?,
            Term::Pow(a, e) => RatFn::from_term(a)?.pow(integer_exponent(e, t)?, t)?,
            _ => return Err(PolyError::NotPolynomial(Box::new(t.clone()))),
        })
    }
}

impl std::ops::Neg for RatFn {
    type Output = RatFn;
    fn neg(self) -> RatFn {
        self.negate()
    }
}

impl std::ops::Add for RatFn {
    type Output = RatFn;
    fn add(self, o: RatFn) -> RatFn {
        self.plus(o)
    }
}

impl std::ops::Sub for RatFn {
    type Output = RatFn;
    fn sub(self, o: RatFn) -> RatFn {
        self.plus(o.negate())
    }
}

impl std::ops::Mul for RatFn {
    type Output = RatFn;
    fn mul(self, o: RatFn) -> RatFn {
        self.times(o)
    }
}
