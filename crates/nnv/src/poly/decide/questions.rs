//! The leaf's exact questions for Z3 as [`logic::ast`] formulas over the region's non-flat
//! inputs (named `x<i>`, flat ones substituted by their values): the region's box and rows, the
//! relaxed linear question, and the exact (nonlinear) unsafe formula with the leaf's output map
//! substituted.
//!
//! Not for: asking them (`oracle`) or reading the answers.

use super::rows::substitute_outputs;
use super::{Decider, Leaf};
use crate::exact::ExactRegion;
use crate::poly::formula::{Lit, Nnf, Polynomial};
use crate::poly::relax::{self, RInterval};
use crate::poly::skeleton::Cube;
use crate::spec::{LinearExpr, Rel, Var};
use crate::Rational;
use logic::ast::{CmpOp, Formula as LFormula, Term};
use num_traits::{Signed, Zero};
use std::collections::BTreeMap;

impl Decider<'_> {
    /// The relaxed linear question in exact rationals: the region's rows and, for one of the
    /// output conjunctions the engine found feasible, its relaxed rows with `y = M x + c`.
    pub(super) fn linear_formula(
        &self,
        cube: &Cube,
        leaf: &Leaf,
        er: &ExactRegion,
    ) -> (LFormula, BTreeMap<usize, String>) {
        let (mut conj, fixed, names) = self.region_formula(cube, er);
        let mut disj = Vec::new();
        for &k in &leaf.disjuncts {
            let rows = self.mixed_rows_x(&cube.mixed_rows[k], er);
            disj.push(and_all(
                rows.iter()
                    .map(|a| {
                        atom_formula(&linear_to_poly(&a.expr), a.rel == Rel::Lt, &fixed, &names)
                    })
                    .collect(),
            ));
        }
        conj.push(or_all(disj));
        (and_all(conj), names)
    }

    /// Box and rows of the region as formulas, the fixed inputs and the variable names.
    #[allow(clippy::type_complexity)]
    pub(super) fn region_formula(
        &self,
        cube: &Cube,
        er: &ExactRegion,
    ) -> (
        Vec<LFormula>,
        Vec<Option<Rational>>,
        BTreeMap<usize, String>,
    ) {
        let n = self.prep.spec.n_inputs();
        let mut names = BTreeMap::new();
        let mut fixed: Vec<Option<Rational>> = vec![None; n];
        for (i, r) in cube.region.x.iter().enumerate() {
            if r.lo == r.hi {
                fixed[i] = Some(r.lo.clone());
            } else {
                names.insert(i, format!("x{i}"));
            }
        }
        let mut conj: Vec<LFormula> = Vec::new();
        box_formulas(&names, &cube.region.x, &mut conj);
        for a in self.region_rows(cube, er) {
            // Rows implied by the box are left out.
            if let Some(r) = relax::linear_range(&a.expr, &cube.region.x) {
                if r.hi.is_negative() || (a.rel == Rel::Le && r.hi.is_zero()) {
                    continue;
                }
            }
            let p = linear_to_poly(&a.expr);
            conj.push(atom_formula(&p, a.rel == Rel::Lt, &fixed, &names));
        }
        (conj, fixed, names)
    }

    /// The exact question for Z3, over the region's non-flat inputs (named `x<i>`).
    pub(super) fn smt_formula(
        &self,
        cube: &Cube,
        er: &ExactRegion,
    ) -> (LFormula, BTreeMap<usize, String>) {
        let n = self.prep.spec.n_inputs();
        let (mut conj, fixed, names) = self.region_formula(cube, er);
        let sub = |l: Lit| -> LFormula {
            let a = self.prep.spec.literal(l);
            let p = substitute_outputs(&a.poly, er, n);
            atom_formula(&p, a.strict, &fixed, &names)
        };
        for l in &cube.lits {
            conj.push(sub(*l));
        }
        conj.push(nnf_formula(&cube.residual, &sub));
        (and_all(conj), names)
    }
}

