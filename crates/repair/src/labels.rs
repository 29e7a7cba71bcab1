//! Which actions are unsafe at an input: the training signal's labels.
//!
//! A network's action is the argmax of its outputs, and the properties this loop repairs (the
//! paper's NN property) constrain the outputs only through which one is largest. So action `a`
//! is unsafe at `x` when `(x, e_a)` (the one-hot output vector) is in the specification's
//! unsafe set.
//!
//! Floats enter here, and only here: labels are evaluated in `f64`, with every atom that does
//! not mention an output relaxed by `state_margin` times its gradient's 1-norm at the point
//! (to first order, the atom's value anywhere within `state_margin` per coordinate), so that inputs near the unsafe set count as unsafe too. A wrong label costs
//! reward or a round, never soundness: the loop's verdict is the exact verifier's, and
//! [`ActionLabeler::exactly_unsafe`] re-checks a label in rationals where a test needs it.

use nnv::poly::formula::{Lit, Nnf, PolySpec};
use nnv::Rational;

/// `p(z) <= slack(z)` (or `< slack(z)`), `p` in `f64`.
struct FloatAtom {
    terms: Vec<(Vec<(usize, i32)>, f64)>,
    strict: bool,
    /// Whether the atom is relaxed: atoms that mention outputs are not (their one-hot values
    /// decide ties exactly).
    relaxed: bool,
}

impl FloatAtom {
    fn value(&self, z: &[f64]) -> f64 {
        self.terms
            .iter()
            .map(|(m, c)| c * m.iter().map(|&(v, e)| z[v].powi(e)).product::<f64>())
            .sum()
    }

    /// The 1-norm of the gradient at `z`: to first order, the most `p` changes when every
    /// coordinate moves by at most 1.
    fn gradient_l1(&self, z: &[f64]) -> f64 {
        let mut g: Vec<(usize, f64)> = Vec::new();
        for (m, c) in &self.terms {
            for (k, &(v, e)) in m.iter().enumerate() {
                let mut d = c * f64::from(e) * z[v].powi(e - 1);
                for (j, &(w, f)) in m.iter().enumerate() {
                    if j != k {
                        d *= z[w].powi(f);
                    }
                }
                match g.iter_mut().find(|(u, _)| *u == v) {
                    Some((_, acc)) => *acc += d,
                    None => g.push((v, d)),
                }
            }
        }
        g.iter().map(|(_, d)| d.abs()).sum()
    }
}

pub struct ActionLabeler {
    atoms: Vec<FloatAtom>,
    unsafe_set: Nnf,
    n_in: usize,
    n_out: usize,
    spec: PolySpec,
    state_margin: f64,
}

impl ActionLabeler {
    pub fn new(spec: &PolySpec, state_margin: f64) -> ActionLabeler {
        let n_in = spec.n_inputs();
        let atoms = spec
            .atoms
            .iter()
            .map(|a| {
                let terms: Vec<(Vec<(usize, i32)>, f64)> = a
                    .poly
                    .terms
                    .iter()
                    .map(|(m, c)| {
                        let m = m.iter().map(|&(v, e)| (v, e as i32)).collect();
                        (m, nnv::region::to_f64(c))
                    })
                    .collect();
                FloatAtom {
                    terms,
                    strict: a.strict,
                    relaxed: !a.poly.mentions_outputs(n_in),
                }
            })
            .collect();
        ActionLabeler {
            atoms,
            unsafe_set: spec.unsafe_set.clone(),
            n_in,
            n_out: spec.n_outputs(),
            spec: spec.clone(),
            state_margin,
        }
    }

    pub fn n_actions(&self) -> usize {
        self.n_out
    }

    pub fn n_inputs(&self) -> usize {
        self.n_in
    }

    /// Per action: unsafe at `x` within the margin (`f64`; see the module comment).
    pub fn unsafe_actions(&self, x: &[f64]) -> Vec<bool> {
        let mut z: Vec<f64> = x.to_vec();
        z.resize(self.n_in + self.n_out, 0.0);
        // Values and slacks of the atoms that do not depend on the action, computed once; the
        // slack is `state_margin` times the gradient's 1-norm (first order: how far the atom
        // can move when every input moves by `state_margin`).
        let values: Vec<(f64, f64)> = self
            .atoms
            .iter()
            .map(|a| {
                if a.relaxed {
                    (a.value(&z), self.state_margin * a.gradient_l1(&z))
                } else {
                    (0.0, 0.0)
                }
            })
            .collect();
        (0..self.n_out)
            .map(|a| {
                for (j, v) in z[self.n_in..].iter_mut().enumerate() {
                    *v = f64::from(u8::from(j == a));
                }
                let holds = |l: Lit| {
                    let atom = &self.atoms[l.atom];
                    let (v, slack) = if atom.relaxed {
                        values[l.atom]
                    } else {
                        (atom.value(&z), 0.0)
                    };
                    // Positive literal: p <= 0 (< 0); negative: -p < 0 (<= 0).
                    let (v, strict) = if l.positive {
                        (v, atom.strict)
                    } else {
                        (-v, !atom.strict)
                    };
                    if strict {
                        v < slack
                    } else {
                        v <= slack
                    }
                };
                self.unsafe_set.eval(&holds)
            })
            .collect()
    }

    /// Whether action `a` is unsafe at `x` exactly (rational arithmetic, no margin): `x` is
    /// read exactly from its `f64` values.
    pub fn exactly_unsafe(&self, x: &[f64], a: usize) -> bool {
        let xr: Vec<Rational> = x
            .iter()
            .map(|v| Rational::from_float(*v).expect("finite inputs"))
            .collect();
        let y: Vec<Rational> = (0..self.n_out)
            .map(|j| Rational::from_integer(i64::from(u8::from(j == a)).into()))
            .collect();
        self.spec.is_unsafe(&xr, &y)
    }
}
