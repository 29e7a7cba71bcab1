//! Specifications: a formula over the network's inputs `X_i` and outputs `Y_j` describing the
//! *unsafe* set. The verifier searches for inputs `x` such that the formula holds at
//! `(x, N(x))`; VNN-LIB's asserted formula is exactly this set.
//!
//! Atoms are linear here ([`Atom::Linear`]); polynomial atoms are a separate variant to be added
//! by the polynomial-specification layer, which lowers them to linear relaxations before the
//! star-set search and evaluates them exactly on witnesses ([`Atom::eval`]). Everything is exact
//! rationals; `f64` only appears when rows are handed to the search ([`LinearAtom::to_f64_row`]).

use crate::Rational;
use num_traits::{Signed, ToPrimitive, Zero};
use std::collections::BTreeMap;

/// A variable of the specification.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Var {
    /// Network input `X_i` (row-major index into the flattened input tensor).
    Input(usize),
    /// Network output `Y_j`.
    Output(usize),
}

impl std::fmt::Display for Var {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Var::Input(i) => write!(f, "X_{i}"),
            Var::Output(j) => write!(f, "Y_{j}"),
        }
    }
}

/// `sum coeff * var + constant`, with at most one term per variable and no zero coefficients.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Default)]
pub struct LinearExpr {
    pub terms: BTreeMap<Var, Rational>,
    pub constant: Rational,
}

impl LinearExpr {
    pub fn constant(c: Rational) -> LinearExpr {
        LinearExpr {
            terms: BTreeMap::new(),
            constant: c,
        }
    }

    pub fn var(v: Var) -> LinearExpr {
        let mut terms = BTreeMap::new();
        terms.insert(v, Rational::from_integer(1.into()));
        LinearExpr {
            terms,
            constant: Rational::zero(),
        }
    }

    pub fn plus(mut self, other: &LinearExpr) -> LinearExpr {
        for (v, c) in &other.terms {
            let e = self.terms.entry(*v).or_insert_with(Rational::zero);
            *e += c;
            if e.is_zero() {
                self.terms.remove(v);
            }
        }
        self.constant += &other.constant;
        self
    }

    pub fn scale(mut self, k: &Rational) -> LinearExpr {
        if k.is_zero() {
            return LinearExpr::default();
        }
        for c in self.terms.values_mut() {
            *c *= k;
        }
        self.constant *= k;
        self
    }

    pub fn negated(self) -> LinearExpr {
        self.scale(&Rational::from_integer((-1).into()))
    }

    /// The constant value if the expression has no variables.
    pub fn as_constant(&self) -> Option<&Rational> {
        self.terms.is_empty().then_some(&self.constant)
    }

    pub fn mentions_outputs(&self) -> bool {
        self.terms.keys().any(|v| matches!(v, Var::Output(_)))
    }

    /// Exact value at `(x, y)`.
    pub fn eval(&self, x: &[Rational], y: &[Rational]) -> Rational {
        let mut acc = self.constant.clone();
        for (v, c) in &self.terms {
            let val = match v {
                Var::Input(i) => &x[*i],
                Var::Output(j) => &y[*j],
            };
            acc += c * val;
        }
        acc
    }
}

/// Relation of an atom `expr REL 0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rel {
    /// `expr <= 0`
    Le,
    /// `expr < 0`
    Lt,
}

/// A linear atom `expr <= 0` or `expr < 0`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct LinearAtom {
    pub expr: LinearExpr,
    pub rel: Rel,
}

/// An `f64` row `a_x · x + a_y · y <= rhs` handed to the search. `rhs` is rounded *up* and the
/// strictness dropped, so the row describes a superset of the exact atom (searching a superset
/// can only find more candidates; every candidate is re-checked exactly).
#[derive(Clone, Debug, PartialEq)]
pub struct F64Row {
    pub a_x: Vec<f64>,
    pub a_y: Vec<f64>,
    pub rhs: f64,
    /// Largest rounding error bound of the coefficients (0 when they are exact `f64`s).
    pub coeff_err: f64,
}

impl LinearAtom {
    pub fn eval(&self, x: &[Rational], y: &[Rational]) -> bool {
        let v = self.expr.eval(x, y);
        match self.rel {
            Rel::Le => !v.is_positive(),
            Rel::Lt => v.is_negative(),
        }
    }

    /// The negation (`!(e <= 0)` is `-e < 0`).
    pub fn negate(&self) -> LinearAtom {
        LinearAtom {
            expr: self.expr.clone().negated(),
            rel: match self.rel {
                Rel::Le => Rel::Lt,
                Rel::Lt => Rel::Le,
            },
        }
    }

    pub fn to_f64_row(&self, n_in: usize, n_out: usize) -> F64Row {
        let mut a_x = vec![0.0; n_in];
        let mut a_y = vec![0.0; n_out];
        let mut err = 0.0f64;
        for (v, c) in &self.expr.terms {
            let f = match exact_f64(c) {
                Some(f) => f,
                None => {
                    let f = c.to_f64().unwrap_or(f64::NAN);
                    err = err.max(f.abs() * f64::EPSILON);
                    f
                }
            };
            match v {
                Var::Input(i) => a_x[*i] = f,
                Var::Output(j) => a_y[*j] = f,
            }
        }
        let rhs = round_up(&-self.expr.constant.clone());
        F64Row {
            a_x,
            a_y,
            rhs,
            coeff_err: err,
        }
    }
}

