//! Evaluation of terms and formulas under a valuation: in `f64`, in exact rationals, and in
//! outward-rounded intervals.
//!
//! * Exact ([`Rational`]): division by zero is an error, `^` needs a constant integer exponent
//!   (negative ones divide), non-integer exponents are errors.
//! * `f64`: a quick approximate answer, never used for a safety-relevant decision; division by
//!   an exact 0.0 is an error (as in exact mode) and NaN results are errors.
//! * [`Interval`]: three-valued. [`Tri::True`] means the formula is true at **every** point of
//!   the box where it is defined, [`Tri::False`] false at every such point. A term is undefined
//!   where one of its divisors vanishes; an atom whose divisor interval straddles 0 therefore
//!   evaluates over the whole real line (usually `Unknown`). A divisor that is exactly `[0, 0]`
//!   is an error.
//!
//! Evaluation is strict: any error in a subformula is the error of the whole formula (no
//! short-circuiting), so the three modes agree on where a formula is defined.
//!
//! Quantifiers, modalities, predicates and program comparisons are not evaluable; the only
//! exception is a quantifier whose variables do not occur in its body, which is evaluated as
//! its body.

use crate::ast::{CmpOp, Formula, Rational, Term};
use crate::interval::{Interval, IntervalError};
use crate::poly::show_term;
use num_traits::{ToPrimitive, Zero};
use std::collections::{BTreeMap, HashMap};

/// The largest absolute integer exponent exact evaluation expands.
pub const MAX_EXACT_EXPONENT: u32 = 4096;

/// Why a term or formula has no value.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EvalError {
    #[error("no value for `{0}`")]
    Unbound(String),
    #[error("division by zero in `{}`", show_term(.0))]
    DivisionByZero(Term),
    #[error("exponent of `{}` is not a constant", show_term(.0))]
    NonConstantExponent(Term),
    #[error("exponent of `{}` is not an integer (not supported in this mode)", show_term(.0))]
    NonIntegerExponent(Term),
    #[error("exponent of `{}` is too large", show_term(.0))]
    ExponentTooLarge(Term),
    #[error("`{}` has no real value here", show_term(.0))]
    NotReal(Term),
    #[error("`{}` cannot be evaluated (not arithmetic)", show_term(.0))]
    NotArithmetic(Term),
    #[error("{0} cannot be evaluated at a point")]
    NotEvaluable(String),
    #[error("`{}` uses an interpreted function that dlguard cannot evaluate (supported: kyx.math's abs, min, max)", show_term(.0))]
    Unsupported(Term),
}

/// Three-valued truth (Kleene logic).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Tri {
    True,
    False,
    Unknown,
}

impl std::ops::Not for Tri {
    type Output = Tri;
    fn not(self) -> Tri {
        match self {
            Tri::True => Tri::False,
            Tri::False => Tri::True,
            Tri::Unknown => Tri::Unknown,
        }
    }
}

impl Tri {
    pub fn from_bool(b: bool) -> Tri {
        if b {
            Tri::True
        } else {
            Tri::False
        }
    }
    pub fn and(self, o: Tri) -> Tri {
        match (self, o) {
            (Tri::False, _) | (_, Tri::False) => Tri::False,
            (Tri::True, Tri::True) => Tri::True,
            _ => Tri::Unknown,
        }
    }
    pub fn or(self, o: Tri) -> Tri {
        !(!self).and(!o)
    }
    pub fn imply(self, o: Tri) -> Tri {
        (!self).or(o)
    }
    pub fn equiv(self, o: Tri) -> Tri {
        self.imply(o).and(o.imply(self))
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Tri::True => "true",
            Tri::False => "false",
            Tri::Unknown => "unknown",
        }
    }
}

