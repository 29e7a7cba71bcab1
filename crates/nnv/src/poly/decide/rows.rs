//! The leaf region in exact rationals as rows over the inputs: the cube's input rows with the
//! leaf's exact phase rows, and rows or polynomials over the outputs with the leaf's exact
//! output map `y = M x + c` substituted.
//!
//! Not for: deciding anything; every later step (points, refutation, Z3) builds on these rows.

use super::Decider;
use crate::exact::ExactRegion;
use crate::poly::exact_lp;
use crate::poly::formula::Polynomial;
use crate::poly::skeleton::Cube;
use crate::spec::{LinearAtom, LinearExpr, Rel, Var};
use crate::Rational;
use num_traits::Zero;

impl Decider<'_> {
    /// The region's exact input rows: the cube's rows and the leaf's phase rows.
    pub(super) fn region_rows(&self, cube: &Cube, er: &ExactRegion) -> Vec<LinearAtom> {
        let mut rows: Vec<LinearAtom> = cube.input_rows.clone();
        for (a, b) in &er.rows {
            let mut e = LinearExpr::default();
            for (i, c) in a.iter().enumerate() {
                if !c.is_zero() {
                    e.terms.insert(Var::Input(i), c.clone());
                }
            }
            if e.terms.is_empty() {
                continue;
            }
            e.constant = -b.clone();
            rows.push(LinearAtom {
                expr: e,
                rel: Rel::Le,
            });
        }
        rows.iter().map(exact_lp::normalised).collect()
    }

    /// Mixed rows with the exact output map substituted (rows over the inputs only).
    pub(super) fn mixed_rows_x(&self, rows: &[LinearAtom], er: &ExactRegion) -> Vec<LinearAtom> {
        rows.iter()
            .map(|a| {
                let mut e = LinearExpr::constant(a.expr.constant.clone());
                for (v, c) in &a.expr.terms {
                    match v {
                        Var::Input(_) => {
                            e = e.plus(&LinearExpr {
                                terms: [(*v, c.clone())].into_iter().collect(),
                                constant: Rational::zero(),
                            })
                        }
                        Var::Output(j) => {
                            let mut o = LinearExpr::constant(er.c[*j].clone() * c);
                            for (i, m) in er.m[*j].iter().enumerate() {
                                if !m.is_zero() {
                                    o.terms.insert(Var::Input(i), m * c);
                                }
                            }
                            e = e.plus(&o);
                        }
                    }
                }
                exact_lp::normalised(&LinearAtom {
                    expr: e,
                    rel: a.rel,
                })
            })
            .collect()
    }
}

/// `p(x, M x + c)` for a polynomial linear in the outputs (variables `>= n_in`).
pub fn substitute_outputs(p: &Polynomial, er: &ExactRegion, n_in: usize) -> Polynomial {
    let mut out = Polynomial::default();
    let mut add = |m: Vec<(usize, u32)>, c: Rational| {
        let e = out.terms.entry(m.clone()).or_default();
        *e += c;
        if e.is_zero() {
            out.terms.remove(&m);
        }
    };
    for (m, c) in &p.terms {
        match m.as_slice() {
            [(v, 1)] if *v >= n_in => {
                let j = v - n_in;
                add(Vec::new(), &er.c[j] * c);
                for (i, a) in er.m[j].iter().enumerate() {
                    if !a.is_zero() {
                        add(vec![(i, 1)], a * c);
                    }
                }
            }
            _ => add(m.clone(), c.clone()),
        }
    }
    out
}
