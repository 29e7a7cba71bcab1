//! Polynomial specifications: the unsafe set `pre & !post` as a negation normal form over
//! polynomial atoms `p <= 0` / `p < 0` (exact rationals), with the variables numbered as the
//! network's inputs (`0..n_in`) followed by its outputs.
//!
//! Equalities become two `<=` atoms and `!=` their negation, so every literal of the skeleton is
//! one atom and its negation is again one atom (`!(p <= 0)` is `-p < 0`). Non-constant divisors
//! are cleared by `logic::poly::normalize_formula`'s explicit sign split, never by assuming a
//! sign.

use crate::spec::Var;
use crate::Rational;
use logic::ast::{CmpOp, Formula as LFormula};
use logic::poly::Poly;
use num_traits::{Signed, Zero};
use std::collections::{BTreeMap, HashMap};

/// A monomial: `(variable, exponent)` pairs, variables increasing, exponents positive.
pub type Mono = Vec<(usize, u32)>;

/// A polynomial over the numbered variables in canonical sparse form.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Polynomial {
    pub terms: BTreeMap<Mono, Rational>,
}

impl Polynomial {
    pub fn degree(&self) -> u32 {
        self.terms
            .keys()
            .map(|m| m.iter().map(|(_, e)| e).sum())
            .max()
            .unwrap_or(0)
    }

    pub fn negated(&self) -> Polynomial {
        Polynomial {
            terms: self.terms.iter().map(|(m, c)| (m.clone(), -c)).collect(),
        }
    }

    /// Whether any variable `>= n_in` (an output) occurs.
    pub fn mentions_outputs(&self, n_in: usize) -> bool {
        self.terms.keys().any(|m| m.iter().any(|(v, _)| *v >= n_in))
    }

    /// Exact value at the point `z` (inputs then outputs).
    pub fn eval(&self, z: &[Rational]) -> Rational {
        let mut acc = Rational::zero();
        for (m, c) in &self.terms {
            let mut t = c.clone();
            for &(v, e) in m {
                t *= logic::poly::pow_rational(&z[v], e);
            }
            acc += t;
        }
        acc
    }

    /// The constant term.
    pub fn constant(&self) -> Rational {
        self.terms.get(&Vec::new()).cloned().unwrap_or_default()
    }

    /// As a linear expression over [`Var`]s, when the degree is at most one.
    pub fn as_linear(&self, n_in: usize) -> Option<crate::spec::LinearExpr> {
        let mut e = crate::spec::LinearExpr::default();
        for (m, c) in &self.terms {
            match m.as_slice() {
                [] => e.constant = c.clone(),
                [(v, 1)] => {
                    e.terms.insert(var_of(*v, n_in), c.clone());
                }
                _ => return None,
            }
        }
        Some(e)
    }
}

/// The [`Var`] of a variable number.
pub fn var_of(v: usize, n_in: usize) -> Var {
    if v < n_in {
        Var::Input(v)
    } else {
        Var::Output(v - n_in)
    }
}

/// `poly <= 0` (`strict == false`) or `poly < 0`.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PolyAtom {
    pub poly: Polynomial,
    pub strict: bool,
}

impl PolyAtom {
    pub fn holds(&self, z: &[Rational]) -> bool {
        let v = self.poly.eval(z);
        if self.strict {
            v.is_negative()
        } else {
            !v.is_positive()
        }
    }

    /// The negation: `!(p <= 0)` is `-p < 0`, `!(p < 0)` is `-p <= 0`.
    pub fn negated(&self) -> PolyAtom {
        PolyAtom {
            poly: self.poly.negated(),
            strict: !self.strict,
        }
    }
}

/// A literal: atom number and polarity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Lit {
    pub atom: usize,
    pub positive: bool,
}

/// Negation normal form over literals.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Nnf {
    True,
    False,
    Lit(Lit),
    And(Vec<Nnf>),
    Or(Vec<Nnf>),
}

impl Nnf {
    pub fn eval(&self, lit: &dyn Fn(Lit) -> bool) -> bool {
        match self {
            Nnf::True => true,
            Nnf::False => false,
            Nnf::Lit(l) => lit(*l),
            Nnf::And(fs) => fs.iter().all(|f| f.eval(lit)),
            Nnf::Or(fs) => fs.iter().any(|f| f.eval(lit)),
        }
    }