/// A number domain terms can be evaluated in.
pub trait Domain: Clone {
    fn constant(r: &Rational) -> Self;
    fn add(&self, o: &Self) -> Self;
    fn sub(&self, o: &Self) -> Self;
    fn mul(&self, o: &Self) -> Self;
    fn neg(&self) -> Self;
    /// `self / o`; `at` is the division term for errors.
    fn div(&self, o: &Self, at: &Term) -> Result<Self, EvalError>;
    /// `self^n` for an integer `n`.
    fn powi(&self, n: i64, at: &Term) -> Result<Self, EvalError>;
    /// `self^e` for a non-integer rational `e`.
    fn pow_frac(&self, e: &Rational, at: &Term) -> Result<Self, EvalError>;
    /// The truth of `a op b` over all values the domain elements stand for.
    fn compare(op: CmpOp, a: &Self, b: &Self) -> Tri;
    /// An element standing for every value of `self` and of `o` (the interval hull), for a
    /// case (`abs`, `min`, `max`) whose condition is not decided; `None` where the domain
    /// holds single values (the condition is then always decided, or the value is not real).
    fn join(&self, _o: &Self) -> Option<Self> {
        None
    }
}

/// `if a < b then x else y`, the case the library's `abs`, `min` and `max` are defined by.
fn case_lt<D: Domain>(a: &D, b: &D, x: D, y: D, at: &Term) -> Result<D, EvalError> {
    match D::compare(CmpOp::Lt, a, b) {
        Tri::True => Ok(x),
        Tri::False => Ok(y),
        Tri::Unknown => x.join(&y).ok_or_else(|| EvalError::NotReal(at.clone())),
    }
}

/// Where variable values come from, by [`crate::symbols::Symbol::key`]: the variable `x` is
/// looked up as `"x"` and the constant symbol `x()` as `"x()"` (two different symbols, as in
/// KeYmaera X and in the SMT translation).
pub trait Valuation<D> {
    fn value(&self, name: &str) -> Option<D>;
}

impl<D: Clone> Valuation<D> for BTreeMap<String, D> {
    fn value(&self, name: &str) -> Option<D> {
        self.get(name).cloned()
    }
}

impl<D: Clone> Valuation<D> for HashMap<String, D> {
    fn value(&self, name: &str) -> Option<D> {
        self.get(name).cloned()
    }
}

impl<D, F: Fn(&str) -> Option<D>> Valuation<D> for F {
    fn value(&self, name: &str) -> Option<D> {
        self(name)
    }
}

impl Domain for Rational {
    fn constant(r: &Rational) -> Self {
        r.clone()
    }
    fn add(&self, o: &Self) -> Self {
        self + o
    }
    fn sub(&self, o: &Self) -> Self {
        self - o
    }
    fn mul(&self, o: &Self) -> Self {
        self * o
    }
    fn neg(&self) -> Self {
        -self
    }
    fn div(&self, o: &Self, at: &Term) -> Result<Self, EvalError> {
        if o.is_zero() {
            return Err(EvalError::DivisionByZero(at.clone()));
        }
        Ok(self / o)
    }
    fn powi(&self, n: i64, at: &Term) -> Result<Self, EvalError> {
        let m = u32::try_from(n.unsigned_abs())
            .ok()
            .filter(|m| *m <= MAX_EXACT_EXPONENT)
            .ok_or_else(|| EvalError::ExponentTooLarge(at.clone()))?;
        let p = crate::poly::pow_rational(self, m);
        if n >= 0 {
            Ok(p)
        } else if p.is_zero() {
            Err(EvalError::DivisionByZero(at.clone()))
        } else {
            Ok(p.recip())
        }
    }
    fn pow_frac(&self, _e: &Rational, at: &Term) -> Result<Self, EvalError> {
        Err(EvalError::NonIntegerExponent(at.clone()))
    }
    fn compare(op: CmpOp, a: &Self, b: &Self) -> Tri {
        Tri::from_bool(match op {
            CmpOp::Eq => a == b,
            CmpOp::Ne => a != b,
            CmpOp::Lt => a < b,
            CmpOp::Le => a <= b,
            CmpOp::Gt => a > b,
            CmpOp::Ge => a >= b,
        })
    }
}