/// Smallest `f64` that is `>= r`.
pub fn round_up(r: &Rational) -> f64 {
    if let Some(f) = exact_f64(r) {
        return f;
    }
    let f = r.to_f64().unwrap_or(f64::NAN);
    let mut f = if f.is_nan() { f64::INFINITY } else { f };
    while Rational::from_float(f).is_some_and(|fr| &fr < r) {
        f = f.next_up();
    }
    f
}

/// `r` as an `f64` when it is exactly one (a dyadic `m 2^e` with `|m| < 2^53` and `m 2^e`
/// a normal double or zero), read off the numerator's and denominator's bits without
/// building a second rational; `None` otherwise (then `r` may still be a subnormal double:
/// the callers' slow paths handle those).
pub fn exact_f64(r: &Rational) -> Option<f64> {
    let (p, q) = (r.numer(), r.denom());
    if p.is_zero() {
        return Some(0.0);
    }
    // Reduced, so `q > 0`; a power of two exactly when its lowest set bit is its only one.
    let tz_q = q.trailing_zeros()?;
    if q.bits() != tz_q + 1 {
        return None;
    }
    let tz_p = p.trailing_zeros()?;
    let odd_bits = p.bits() - tz_p;
    if odd_bits > 53 {
        return None;
    }
    let e = tz_p as i64 - tz_q as i64;
    // `odd · 2^e` with `odd < 2^53` is a normal double when its top bit's exponent
    // `e + odd_bits - 1` is in `[-1022, 1023]` (then `e >= -1074`); the products below are
    // exact (each factor and each result a normal double).
    let top = e + odd_bits as i64 - 1;
    if !(-1022..=1023).contains(&top) {
        return None;
    }
    let odd = (p.magnitude() >> tz_p as usize).to_u64()? as f64;
    let pow = |k: i64| f64::from_bits(((k + 1023) as u64) << 52);
    let f = if e >= -1022 {
        odd * pow(e)
    } else {
        odd * pow(e + 64) * pow(-64)
    };
    Some(if p.is_negative() { -f } else { f })
}

/// Largest `f64` that is `<= r`.
pub fn round_down(r: &Rational) -> f64 {
    -round_up(&-r.clone())
}

/// An atom of a specification formula.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Atom {
    Linear(LinearAtom),
}

impl Atom {
    pub fn eval(&self, x: &[Rational], y: &[Rational]) -> bool {
        match self {
            Atom::Linear(a) => a.eval(x, y),
        }
    }

    fn negate(&self) -> Atom {
        match self {
            Atom::Linear(a) => Atom::Linear(a.negate()),
        }
    }
}

/// A quantifier-free formula over [`Var`]s.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Formula {
    True,
    False,
    Atom(Atom),
    And(Vec<Formula>),
    Or(Vec<Formula>),
    Not(Box<Formula>),
}

/// Error when a formula's disjunctive normal form would be too large to enumerate.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("the specification's disjunctive normal form exceeds {limit} conjunctions")]
pub struct DnfTooLarge {
    pub limit: usize,
}

impl Formula {
    pub fn eval(&self, x: &[Rational], y: &[Rational]) -> bool {
        match self {
            Formula::True => true,
            Formula::False => false,
            Formula::Atom(a) => a.eval(x, y),
            Formula::And(fs) => fs.iter().all(|f| f.eval(x, y)),
            Formula::Or(fs) => fs.iter().any(|f| f.eval(x, y)),
            Formula::Not(f) => !f.eval(x, y),
        }
    }

    /// Disjunctive normal form as a list of conjunctions of atoms (negations pushed to atoms).
    pub fn dnf(&self, limit: usize) -> Result<Vec<Vec<Atom>>, DnfTooLarge> {
        self.dnf_pol(true, limit)
    }

    fn dnf_pol(&self, positive: bool, limit: usize) -> Result<Vec<Vec<Atom>>, DnfTooLarge> {
        let conj = |fs: &[Formula], pos: bool| -> Result<Vec<Vec<Atom>>, DnfTooLarge> {
            let mut acc: Vec<Vec<Atom>> = vec![Vec::new()];
            for f in fs {
                let d = f.dnf_pol(pos, limit)?;
                let mut next = Vec::new();
                for a in &acc {
                    for b in &d {
                        let mut c = a.clone();
                        c.extend(b.iter().cloned());
                        next.push(c);
                        if next.len() > limit {
                            return Err(DnfTooLarge { limit });
                        }
                    }
                }
                acc = next;
            }
            Ok(acc)
        };
        let disj = |fs: &[Formula], pos: bool| -> Result<Vec<Vec<Atom>>, DnfTooLarge> {
            let mut out = Vec::new();
            for f in fs {
                out.extend(f.dnf_pol(pos, limit)?);
                if out.len() > limit {
                    return Err(DnfTooLarge { limit });
                }
            }
            Ok(out)
        };
        match (self, positive) {
            (Formula::True, true) | (Formula::False, false) => Ok(vec![Vec::new()]),
            (Formula::True, false) | (Formula::False, true) => Ok(Vec::new()),
            (Formula::Atom(a), true) => Ok(vec![vec![a.clone()]]),
            (Formula::Atom(a), false) => Ok(vec![vec![a.negate()]]),
            (Formula::And(fs), true) | (Formula::Or(fs), false) => conj(fs, positive),
            (Formula::Or(fs), true) | (Formula::And(fs), false) => disj(fs, positive),
            (Formula::Not(f), p) => f.dnf_pol(!p, limit),
        }
    }
}