/// `lo <= x_i <= hi` for each named (non-flat) input `i` of the box `x`, pushed to `conj`.
pub(super) fn box_formulas(
    names: &BTreeMap<usize, String>,
    x: &[RInterval],
    conj: &mut Vec<LFormula>,
) {
    for (&i, name) in names {
        let r = &x[i];
        conj.push(LFormula::Cmp(
            CmpOp::Le,
            num(&r.lo),
            Term::Var(name.clone()),
        ));
        conj.push(LFormula::Cmp(
            CmpOp::Le,
            Term::Var(name.clone()),
            num(&r.hi),
        ));
    }
}

fn num(r: &Rational) -> Term {
    Term::Number(r.clone())
}

pub(super) fn and_all(mut v: Vec<LFormula>) -> LFormula {
    let Some(mut acc) = v.pop() else {
        return LFormula::True;
    };
    while let Some(f) = v.pop() {
        acc = LFormula::And(Box::new(f), Box::new(acc));
    }
    acc
}

fn or_all(mut v: Vec<LFormula>) -> LFormula {
    let Some(mut acc) = v.pop() else {
        return LFormula::False;
    };
    while let Some(f) = v.pop() {
        acc = LFormula::Or(Box::new(f), Box::new(acc));
    }
    acc
}

fn nnf_formula(f: &Nnf, lit: &dyn Fn(Lit) -> LFormula) -> LFormula {
    match f {
        Nnf::True => LFormula::True,
        Nnf::False => LFormula::False,
        Nnf::Lit(l) => lit(*l),
        Nnf::And(fs) => and_all(fs.iter().map(|g| nnf_formula(g, lit)).collect()),
        Nnf::Or(fs) => or_all(fs.iter().map(|g| nnf_formula(g, lit)).collect()),
    }
}

pub(super) fn linear_to_poly(e: &LinearExpr) -> Polynomial {
    let mut p = Polynomial::default();
    if !e.constant.is_zero() {
        p.terms.insert(Vec::new(), e.constant.clone());
    }
    for (v, c) in &e.terms {
        if let Var::Input(i) = v {
            p.terms.insert(vec![(*i, 1)], c.clone());
        }
    }
    p
}

/// `p < 0` / `p <= 0` as a formula, with fixed inputs substituted by their values.
pub(super) fn atom_formula(
    p: &Polynomial,
    strict: bool,
    fixed: &[Option<Rational>],
    names: &BTreeMap<usize, String>,
) -> LFormula {
    let mut reduced: BTreeMap<Vec<(usize, u32)>, Rational> = BTreeMap::new();
    for (m, c) in &p.terms {
        let mut coef = c.clone();
        let mut rest = Vec::new();
        for &(v, e) in m {
            match fixed.get(v).and_then(|f| f.as_ref()) {
                Some(val) => coef *= logic::poly::pow_rational(val, e),
                None => rest.push((v, e)),
            }
        }
        let e = reduced.entry(rest.clone()).or_default();
        *e += coef;
        if e.is_zero() {
            reduced.remove(&rest);
        }
    }
    let mut sum: Option<Term> = None;
    for (m, c) in reduced {
        let mut t = num(&c);
        for (v, e) in m {
            let var = Term::Var(names.get(&v).cloned().unwrap_or_else(|| format!("x{v}")));
            let f = if e == 1 {
                var
            } else {
                Term::Pow(Box::new(var), Box::new(Term::int(e as i64)))
            };
            t = Term::Mul(Box::new(t), Box::new(f));
        }
        sum = Some(match sum {
            None => t,
            Some(s) => Term::Add(Box::new(s), Box::new(t)),
        });
    }
    let lhs = sum.unwrap_or_else(|| Term::int(0));
    LFormula::Cmp(
        if strict { CmpOp::Lt } else { CmpOp::Le },
        lhs,
        Term::int(0),
    )
}