impl Domain for f64 {
    fn constant(r: &Rational) -> Self {
        r.to_f64().unwrap_or(f64::NAN)
    }
    fn add(&self, o: &Self) -> Self {
        self + o
    }
    fn sub(&self, o: &Self) -> Self {
        self - o
    }
    fn mul(&self, o: &Self) -> Self {
        self * o
    }
    fn neg(&self) -> Self {
        -self
    }
    fn div(&self, o: &Self, at: &Term) -> Result<Self, EvalError> {
        if *o == 0.0 {
            return Err(EvalError::DivisionByZero(at.clone()));
        }
        real(self / o, at)
    }
    fn powi(&self, n: i64, at: &Term) -> Result<Self, EvalError> {
        if n < 0 && *self == 0.0 {
            return Err(EvalError::DivisionByZero(at.clone()));
        }
        let n = i32::try_from(n).map_err(|_| EvalError::ExponentTooLarge(at.clone()))?;
        real(f64::powi(*self, n), at)
    }
    fn pow_frac(&self, e: &Rational, at: &Term) -> Result<Self, EvalError> {
        real(self.powf(e.to_f64().unwrap_or(f64::NAN)), at)
    }
    /// `Unknown` when an operand is NaN (e.g. `inf - inf` after overflow).
    fn compare(op: CmpOp, a: &Self, b: &Self) -> Tri {
        if a.is_nan() || b.is_nan() {
            return Tri::Unknown;
        }
        Tri::from_bool(match op {
            CmpOp::Eq => a == b,
            CmpOp::Ne => a != b,
            CmpOp::Lt => a < b,
            CmpOp::Le => a <= b,
            CmpOp::Gt => a > b,
            CmpOp::Ge => a >= b,
        })
    }
}

fn real(x: f64, at: &Term) -> Result<f64, EvalError> {
    if x.is_nan() {
        Err(EvalError::NotReal(at.clone()))
    } else {
        Ok(x)
    }
}

impl Domain for Interval {
    fn constant(r: &Rational) -> Self {
        Interval::from_rational(r)
    }
    fn add(&self, o: &Self) -> Self {
        Interval::add(self, o)
    }
    fn sub(&self, o: &Self) -> Self {
        Interval::sub(self, o)
    }
    fn mul(&self, o: &Self) -> Self {
        Interval::mul(self, o)
    }
    fn neg(&self) -> Self {
        Interval::neg(self)
    }
    fn div(&self, o: &Self, at: &Term) -> Result<Self, EvalError> {
        Interval::div(self, o).map_err(|e| interval_error(e, at))
    }
    fn powi(&self, n: i64, at: &Term) -> Result<Self, EvalError> {
        if n.unsigned_abs() > u64::from(MAX_EXACT_EXPONENT) {
            return Err(EvalError::ExponentTooLarge(at.clone()));
        }
        Interval::powi(self, n).map_err(|e| interval_error(e, at))
    }
    /// Only `^(1/2)` (the square root) is supported; other fractional powers are errors.
    fn pow_frac(&self, e: &Rational, at: &Term) -> Result<Self, EvalError> {
        if *e == Rational::new(1.into(), 2.into()) {
            self.sqrt().map_err(|e| interval_error(e, at))
        } else {
            Err(EvalError::NonIntegerExponent(at.clone()))
        }
    }
    fn compare(op: CmpOp, a: &Self, b: &Self) -> Tri {
        match op {
            CmpOp::Lt => {
                if a.hi() < b.lo() {
                    Tri::True
                } else if a.lo() >= b.hi() {
                    Tri::False
                } else {
                    Tri::Unknown
                }
            }
            CmpOp::Le => {
                if a.hi() <= b.lo() {
                    Tri::True
                } else if a.lo() > b.hi() {
                    Tri::False
                } else {
                    Tri::Unknown
                }
            }
            CmpOp::Gt => Self::compare(CmpOp::Lt, b, a),
            CmpOp::Ge => Self::compare(CmpOp::Le, b, a),
            CmpOp::Eq => {
                if a.is_point() && b.is_point() && a.lo() == b.lo() {
                    Tri::True
                } else if a.hi() < b.lo() || b.hi() < a.lo() {
                    Tri::False
                } else {
                    Tri::Unknown
                }
            }
            CmpOp::Ne => !Self::compare(CmpOp::Eq, a, b),
        }
    }
    fn join(&self, o: &Self) -> Option<Self> {
        Some(self.hull(o))
    }
}

