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
            let f = c.to_f64().unwrap_or(f64::NAN);
            if Rational::from_float(f).as_ref() != Some(c) {
                err = err.max(f.abs() * f64::EPSILON);
            }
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
    let f = r.to_f64().unwrap_or(f64::NAN);
    let mut f = if f.is_nan() { f64::INFINITY } else { f };
    while Rational::from_float(f).is_some_and(|fr| &fr < r) {
        f = f.next_up();
    }
    f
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