    /// Replaces decided literals by constants and folds.
    pub fn simplify(&self, value: &dyn Fn(Lit) -> Option<bool>) -> Nnf {
        match self {
            Nnf::True | Nnf::False => self.clone(),
            Nnf::Lit(l) => match value(*l) {
                Some(true) => Nnf::True,
                Some(false) => Nnf::False,
                None => self.clone(),
            },
            Nnf::And(fs) => {
                let mut out = Vec::new();
                for f in fs {
                    match f.simplify(value) {
                        Nnf::True => {}
                        Nnf::False => return Nnf::False,
                        Nnf::And(gs) => out.extend(gs),
                        g => out.push(g),
                    }
                }
                match out.len() {
                    0 => Nnf::True,
                    1 => out.pop().expect("one"),
                    _ => Nnf::And(out),
                }
            }
            Nnf::Or(fs) => {
                let mut out = Vec::new();
                for f in fs {
                    match f.simplify(value) {
                        Nnf::False => {}
                        Nnf::True => return Nnf::True,
                        Nnf::Or(gs) => out.extend(gs),
                        g => out.push(g),
                    }
                }
                match out.len() {
                    0 => Nnf::False,
                    1 => out.pop().expect("one"),
                    _ => Nnf::Or(out),
                }
            }
        }
    }

    /// Every literal occurring, in order of first occurrence.
    pub fn literals(&self, out: &mut Vec<Lit>) {
        match self {
            Nnf::Lit(l) if !out.contains(l) => out.push(*l),
            Nnf::And(fs) | Nnf::Or(fs) => fs.iter().for_each(|f| f.literals(out)),
            _ => {}
        }
    }

    /// The literals that are top-level conjuncts (forced in every model).
    pub fn units(&self) -> Vec<Lit> {
        match self {
            Nnf::Lit(l) => vec![*l],
            Nnf::And(fs) => fs
                .iter()
                .filter_map(|f| match f {
                    Nnf::Lit(l) => Some(*l),
                    _ => None,
                })
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Disjunctive normal form (conjunctions of literals), `None` past `limit` conjunctions.
    /// Conjunctions with complementary literals are dropped, duplicates merged.
    pub fn dnf(&self, limit: usize) -> Option<Vec<Vec<Lit>>> {
        let r = match self {
            Nnf::True => vec![Vec::new()],
            Nnf::False => Vec::new(),
            Nnf::Lit(l) => vec![vec![*l]],
            Nnf::Or(fs) => {
                let mut out = Vec::new();
                for f in fs {
                    out.extend(f.dnf(limit)?);
                    if out.len() > limit {
                        return None;
                    }
                }
                out
            }
            Nnf::And(fs) => {
                let mut acc: Vec<Vec<Lit>> = vec![Vec::new()];
                for f in fs {
                    let d = f.dnf(limit)?;
                    let mut next = Vec::new();
                    for a in &acc {
                        'b: for b in &d {
                            let mut c = a.clone();
                            for l in b {
                                if c.contains(&Lit {
                                    atom: l.atom,
                                    positive: !l.positive,
                                }) {
                                    continue 'b;
                                }
                                if !c.contains(l) {
                                    c.push(*l);
                                }
                            }
                            next.push(c);
                            if next.len() > limit {
                                return None;
                            }
                        }
                    }
                    acc = next;
                }
                acc
            }
        };
        let mut seen = std::collections::HashSet::new();
        Some(
            r.into_iter()
                .map(|mut c| {
                    c.sort();
                    c
                })
                .filter(|c| seen.insert(c.clone()))
                .collect(),
        )
    }
}

/// A polynomial specification of an unsafe set over a network's inputs and outputs.
#[derive(Clone, Debug)]
pub struct PolySpec {
    pub input_names: Vec<String>,
    pub output_names: Vec<String>,
    /// Distinct atoms; literals refer to them by index.
    pub atoms: Vec<PolyAtom>,
    /// The unsafe set (`pre & !post` for an NCubeV spec).
    pub unsafe_set: Nnf,
    /// Physical variables defined through the inputs (NCubeV `fixed` expressions), for
    /// `witness_physical`.
    pub definitions: Vec<(String, Polynomial)>,
}

/// Why a formula is not a supported polynomial specification.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PolySpecError {
    #[error("{0}")]
    Poly(String),
    #[error("`{0}` is neither an NN input nor an NN output")]
    Unmapped(String),
    #[error("quantifiers are not supported in a network specification")]
    Quantifier,
    #[error("the atom `{0}` multiplies an output with another variable; outputs may only occur linearly")]
    NonlinearOutput(String),
}

impl PolySpec {
    pub fn n_inputs(&self) -> usize {
        self.input_names.len()
    }
    pub fn n_outputs(&self) -> usize {
        self.output_names.len()
    }