fn interval_error(e: IntervalError, at: &Term) -> EvalError {
    match e {
        IntervalError::DivisionByZero => EvalError::DivisionByZero(at.clone()),
        IntervalError::Undefined => EvalError::NotReal(at.clone()),
    }
}

/// Evaluates a term in domain `D`.
pub fn eval_term<D: Domain, V: Valuation<D> + ?Sized>(t: &Term, env: &V) -> Result<D, EvalError> {
    Ok(match t {
        Term::Number(r) => D::constant(r),
        Term::Var(x) => env.value(x).ok_or_else(|| EvalError::Unbound(x.clone()))?,
        Term::FuncApp(f, args) if crate::symbols::interpreted(f).is_some() => {
            let (a, b, x, y) = crate::symbols::interpreted_case(f, args)
                .ok_or(EvalError::Unsupported(t.clone()))?;
            let (a, b) = (eval_term(&a, env)?, eval_term(&b, env)?);
            let (x, y) = (eval_term(&x, env)?, eval_term(&y, env)?);
            case_lt(&a, &b, x, y, t)?
        }
        Term::FuncApp(f, args) if args.is_empty() => {
            let key = crate::symbols::nullary_key(f);
            env.value(&key).ok_or(EvalError::Unbound(key))?
        }
        Term::Neg(a) => eval_term(a, env)?.neg(),
        Term::Add(a, b) => eval_term(a, env)?.add(&eval_term(b, env)?),
        Term::Sub(a, b) => eval_term(a, env)?.sub(&eval_term(b, env)?),
        Term::Mul(a, b) => eval_term(a, env)?.mul(&eval_term(b, env)?),
        Term::Div(a, b) => eval_term(a, env)?.div(&eval_term(b, env)?, t)?,
        Term::Pow(a, e) => {
            let base = eval_term(a, env)?;
            // Exponents are constants: evaluate exactly with no variables bound.
            let no_vars: BTreeMap<String, Rational> = BTreeMap::new();
            let exponent: Rational = eval_term(e, &no_vars).map_err(|err| match err {
                EvalError::Unbound(_) => EvalError::NonConstantExponent(t.clone()),
                other => other,
            })?;
            if exponent.is_integer() {
                let n = exponent
                    .to_integer()
                    .to_i64()
                    .ok_or_else(|| EvalError::ExponentTooLarge(t.clone()))?;
                base.powi(n, t)?
            } else {
                base.pow_frac(&exponent, t)?
            }
        }
        _ => return Err(EvalError::NotArithmetic(t.clone())),
    })
}

/// Evaluates a formula in domain `D` (three-valued; `Unknown` only arises for intervals).
pub fn eval_formula<D: Domain, V: Valuation<D> + ?Sized>(
    f: &Formula,
    env: &V,
) -> Result<Tri, EvalError> {
    Ok(match f {
        Formula::True => Tri::True,
        Formula::False => Tri::False,
        Formula::Cmp(op, a, b) => D::compare(*op, &eval_term(a, env)?, &eval_term(b, env)?),
        Formula::Not(a) => !eval_formula(a, env)?,
        Formula::And(a, b) => eval_formula(a, env)?.and(eval_formula(b, env)?),
        Formula::Or(a, b) => eval_formula(a, env)?.or(eval_formula(b, env)?),
        Formula::Imply(a, b) => eval_formula(a, env)?.imply(eval_formula(b, env)?),
        Formula::Equiv(a, b) => eval_formula(a, env)?.equiv(eval_formula(b, env)?),
        Formula::Forall(vs, body) | Formula::Exists(vs, body) => {
            if vs.iter().any(|v| occurs_in_formula(v, body)) {
                return Err(EvalError::NotEvaluable(format!(
                    "the quantifier over {}",
                    vs.join(", ")
                )));
            }
            eval_formula(body, env)?
        }
        Formula::Box(..) | Formula::Diamond(..) => {
            return Err(EvalError::NotEvaluable("a modality".into()))
        }
        Formula::Pred(p, _) => {
            return Err(EvalError::NotEvaluable(format!(
                "the predicate `{p}` (expand definitions first)"
            )))
        }
        Formula::Refines(..) | Formula::ProgEq(..) => {
            return Err(EvalError::NotEvaluable("a program comparison".into()))
        }
        Formula::Differential(_) => {
            return Err(EvalError::NotEvaluable("a differential formula".into()))
        }
    })
}

