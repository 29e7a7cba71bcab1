//! The relaxation of an `exclude` step (docs/certificate.md, "The relaxation"): bounds of the
//! current layer and of every later ReLU layer, each rounded outward to an `f64`, and the
//! back-substitution `lower(t, a, κ)` of a linear form of a layer's outputs to a lower bound
//! that is affine in `x`. Everything is dyadic: weights are `f32`/`f64` values, and so are the
//! rounded bounds, the slopes and the constants the rules introduce.

use crate::affine::{DForm, InBox};
use crate::fast::{interval_layer, FloatForms, FloatLayer, FloatNode};
use crate::number::{self, round, round_dyadic, Dir, Dyadic};
use crate::onnx::Network;
use num_bigint::BigInt;
use std::rc::Rc;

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
    /// `z` as the float tier reads it, if the caller has it already (else built here).
    pub forms: Option<Rc<FloatForms>>,
}

/// Pre-activation bounds `[l, u]` of one layer, and the slope `up(u / (u - l))` where
/// `l < 0 < u`.
#[derive(Clone)]
pub struct LayerBounds {
    l: Vec<Dyadic>,
    u: Vec<Dyadic>,
    s: Vec<Option<Dyadic>>,
}

/// Bounds of layer `k` (of `g`) and of every later ReLU layer (`None` for the others).
pub struct Bounds {
    layers: Vec<Option<LayerBounds>>,
    /// With the float tier: the node and the same bounds as `f64` (exact copies).
    float: FloatState,
}

/// The float tier's node and its copies of the layer bounds.
type FloatState = Option<(FloatNode, Vec<Option<FloatLayer>>)>;

impl Bounds {
    /// Whether some bound came from the float tier (or can be used by it).
    pub fn fast(&self) -> bool {
        self.float.is_some()
    }

    /// Layer `t`'s `(l, u)`, if the relaxation has bounds for it.
    pub fn layer(&self, t: usize) -> Option<(&[Dyadic], &[Dyadic])> {
        let b = self.layers.get(t)?.as_ref()?;
        Some((&b.l, &b.u))
    }
}

/// The `f64` copy of a layer's bounds; `mag` bounds `|h_j|`: `max(|l|, |u|)` at layer `k`
/// (where `h_j` is `g_j` or `relu(z_j)`), `max(u, 0)` at a later ReLU layer.
fn float_copy(b: &LayerBounds, at_k: bool, identity: &dyn Fn(usize) -> bool) -> Option<FloatLayer> {
    let f = |d: &Dyadic| d.to_f64();
    let l: Vec<f64> = b.l.iter().map(f).collect::<Option<_>>()?;
    let u: Vec<f64> = b.u.iter().map(f).collect::<Option<_>>()?;
    let s: Vec<f64> =
        b.s.iter()
            .map(|s| s.as_ref().map_or(Some(f64::NAN), f))
            .collect::<Option<_>>()?;
    let mag = l
        .iter()
        .zip(&u)
        .map(|(l, u)| match at_k {
            true => l.abs().max(u.abs()),
            false => u.max(0.0),
        })
        .collect();
    FloatLayer::new(l, u, &s, mag, identity)
}

