//! The relaxation of an `exclude` step (docs/certificate.md, "The relaxation"): bounds of the
//! current layer and of every later ReLU layer, each rounded outward to an `f64`, and the
//! back-substitution `lower(t, a, κ)` of a linear form of a layer's outputs to a lower bound
//! that is affine in `x`. Everything is dyadic: weights are `f32`/`f64` values, and so are the
//! rounded bounds, the slopes and the constants the rules introduce.

use crate::affine::{DForm, InBox};
use crate::number::{self, round, round_dyadic, Dir, Dyadic};
use crate::onnx::Network;
use num_bigint::BigInt;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Undecided,
    Active,
    Inactive,
}

/// What the relaxation reads of the walk's state.
pub struct View<'a> {
    pub net: &'a Network,
    pub bx: &'a InBox,
    pub k: usize,
    /// `z_j(x)` of layer `k`.
    pub z: &'a [DForm],
    pub phase: &'a [Phase],
}

/// Pre-activation bounds `[l, u]` of one layer, and the slope `up(u / (u - l))` where
/// `l < 0 < u`.
pub struct LayerBounds {
    l: Vec<Dyadic>,
    u: Vec<Dyadic>,
    s: Vec<Option<Dyadic>>,
}

/// Bounds of layer `k` (of `g`) and of every later ReLU layer (`None` for the others).
pub struct Bounds {
    layers: Vec<Option<LayerBounds>>,
}

fn rounded(num: &Dyadic, den: &BigInt, dir: Dir) -> Result<Dyadic, String> {
    round(&num.mantissa(), den, num.exponent(), dir)
        .ok_or_else(|| "a bound is beyond the f64 range".into())
}

fn layer_bounds(l: Vec<Dyadic>, u: Vec<Dyadic>) -> Result<LayerBounds, String> {
    let s = l
        .iter()
        .zip(&u)
        .map(|(l, u)| {
            if !(l.is_negative() && u.is_positive()) {
                return Ok(None);
            }
            let w = u.sub(l);
            round(
                &u.mantissa(),
                &w.mantissa(),
                u.exponent() - w.exponent(),
                Dir::Up,
            )
            .map(Some)
            .ok_or_else(|| "a slope is beyond the f64 range".to_string())
        })
        .collect::<Result<_, String>>()?;
    Ok(LayerBounds { l, u, s })
}