/// The keys a valuation must assign to evaluate the arithmetic part of a formula: variables
/// and nullary function symbols (`A()` as `"A()"`, see [`crate::symbols::Symbol::key`]) in its
/// comparison atoms, quantified names included.
pub fn names_in_formula(f: &Formula) -> std::collections::BTreeSet<String> {
    crate::symbols::arith_keys(f)
}

/// Whether the name occurs anywhere in the formula as a symbol of any kind (conservative: any
/// construct the evaluator cannot see into counts as an occurrence).
fn occurs_in_formula(x: &str, f: &Formula) -> bool {
    match f {
        Formula::True | Formula::False | Formula::Cmp(..) => {
            crate::symbols::names_in_formula(f).contains(x)
        }
        Formula::Not(a) => occurs_in_formula(x, a),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            occurs_in_formula(x, a) || occurs_in_formula(x, b)
        }
        Formula::Forall(_, a) | Formula::Exists(_, a) => occurs_in_formula(x, a),
        _ => true,
    }
}

/// Exact evaluation of a term.
pub fn eval_term_exact<V: Valuation<Rational> + ?Sized>(
    t: &Term,
    env: &V,
) -> Result<Rational, EvalError> {
    eval_term(t, env)
}

/// `f64` evaluation of a term (approximate).
pub fn eval_term_f64<V: Valuation<f64> + ?Sized>(t: &Term, env: &V) -> Result<f64, EvalError> {
    eval_term(t, env)
}

/// Interval evaluation of a term: the result contains the exact value at every point of the box
/// where the term is defined.
pub fn eval_term_interval<V: Valuation<Interval> + ?Sized>(
    t: &Term,
    env: &V,
) -> Result<Interval, EvalError> {
    eval_term(t, env)
}

fn two_valued(t: Tri) -> Result<bool, EvalError> {
    match t {
        Tri::True => Ok(true),
        Tri::False => Ok(false),
        Tri::Unknown => Err(EvalError::NotEvaluable(
            "a comparison of non-numbers (NaN after an f64 overflow)".into(),
        )),
    }
}

/// Exact evaluation of a formula.
pub fn eval_formula_exact<V: Valuation<Rational> + ?Sized>(
    f: &Formula,
    env: &V,
) -> Result<bool, EvalError> {
    // Exact comparisons are always decided, so `Unknown` cannot arise.
    two_valued(eval_formula::<Rational, V>(f, env)?)
}

/// `f64` evaluation of a formula (approximate; not for safety decisions).
pub fn eval_formula_f64<V: Valuation<f64> + ?Sized>(
    f: &Formula,
    env: &V,
) -> Result<bool, EvalError> {
    two_valued(eval_formula::<f64, V>(f, env)?)
}

/// Interval evaluation of a formula over a box (see the module docs for what the answer means).
pub fn eval_formula_interval<V: Valuation<Interval> + ?Sized>(
    f: &Formula,
    env: &V,
) -> Result<Tri, EvalError> {
    eval_formula::<Interval, V>(f, env)
}

