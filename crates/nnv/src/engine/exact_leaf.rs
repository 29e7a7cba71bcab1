//! A leaf refuted in exact arithmetic, for the proof certificate: when the leaf LP (in `f64`,
//! with its tolerances) leaves a disjunct feasible, typically nearly tied outputs of an exactly
//! empty region, the checker's own rows of the leaf are built exactly and an exact rational
//! simplex looks for a Farkas vector over them (docs/certificate.md, `leaf`: the rows `R`, the
//! disjunct's atoms, then the phase rows of every ReLU neuron).
//!
//! No float enters: the rows are the exact network's affine forms under the star's pattern, and
//! the vector is checked exactly before it is returned (as the checker will).

use super::star::Star;
use super::Search;
use crate::cert;
use crate::poly::exact_simplex;
use crate::poly::relax::RInterval;
use crate::query::GroupDisjunct;
use crate::spec::{LinearAtom, LinearExpr, Rel, Var};
use crate::Rational;
use num_traits::{Signed, Zero};

/// Rows of at most this many cells are tried (the exact simplex's cost grows quickly).
const MAX_CELLS: usize = 200_000;

impl Search<'_> {
    /// Multipliers refuting disjunct `d` on the leaf `star` exactly, indexed as the checker reads
    /// a `leaf` entry (the star's rows `R`, then `d`'s atoms, then the phase rows), or `None`.
    pub(super) fn exact_leaf_proof(&self, star: &Star, d: &GroupDisjunct) -> Option<cert::Sparse> {
        let n = self.n_in();
        // The group's input rows are the first rows of `R` (in order); the star's split rows
        // after them get no weight (the phase rows below cover them).
        let group: Vec<LinearAtom> = self
            .group
            .input_atoms
            .iter()
            .filter(|a| !crate::query::is_input_bound(a))
            .cloned()
            .collect();
        if group.len() > star.rows.len() {
            return None;
        }
        let (phase_rows, y_map) = self.exact_forms(&star.pattern)?;
        let mut rows: Vec<LinearAtom> = Vec::new();
        let mut index: Vec<usize> = Vec::new();
        for (i, a) in group.into_iter().enumerate() {
            rows.push(non_strict(a));
            index.push(i);
        }
        let r_len = star.rows.len();
        for (k, a) in d.atoms.iter().enumerate() {
            let mut expr = LinearExpr::default();
            expr.constant = a.expr.constant.clone();
            for (v, c) in &a.expr.terms {
                match v {
                    Var::Input(i) => add(&mut expr, *i, c),
                    Var::Output(j) => {
                        let (m, k0) = y_map.get(*j)?;
                        for (i, mi) in m.iter().enumerate() {
                            add(&mut expr, i, &(c * mi));
                        }
                        expr.constant += c * k0;
                    }
                }
            }
            rows.push(LinearAtom { expr, rel: a.rel });
            index.push(r_len + k);
        }
        let base = r_len + d.atoms.len();
        for (p, r) in phase_rows.into_iter().enumerate() {
            rows.push(r);
            index.push(base + p);
        }
        if rows.len() * (n + 1) > MAX_CELLS {
            return None;
        }
        let x: Vec<RInterval> = star
            .lo
            .iter()
            .zip(&star.hi)
            .map(|(l, h)| {
                Some(RInterval::new(
                    Rational::from_float(*l)?,
                    Rational::from_float(*h)?,
                ))
            })
            .collect::<Option<_>>()?;
        // The float LP's decisive rows (tight at its point, or its Farkas vector's support)
        // seed the exact simplex's constraint generation: a thin leaf has hundreds of phase
        // rows of which a few decide, and unseeded rounds add them 16 at a time.
        let (_, hint) = crate::poly::exact_lp::check_infeasible_with_hint(self.lp, &x, &rows, n);
        let y = exact_simplex::farkas_seeded(&x, &rows, &hint)?;
        Some(
            y.iter()
                .zip(&index)
                .filter(|(v, _)| v.is_positive())
                .map(|(v, i)| (*i, logic::decimal::exact_text(v)))
                .collect::<std::collections::BTreeMap<usize, String>>()
                .into_iter()
                .collect(),
        )
    }

    /// The exact phase rows of every ReLU neuron under `pattern` (layer by layer, `-z_j <= 0`
    /// active, `z_j <= 0` inactive) and the output map `(m_j, k_j)`: `y_j = m_j · x + k_j`.
    #[allow(clippy::type_complexity)]
    fn exact_forms(
        &self,
        pattern: &[Vec<i8>],
    ) -> Option<(Vec<LinearAtom>, Vec<(Vec<Rational>, Rational)>)> {
        let n = self.n_in();
        // h as affine forms in x: (coefficients, constant); the input layer is x itself.
        let mut h: Vec<(Vec<Rational>, Rational)> = (0..n)
            .map(|i| {
                let mut c = vec![Rational::zero(); n];
                c[i] = Rational::from_integer(1.into());
                (c, Rational::zero())
            })
            .collect();
        let mut phase_rows = Vec::new();
        for (t, layer) in self.net.layers.iter().enumerate() {
            let mut z = Vec::with_capacity(layer.outputs);
            for o in 0..layer.outputs {
                let mut c = vec![Rational::zero(); n];
                let mut k = Rational::from_float(layer.b[o])?;
                for (w, (hc, hk)) in layer.row(o).iter().zip(&h) {
                    if *w == 0.0 {
                        continue;
                    }
                    let w = Rational::from_float(*w)?;
                    for (ci, hi) in c.iter_mut().zip(hc) {
                        if !hi.is_zero() {
                            *ci += &w * hi;
                        }
                    }
                    k += &w * hk;
                }
                z.push((c, k));
            }
            if layer.relu {
                for (j, (c, k)) in z.iter_mut().enumerate() {
                    let active = *pattern.get(t)?.get(j)? == 1;
                    let sign = if active { -1 } else { 1 };
                    let mut expr = LinearExpr::default();
                    for (i, ci) in c.iter().enumerate() {
                        add(&mut expr, i, &(ci * Rational::from_integer(sign.into())));
                    }
                    expr.constant = k.clone() * Rational::from_integer(sign.into());
                    phase_rows.push(LinearAtom { expr, rel: Rel::Le });
                    if !active {
                        c.iter_mut().for_each(|v| *v = Rational::zero());
                        *k = Rational::zero();
                    }
                }
            }
            h = z;
        }
        Some((phase_rows, h))
    }
}

fn add(e: &mut LinearExpr, i: usize, c: &Rational) {
    if c.is_zero() {
        return;
    }
    let v = e.terms.entry(Var::Input(i)).or_insert_with(Rational::zero);
    *v += c;
    if v.is_zero() {
        e.terms.remove(&Var::Input(i));
    }
}

/// The checker drops the strictness of input rows.
fn non_strict(mut a: LinearAtom) -> LinearAtom {
    a.rel = Rel::Le;
    a
}