    /// The literal as an atom (negated for negative literals).
    pub fn literal(&self, l: Lit) -> PolyAtom {
        if l.positive {
            self.atoms[l.atom].clone()
        } else {
            self.atoms[l.atom].negated()
        }
    }

    pub fn lit_holds(&self, l: Lit, z: &[Rational]) -> bool {
        self.atoms[l.atom].holds(z) == l.positive
    }

    /// Is `(x, y)` in the unsafe set (exactly)?
    pub fn is_unsafe(&self, x: &[Rational], y: &[Rational]) -> bool {
        let z: Vec<Rational> = x.iter().chain(y).cloned().collect();
        let cache: Vec<bool> = self.atoms.iter().map(|a| a.holds(&z)).collect();
        self.unsafe_set.eval(&|l| cache[l.atom] == l.positive)
    }

    /// Whether a literal mentions outputs.
    pub fn is_mixed(&self, atom: usize) -> bool {
        self.atoms[atom].poly.mentions_outputs(self.n_inputs())
    }

    /// Builds the unsafe set `!phi` of the property `phi` (arithmetic, quantifier-free) over the
    /// named inputs and outputs.
    pub fn from_property(
        property: &LFormula,
        inputs: &[String],
        outputs: &[String],
    ) -> Result<PolySpec, PolySpecError> {
        let normal = logic::poly::normalize_formula(property)
            .map_err(|e| PolySpecError::Poly(e.to_string()))?;
        let mut index: HashMap<String, usize> = HashMap::new();
        for (i, n) in inputs.iter().chain(outputs).enumerate() {
            index.insert(n.clone(), i);
        }
        let mut b = Builder {
            index: &index,
            n_in: inputs.len(),
            atoms: Vec::new(),
            by_atom: HashMap::new(),
        };
        // The unsafe set is the negation of the property.
        let unsafe_set = b.nnf(&normal, true)?.simplify(&|_| None);
        Ok(PolySpec {
            input_names: inputs.to_vec(),
            output_names: outputs.to_vec(),
            atoms: b.atoms,
            unsafe_set,
            definitions: Vec::new(),
        })
    }

    /// The unsafe set of an NCubeV specification (its formula is the property `pre -> post`),
    /// with its `fixed` expressions as definitions.
    pub fn from_ncubev(spec: &logic::ncubev::Spec) -> Result<PolySpec, PolySpecError> {
        let mut p = PolySpec::from_property(&spec.formula, &spec.inputs, &spec.outputs)?;
        let mut index: HashMap<String, usize> = HashMap::new();
        for (i, n) in spec.inputs.iter().enumerate() {
            index.insert(n.clone(), i);
        }
        for (name, term) in &spec.definitions {
            // Definitions over outputs or with divisions are skipped (not physical inputs).
            if let Ok(poly) = Poly::from_term(term) {
                if let Ok(q) = convert_poly(&poly, &index) {
                    p.definitions.push((name.clone(), q));
                }
            }
        }
        for (name, value) in &spec.constants {
            let mut q = Polynomial::default();
            if !value.is_zero() {
                q.terms.insert(Vec::new(), value.clone());
            }
            p.definitions.push((name.clone(), q));
        }
        Ok(p)
    }
}

fn convert_poly(p: &Poly, index: &HashMap<String, usize>) -> Result<Polynomial, PolySpecError> {
    let mut out = Polynomial::default();
    for (m, c) in p.terms() {
        let mut mono: Mono = Vec::new();
        for (s, e) in m.factors() {
            // By key: a constant `A()` is not the variable `A` (logic::symbols).
            let name = s.key();
            let v = *index
                .get(&name)
                .ok_or_else(|| PolySpecError::Unmapped(name.clone()))?;
            mono.push((v, e));
        }
        mono.sort();
        // Two symbols `x` and `x()` with the same name map to the same variable: merge.
        let mut merged: Mono = Vec::new();
        for (v, e) in mono {
            match merged.last_mut() {
                Some((w, f)) if *w == v => *f += e,
                _ => merged.push((v, e)),
            }
        }
        let entry = out.terms.entry(merged.clone()).or_default();
        *entry += c;
        if entry.is_zero() {
            out.terms.remove(&merged);
        }
    }
    Ok(out)
}

struct Builder<'a> {
    index: &'a HashMap<String, usize>,
    n_in: usize,
    atoms: Vec<PolyAtom>,
    by_atom: HashMap<PolyAtom, Lit>,
}