/// A point as exact rationals, viewed as a box of point intervals (outward-rounded).
pub fn point_box(point: &BTreeMap<String, Rational>) -> BTreeMap<String, Interval> {
    point
        .iter()
        .map(|(k, v)| (k.clone(), Interval::from_rational(v)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(n: i64, d: i64) -> Rational {
        Rational::new(n.into(), d.into())
    }

    #[test]
    fn exact_division_by_zero_is_an_error() {
        let t = Term::Div(Box::new(Term::int(1)), Box::new(Term::var("x")));
        let env = BTreeMap::from([("x".to_string(), q(0, 1))]);
        assert!(matches!(
            eval_term_exact(&t, &env),
            Err(EvalError::DivisionByZero(_))
        ));
    }

    #[test]
    fn negative_exponent_divides() {
        let t = Term::Pow(
            Box::new(Term::var("x")),
            Box::new(Term::Neg(Box::new(Term::int(2)))),
        );
        let env = BTreeMap::from([("x".to_string(), q(2, 1))]);
        assert_eq!(eval_term_exact(&t, &env).unwrap(), q(1, 4));
    }

    #[test]
    fn fractional_exponent_is_an_error_exactly_but_not_in_intervals() {
        let half = Term::Div(Box::new(Term::int(1)), Box::new(Term::int(2)));
        let t = Term::Pow(Box::new(Term::var("x")), Box::new(half));
        let env = BTreeMap::from([("x".to_string(), q(4, 1))]);
        assert!(matches!(
            eval_term_exact(&t, &env),
            Err(EvalError::NonIntegerExponent(_))
        ));
        let ienv = point_box(&env);
        let i = eval_term_interval(&t, &ienv).unwrap();
        assert!(i.contains(&q(2, 1)));
    }

    #[test]
    fn trivial_quantifier_is_evaluated() {
        let body = Formula::Cmp(CmpOp::Gt, Term::var("y"), Term::int(0));
        let f = Formula::Forall(vec!["x".into()], Box::new(body.clone()));
        let env = BTreeMap::from([("y".to_string(), q(1, 1))]);
        assert!(eval_formula_exact(&f, &env).unwrap());
        let g = Formula::Forall(vec!["y".into()], Box::new(body));
        assert!(matches!(
            eval_formula_exact(&g, &env),
            Err(EvalError::NotEvaluable(_))
        ));
    }

    #[test]
    fn interval_formula_three_valued() {
        let f = Formula::Cmp(CmpOp::Gt, Term::var("x"), Term::int(0));
        let pos = BTreeMap::from([("x".to_string(), Interval::new(0.5, 1.0).unwrap())]);
        let mixed = BTreeMap::from([("x".to_string(), Interval::new(-0.5, 1.0).unwrap())]);
        let neg = BTreeMap::from([("x".to_string(), Interval::new(-2.0, 0.0).unwrap())]);
        assert_eq!(eval_formula_interval(&f, &pos).unwrap(), Tri::True);
        assert_eq!(eval_formula_interval(&f, &mixed).unwrap(), Tri::Unknown);
        assert_eq!(eval_formula_interval(&f, &neg).unwrap(), Tri::False);
    }

    #[test]
    fn f64_overflow_to_nan_is_an_error_not_false() {
        let big = Term::Mul(Box::new(Term::var("x")), Box::new(Term::int(10)));
        let zero = Term::Sub(Box::new(big.clone()), Box::new(big));
        let f = Formula::Cmp(CmpOp::Eq, zero, Term::int(0));
        let env = BTreeMap::from([("x".to_string(), 1e308)]);
        assert!(matches!(
            eval_formula_f64(&f, &env),
            Err(EvalError::NotEvaluable(_))
        ));
        let exact = BTreeMap::from([("x".to_string(), Rational::from_float(1e308).unwrap())]);
        assert!(eval_formula_exact(&f, &exact).unwrap());
    }

    #[test]
    fn unbound_variable_is_named() {
        let env: BTreeMap<String, Rational> = BTreeMap::new();
        match eval_term_exact(&Term::FuncApp("A".into(), vec![]), &env) {
            Err(EvalError::Unbound(n)) => assert_eq!(n, "A()"),
            other => panic!("{other:?}"),
        }
    }
}