/// Layer bounds from the float tier, with its slopes `up(u / down(u - l))` (any slope at
/// least `u / (u - l)` is valid); `None` if a value is not finite.
fn float_layer_bounds(l: &[f64], u: &[f64]) -> Option<LayerBounds> {
    let d = |v: &[f64]| {
        v.iter()
            .map(|x| Dyadic::from_f64(*x))
            .collect::<Option<Vec<_>>>()
    };
    let s = l
        .iter()
        .zip(u)
        .map(|(l, u)| match *l < 0.0 && *u > 0.0 {
            true => Dyadic::from_f64((u / (u - l).next_down()).next_up()).map(Some),
            false => Some(None),
        })
        .collect::<Option<_>>()?;
    Some(LayerBounds {
        l: d(l)?,
        u: d(u)?,
        s,
    })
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

    /// Whether neuron `j` of layer `k` is decided (or the layer has no ReLU).
    fn decided(&self, j: usize) -> bool {
        self.phase.get(j) != Some(&Phase::Undecided)
    }

    /// Bounds of the relaxation (rules 1 and 4); `interval` asks for layer `k + 1` by interval
    /// arithmetic; `fast` computes every layer it can with the float tier (rule 6).
    ///
    /// `given` (with back-substitution): `(j, l, u)` replacing neuron `j`'s bounds of layer
    /// `k` in the relaxation that layer `k + 1`'s bounds are built with (rule 4); each must be
    /// an undecided neuron of a ReLU layer with `[l, u]` containing its exact range.
    pub fn bounds(
        &self,
        interval: bool,
        fast: bool,
        given: Option<&[(usize, Dyadic, Dyadic)]>,
    ) -> Result<Bounds, String> {
        let n = self.net.layers.len();
        let mut layers: Vec<Option<LayerBounds>> = (0..n).map(|_| None).collect();
        let mut float = match fast {
            true => self.float_node().map(|node| {
                (
                    node,
                    (0..n).map(|_| None).collect::<Vec<Option<FloatLayer>>>(),
                )
            }),
            false => None,
        };
        let bk = self.layer_k_bounds(float.as_ref().map(|(node, _)| node))?;
        // Layer k + 1's bounds are built with the given bounds of layer k where listed; every
        // later layer and the atoms use layer k's own (whether or not k + 1 has a ReLU).
        let mut first = self.k + 1;
        if let Some(g) = given {
            let for_next = self.given_layer_k(&bk, g)?;
            self.set_layer_k(for_next, &mut layers, &mut float);
            if first < n {
                self.layer_into(first, interval, &mut layers, &mut float)?;
            }
            first += 1;
        }
        self.set_layer_k(bk, &mut layers, &mut float);
        for t in first..n {
            self.layer_into(t, interval, &mut layers, &mut float)?;
        }
        Ok(Bounds { layers, float })
    }

    /// Sets layer `k`'s bounds (and their float copy).
    fn set_layer_k(
        &self,
        b: LayerBounds,
        layers: &mut [Option<LayerBounds>],
        float: &mut FloatState,
    ) {
        let relu = self.net.layers[self.k].relu;
        if let Some((_, fl)) = float {
            fl[self.k] = float_copy(&b, true, &|j| !relu || self.decided(j));
        }
        layers[self.k] = Some(b);
    }

    /// Layer `t > k`'s bounds (rule 4) into `layers` (and their float copy): by the float tier
    /// where it has them, else exactly; nothing for a layer without ReLU.
    fn layer_into(
        &self,
        t: usize,
        interval: bool,
        layers: &mut Vec<Option<LayerBounds>>,
        float: &mut FloatState,
    ) -> Result<(), String> {
        if !self.net.layers[t].relu {
            return Ok(());
        }
        let quick = float
            .as_ref()
            .and_then(|(node, fl)| self.float_bounds(node, fl, t, interval))
            .and_then(|(l, u): (Vec<f64>, Vec<f64>)| float_layer_bounds(&l, &u));
        let b = match quick {
            Some(b) => b,
            None => self.exact_layer(layers, t, interval)?,
        };
        if let Some((_, fl)) = float {
            fl[t] = float_copy(&b, false, &|_| false);
        }
        layers[t] = Some(b);
        Ok(())
    }

    /// Layer `k`'s bounds by the float tier where it has them, else exactly.
    fn layer_k_bounds(&self, node: Option<&FloatNode>) -> Result<LayerBounds, String> {
        let quick = node
            .and_then(FloatNode::layer_k)
            .and_then(|(mut l, mut u)| {
                for j in (0..l.len()).filter(|j| self.inactive(*j)) {
                    (l[j], u[j]) = (0.0, 0.0);
                }
                float_layer_bounds(&l, &u)
            });
        match quick {
            Some(b) => Ok(b),
            None => self.exact_layer_k(),
        }
    }

    /// `own` with the given neurons' bounds replaced, each checked to contain `own` (valid
    /// bounds, so the given ones contain the exact range too) or else the exact range.
    fn given_layer_k(
        &self,
        own: &LayerBounds,
        given: &[(usize, Dyadic, Dyadic)],
    ) -> Result<LayerBounds, String> {
        let (mut l, mut u) = (own.l.clone(), own.u.clone());
        for (j, gl, gu) in given {
            let j = *j;
            if j >= l.len() || !self.net.layers[self.k].relu || self.decided(j) {
                return Err(format!(
                    "next_relax: neuron {j} is not an undecided neuron of ReLU layer {}",
                    self.k
                ));
            }
            let inside = |lo: &Dyadic, hi: &Dyadic| gl.cmp_to(lo).is_le() && gu.cmp_to(hi).is_ge();
            if !inside(&own.l[j], &own.u[j]) {
                let (lo, hi) = self.exact_range(j)?;
                if !inside(&lo, &hi) {
                    return Err(format!(
                        "next_relax: neuron {j}'s interval does not contain its range on the node"
                    ));
                }
            }
            (l[j], u[j]) = (gl.clone(), gu.clone());
        }
        layer_bounds(l, u)
    }

    /// The float tier's view of the node (`g_j = 0` for inactive neurons).
    fn float_node(&self) -> Option<FloatNode> {
        let forms = match &self.forms {
            Some(f) => f.clone(),
            None => Rc::new(FloatForms::new(self.z)?),
        };
        FloatNode::new(self.bx, forms, &|j| self.inactive(j))
    }

    /// Rule 1, exactly.
    fn exact_layer_k(&self) -> Result<LayerBounds, String> {
        let (mut l, mut u) = (Vec::new(), Vec::new());
        for j in 0..self.z.len() {
            let (lo, hi) = self.exact_range(j)?;
            l.push(lo);
            u.push(hi);
        }
        layer_bounds(l, u)
    }

    /// Neuron `j`'s exact range over the box, rounded outward (rule 1).
    fn exact_range(&self, j: usize) -> Result<(Dyadic, Dyadic), String> {
        if self.inactive(j) {
            return Ok((Dyadic::zero(), Dyadic::zero())); // g_j = h_j = 0
        }
        let g = &self.z[j];
        let (lo, den) = self.bx.min_d(g);
        let lo = rounded(&lo, den, Dir::Down)?;
        let (nhi, den) = self.bx.min_d(&g.neg());
        Ok((lo, rounded(&nhi.neg(), den, Dir::Up)?))
    }

    /// Rule 4 for layer `t > k`, exactly, from the bounds of the layers before it.
    fn exact_layer(
        &self,
        layers: &mut Vec<Option<LayerBounds>>,
        t: usize,
        interval: bool,
    ) -> Result<LayerBounds, String> {
        let layer = &self.net.layers[t];
        let (mut l, mut u) = (Vec::new(), Vec::new());
        if interval && t == self.k + 1 {
            let prev = layers[self.k].as_ref().ok_or("no layer bounds")?;
            let relu_k = self.net.layers[self.k].relu;
            let zero = Dyadic::zero();
            let h: Vec<(&Dyadic, &Dyadic)> = (0..prev.l.len())
                .map(|j| match relu_k && !self.decided(j) {
                    true => (max(&prev.l[j], &zero), max(&prev.u[j], &zero)),
                    false => (&prev.l[j], &prev.u[j]),
                })
                .collect();
            for (row, b) in layer.w.iter().zip(&layer.b) {
                let end = |low: bool| {
                    let terms = row
                        .iter()
                        .zip(&h)
                        .map(|(w, (hl, hu))| w.mul(if w.is_positive() == low { hl } else { hu }));
                    number::sum(terms.chain([b.clone()]))
                };
                l.push(
                    round_dyadic(&end(true), Dir::Down).ok_or("a bound is beyond the f64 range")?,
                );
                u.push(
                    round_dyadic(&end(false), Dir::Up).ok_or("a bound is beyond the f64 range")?,
                );
            }
        } else {
            let bounds = Bounds {
                layers: std::mem::take(layers),
                float: None,
            };
            let r = (|| {
                for (row, b) in layer.w.iter().zip(&layer.b) {
                    let lo = self.lower(&bounds, t - 1, row.clone(), b.clone())?;
                    let (n, den) = self.bx.min_d(&lo);
                    l.push(rounded(&n, den, Dir::Down)?);
                    let neg: Vec<Dyadic> = row.iter().map(Dyadic::neg).collect();
                    let lo = self.lower(&bounds, t - 1, neg, b.neg())?;
                    let (n, den) = self.bx.min_d(&lo);
                    u.push(rounded(&n.neg(), den, Dir::Up)?);
                }
                Ok::<(), String>(())
            })();
            *layers = bounds.layers;
            r?;
        }
        layer_bounds(l, u)
    }

    /// Layer `t`'s bounds by the float tier: intervals for `interval_next` at `k + 1`, else the
    /// float back-substitution of each row and its negation (`None`: the tier gives up).
    fn float_bounds(
        &self,
        node: &FloatNode,
        fl: &[Option<FloatLayer>],
        t: usize,
        interval: bool,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let layer = &self.net.layers[t];
        if interval && t == self.k + 1 {
            let prev = fl[self.k].as_ref()?;
            let relu_k = self.net.layers[self.k].relu;
            let h: Vec<(f64, f64)> = (0..prev.l.len())
                .map(|j| match relu_k && !self.decided(j) {
                    true => (prev.l[j].max(0.0), prev.u[j].max(0.0)),
                    false => (prev.l[j], prev.u[j]),
                })
                .collect();
            return interval_layer(&layer.wf, &layer.bf, &h);
        }
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for (row, b) in layer.wf.iter().zip(&layer.bf) {
            let (c, k) = node.lower(self.net, self.k, fl, t - 1, row.clone(), *b)?;
            lo.push(node.min(&c, k));
            let neg: Vec<f64> = row.iter().map(|w| -w).collect();
            let (c, k) = node.lower(self.net, self.k, fl, t - 1, neg, -b)?;
            hi.push(-node.min(&c, k));
        }
        Some((lo, hi))
    }

    /// `lower(t, a, 0)` by the float tier when `bounds` has it and `a` is all `f64` values.
    pub fn lower_fast(&self, bounds: &Bounds, t: usize, a: &[Dyadic]) -> Option<DForm> {
        let (node, fl) = bounds.float.as_ref()?;
        let a: Vec<f64> = a.iter().map(Dyadic::to_f64).collect::<Option<_>>()?;
        let (c, k) = node.lower(self.net, self.k, fl, t, a, 0.0)?;
        Some(DForm {
            c: c.iter()
                .map(|v| Dyadic::from_f64(*v))
                .collect::<Option<_>>()?,
            k: Dyadic::from_f64(k)?,
        })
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