/// A verification query: the unsafe set over `n_inputs` inputs and `n_outputs` outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    pub n_inputs: usize,
    pub n_outputs: usize,
    pub unsafe_set: Formula,
}

/// One conjunction of the unsafe set's DNF, split into input-only atoms (which shape the input
/// region) and atoms that mention outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Disjunct {
    pub input_atoms: Vec<LinearAtom>,
    pub output_atoms: Vec<LinearAtom>,
}

impl Spec {
    /// The DNF as linear disjuncts.
    pub fn disjuncts(&self, limit: usize) -> Result<Vec<Disjunct>, DnfTooLarge> {
        let dnf = self.unsafe_set.dnf(limit)?;
        Ok(dnf
            .into_iter()
            .map(|conj| {
                let mut d = Disjunct {
                    input_atoms: Vec::new(),
                    output_atoms: Vec::new(),
                };
                for Atom::Linear(a) in conj {
                    if a.expr.mentions_outputs() {
                        d.output_atoms.push(a);
                    } else {
                        d.input_atoms.push(a);
                    }
                }
                d
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn check_exact_f64(r: &Rational) -> Result<(), TestCaseError> {
        match exact_f64(r) {
            // Some(f) only when f is exactly r.
            Some(f) => prop_assert_eq!(Rational::from_float(f), Some(r.clone())),
            // None only for values that are not normal doubles (or zero).
            None => {
                let f = r.to_f64().unwrap_or(f64::NAN);
                let exact = Rational::from_float(f).as_ref() == Some(r);
                prop_assert!(
                    !exact || (f != 0.0 && !f.is_normal()),
                    "{r} is the double {f}"
                );
            }
        }
        prop_assert_eq!(round_up(r), round_up_slow(r));
        Ok(())
    }

    /// The rounding loop alone (the fast path's reference).
    fn round_up_slow(r: &Rational) -> f64 {
        let f = r.to_f64().unwrap_or(f64::NAN);
        let mut f = if f.is_nan() { f64::INFINITY } else { f };
        while Rational::from_float(f).is_some_and(|fr| &fr < r) {
            f = f.next_up();
        }
        f
    }

    proptest! {
        #[test]
        fn exact_f64_of_doubles(bits in any::<u64>()) {
            let f = f64::from_bits(bits);
            if let Some(r) = Rational::from_float(f) {
                check_exact_f64(&r)?;
                if f.is_normal() || f == 0.0 {
                    prop_assert_eq!(exact_f64(&r).map(f64::to_bits), Some((f + 0.0).to_bits()));
                }
            }
        }

        #[test]
        fn exact_f64_of_rationals(p in any::<i64>(), q in 1i64..i64::MAX, k in -1100i32..1100) {
            let pow = num_traits::pow::pow(Rational::from_integer(2.into()), k.unsigned_abs() as usize);
            let base = Rational::new(p.into(), q.into());
            let r = if k < 0 { base / pow } else { base * pow };
            check_exact_f64(&r)?;
            check_exact_f64(&-r)?;
        }
    }

    proptest! {
        #[test]
        fn exact_f64_of_dyadics(p in any::<i64>(), k in -1130i32..1100) {
            let pow = num_traits::pow::pow(Rational::from_integer(2.into()), k.unsigned_abs() as usize);
            let base = Rational::from_integer(p.into());
            let r = if k < 0 { base / pow } else { base * pow };
            check_exact_f64(&r)?;
        }
    }

    #[test]
    fn exact_f64_edges() {
        for f in [
            1.0,
            -1.0,
            0.5,
            f64::MAX,
            f64::MIN_POSITIVE,
            3.0 * 2f64.powi(-1000),
            (1u64 << 53) as f64 - 1.0,
        ] {
            let r = Rational::from_float(f).unwrap();
            assert_eq!(exact_f64(&r), Some(f), "{f}");
        }
        // Not doubles: 1/3, 2^53 + 1, and a subnormal (left to the slow path).
        let third = Rational::new(1.into(), 3.into());
        assert_eq!(exact_f64(&third), None);
        assert_eq!(
            exact_f64(&Rational::from_integer(((1i64 << 53) + 1).into())),
            None
        );
        let sub = Rational::from_float(f64::MIN_POSITIVE / 4.0).unwrap();
        assert_eq!(exact_f64(&sub), None);
        assert_eq!(round_up(&sub), f64::MIN_POSITIVE / 4.0);
    }
}