impl Builder<'_> {
    /// The literal for `atom`, reusing an atom or its negation.
    fn lit(&mut self, atom: PolyAtom) -> Nnf {
        if atom.poly.degree() == 0 {
            return if atom.holds(&[]) {
                Nnf::True
            } else {
                Nnf::False
            };
        }
        if let Some(l) = self.by_atom.get(&atom) {
            return Nnf::Lit(*l);
        }
        let neg = atom.negated();
        let k = self.atoms.len();
        self.atoms.push(atom.clone());
        let l = Lit {
            atom: k,
            positive: true,
        };
        self.by_atom.insert(atom, l);
        self.by_atom.insert(
            neg,
            Lit {
                atom: k,
                positive: false,
            },
        );
        Nnf::Lit(l)
    }

    /// The NNF of `f` (negated when `neg`).
    fn nnf(&mut self, f: &LFormula, neg: bool) -> Result<Nnf, PolySpecError> {
        Ok(match f {
            LFormula::True => {
                if neg {
                    Nnf::False
                } else {
                    Nnf::True
                }
            }
            LFormula::False => {
                if neg {
                    Nnf::True
                } else {
                    Nnf::False
                }
            }
            LFormula::Not(a) => self.nnf(a, !neg)?,
            LFormula::And(a, b) | LFormula::Or(a, b) => {
                let (x, y) = (self.nnf(a, neg)?, self.nnf(b, neg)?);
                if matches!(f, LFormula::And(..)) != neg {
                    Nnf::And(vec![x, y])
                } else {
                    Nnf::Or(vec![x, y])
                }
            }
            LFormula::Imply(a, b) => {
                // a -> b  ==  !a | b
                let (x, y) = (self.nnf(a, !neg)?, self.nnf(b, neg)?);
                if neg {
                    Nnf::And(vec![x, y])
                } else {
                    Nnf::Or(vec![x, y])
                }
            }
            LFormula::Equiv(a, b) => {
                let ab = LFormula::Imply(a.clone(), b.clone());
                let ba = LFormula::Imply(b.clone(), a.clone());
                self.nnf(&LFormula::And(Box::new(ab), Box::new(ba)), neg)?
            }
            LFormula::Cmp(op, l, r) => {
                let p = Poly::from_term(l)
                    .and_then(|a| Ok(a - Poly::from_term(r)?))
                    .map_err(|e| PolySpecError::Poly(e.to_string()))?;
                let p = convert_poly(&p, self.index)?;
                for m in p.terms.keys() {
                    let deg: u32 = m.iter().map(|(_, e)| e).sum();
                    if deg > 1 && m.iter().any(|(v, _)| *v >= self.n_in) {
                        return Err(PolySpecError::NonlinearOutput(format!(
                            "{} {} {}",
                            logic::poly::show_term(l),
                            op.symbol(),
                            logic::poly::show_term(r)
                        )));
                    }
                }
                let le = |p: Polynomial, strict| PolyAtom { poly: p, strict };
                let pos = match op {
                    CmpOp::Le => self.lit(le(p, false)),
                    CmpOp::Lt => self.lit(le(p, true)),
                    CmpOp::Ge => self.lit(le(p.negated(), false)),
                    CmpOp::Gt => self.lit(le(p.negated(), true)),
                    CmpOp::Eq | CmpOp::Ne => {
                        let a = self.lit(le(p.clone(), false));
                        let b = self.lit(le(p.negated(), false));
                        let eq = Nnf::And(vec![a, b]);
                        let is_eq = *op == CmpOp::Eq;
                        return Ok(if is_eq != neg { eq } else { negate(&eq) });
                    }
                };
                if neg {
                    negate(&pos)
                } else {
                    pos
                }
            }
            LFormula::Forall(..) | LFormula::Exists(..) => return Err(PolySpecError::Quantifier),
            other => {
                return Err(PolySpecError::Poly(format!(
                    "not an arithmetic formula: {}",
                    logic::printer::print_formula(other)
                )))
            }
        })
    }
}

/// Negation of an NNF.
pub fn negate(f: &Nnf) -> Nnf {
    match f {
        Nnf::True => Nnf::False,
        Nnf::False => Nnf::True,
        Nnf::Lit(l) => Nnf::Lit(Lit {
            atom: l.atom,
            positive: !l.positive,
        }),
        Nnf::And(fs) => Nnf::Or(fs.iter().map(negate).collect()),
        Nnf::Or(fs) => Nnf::And(fs.iter().map(negate).collect()),
    }
}