impl View<'_> {
    /// Whether `g_j = 0` at layer `k`: an inactive neuron of a ReLU layer.
    fn inactive(&self, j: usize) -> bool {
        self.net.layers[self.k].relu && self.phase.get(j) == Some(&Phase::Inactive)
    }

    /// Bounds of the relaxation; `interval` asks for layer `k + 1` by interval arithmetic.
    pub fn bounds(&self, interval: bool) -> Result<Bounds, String> {
        let mut layers: Vec<Option<LayerBounds>> =
            (0..self.net.layers.len()).map(|_| None).collect();
        let (mut l, mut u) = (Vec::new(), Vec::new());
        for (j, g) in self.z.iter().enumerate() {
            if self.inactive(j) {
                l.push(Dyadic::zero()); // g_j = h_j = 0
                u.push(Dyadic::zero());
                continue;
            }
            let (lo, den) = self.bx.min_d(g);
            l.push(rounded(&lo, den, Dir::Down)?);
            let (nhi, den) = self.bx.min_d(&g.neg());
            u.push(rounded(&nhi.neg(), den, Dir::Up)?);
        }
        layers[self.k] = Some(layer_bounds(l, u)?);
        for t in self.k + 1..self.net.layers.len() {
            let layer = &self.net.layers[t];
            if !layer.relu {
                continue;
            }
            let (mut l, mut u) = (Vec::new(), Vec::new());
            if interval && t == self.k + 1 {
                let prev = layers[self.k].as_ref().ok_or("no layer bounds")?;
                let relu_k = self.net.layers[self.k].relu;
                let zero = Dyadic::zero();
                let h: Vec<(&Dyadic, &Dyadic)> = (0..prev.l.len())
                    .map(
                        |j| match relu_k && self.phase.get(j) == Some(&Phase::Undecided) {
                            true => (max(&prev.l[j], &zero), max(&prev.u[j], &zero)),
                            false => (&prev.l[j], &prev.u[j]),
                        },
                    )
                    .collect();
                for (row, b) in layer.w.iter().zip(&layer.b) {
                    let end = |low: bool| {
                        let terms = row.iter().zip(&h).map(|(w, (hl, hu))| {
                            w.mul(if w.is_positive() == low { hl } else { hu })
                        });
                        number::sum(terms.chain([b.clone()]))
                    };
                    l.push(
                        round_dyadic(&end(true), Dir::Down)
                            .ok_or("a bound is beyond the f64 range")?,
                    );
                    u.push(
                        round_dyadic(&end(false), Dir::Up)
                            .ok_or("a bound is beyond the f64 range")?,
                    );
                }
            } else {
                let bounds = Bounds { layers };
                for (row, b) in layer.w.iter().zip(&layer.b) {
                    let lo = self.lower(&bounds, t - 1, row.clone(), b.clone())?;
                    let (n, den) = self.bx.min_d(&lo);
                    l.push(rounded(&n, den, Dir::Down)?);
                    let neg: Vec<Dyadic> = row.iter().map(Dyadic::neg).collect();
                    let lo = self.lower(&bounds, t - 1, neg, b.neg())?;
                    let (n, den) = self.bx.min_d(&lo);
                    u.push(rounded(&n.neg(), den, Dir::Up)?);
                }
                layers = bounds.layers;
            }
            layers[t] = Some(layer_bounds(l, u)?);
        }
        Ok(Bounds { layers })
    }

    /// `lower(t, a, κ)`: an affine lower bound of `a · h_t(x) + κ` valid on the node (`t >= k`).
    pub fn lower(
        &self,
        bounds: &Bounds,
        mut t: usize,
        mut a: Vec<Dyadic>,
        kappa: Dyadic,
    ) -> Result<DForm, String> {
        let mut consts = vec![kappa];
        loop {
            let relu = self.net.layers.get(t).ok_or("no such layer")?.relu;
            let lb = bounds.layers.get(t).and_then(Option::as_ref);
            for (j, c) in a.iter_mut().enumerate() {
                let decided = t == self.k && self.phase.get(j) != Some(&Phase::Undecided);
                if c.is_zero() || !relu || decided {
                    continue; // identity
                }
                let (Some(l), Some(u)) = (lb.and_then(|b| b.l.get(j)), lb.and_then(|b| b.u.get(j)))
                else {
                    return Err(format!("no bounds for neuron {j} of layer {t}"));
                };
                if !l.is_negative() {
                    continue; // identity
                }
                if !u.is_positive() {
                    *c = Dyadic::zero();
                } else if c.is_positive() {
                    // c relu(z) >= c z when u > -l, else >= 0.
                    if u.cmp_to(&l.neg()).is_le() {
                        *c = Dyadic::zero();
                    }
                } else {
                    // c relu(z) >= c s (z - l) with s >= u / (u - l), for c < 0.
                    let s = lb.and_then(|b| b.s.get(j).cloned().flatten());
                    let cs = c.mul(&s.ok_or(format!("no slope for neuron {j} of layer {t}"))?);
                    consts.push(cs.mul(l).neg());
                    *c = cs;
                }
            }
            if t <= self.k {
                if t < self.k || a.len() != self.z.len() {
                    return Err(format!("back-substitution below layer {}", self.k));
                }
                for (j, c) in a.iter_mut().enumerate() {
                    if self.inactive(j) {
                        *c = Dyadic::zero(); // g_j = 0
                    }
                }
                let mut f = DForm::combine(&a, self.z, self.net.inputs);
                consts.push(f.k);
                f.k = number::sum(consts);
                return Ok(f);
            }
            let layer = &self.net.layers[t];
            consts.push(number::dot(a.iter().zip(&layer.b)));
            a = layer
                .wt
                .iter()
                .map(|col| number::dot(a.iter().zip(col)))
                .collect();
            t -= 1;
        }
    }
}

fn max<'a>(a: &'a Dyadic, b: &'a Dyadic) -> &'a Dyadic {
    if a.cmp_to(b).is_ge() {
        a
    } else {
        b
    }
}
