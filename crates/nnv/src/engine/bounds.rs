//! Float pre-activation bounds of the layers from the star's on, for the over-approximation:
//! forward symbolic intervals, CROWN/DeepPoly-style back-substitution through the ReLU
//! relaxations down to the star's map (also of the disjuncts' output rows, many at once), and
//! the incrementally updated linear bounds of the next layer ([`crate::next_bounds`]); with the
//! per-layer weight tables they use.
//!
//! Not for: pruning. Apart from the next layer's cached bounds these are round-to-nearest
//! floats that only propose; `overapprox` decides, after a rigorous re-check.
//!
//! Where floating point enters, and why it is safe:
//! * The next layer's linear bounds (`next_bounds`) are cached per star and updated per
//!   decision; they carry rigorous error terms (map errors, rounded triangle slopes, the
//!   rounding of the sums and of every incremental update), so the pre-activation bounds of the
//!   layer after the star's are rigorous as computed and the re-checks in `overapprox` reuse
//!   them.

use super::star::{box_range, dot, Star};
use super::Search;
use crate::certify;
use crate::next_bounds::{map_magnitudes, NextLayerBounds, Relax};

/// Per layer from the star's: lower and upper pre-activation bounds.
pub(super) type LayerBoundsList = Vec<(Vec<f64>, Vec<f64>)>;
/// The next layer's cached linear bounds a [`Search::backsub_bounds`] result came from.
pub(super) type CachedNext = Option<std::sync::Arc<NextLayerBounds>>;
use nn::Network;

/// Every layer's weights transposed (see [`Search::weights_t`]).
pub fn transposed_weights(net: &Network) -> Vec<Vec<f64>> {
    net.layers
        .iter()
        .map(|l| {
            let mut t = vec![0.0; l.w.len()];
            for o in 0..l.outputs {
                for j in 0..l.inputs {
                    t[j * l.outputs + o] = l.w[o * l.inputs + j];
                }
            }
            t
        })
        .collect()
}

/// Positive and negative parts of every layer's weights (for symbolic interval products).
pub fn split_weights(net: &Network) -> Vec<(Vec<f64>, Vec<f64>)> {
    net.layers
        .iter()
        .map(|l| {
            (
                l.w.iter().map(|v| v.max(0.0)).collect(),
                l.w.iter().map(|v| v.min(0.0)).collect(),
            )
        })
        .collect()
}

impl Search<'_> {
    /// Pre-activation bounds `(lo, hi)` of every layer from the star's layer on, by forward
    /// symbolic intervals. For the star's own layer, decided neurons get exact bounds.
    /// Linear functions are stored coefficient-major (`s = n + 1` vectors over the neurons) so
    /// the layer products are contiguous dot products.
    pub(super) fn forward_bounds(&self, star: &Star) -> Vec<(Vec<f64>, Vec<f64>)> {
        let n = self.n_in();
        let s = n + 1;
        let layers = &self.net.layers;
        let layer = &layers[star.layer];
        let n_cur = layer.outputs;
        let (lo, hi) = (&star.lo, &star.hi);
        let mut out = Vec::with_capacity(layers.len() - star.layer);
        // lower[t][j], upper[t][j]: coefficient t of neuron j's post-activation bound.
        let mut lower = vec![vec![0.0; n_cur]; s];
        let mut upper = vec![vec![0.0; n_cur]; s];
        let (mut bl, mut bu) = (vec![0.0; n_cur], vec![0.0; n_cur]);
        for j in 0..n_cur {
            let z = &star.m[j * n..(j + 1) * n];
            let (zl, zu) = box_range(z, star.c[j], lo, hi);
            bl[j] = zl;
            bu[j] = zu;
            let exact = !layer.relu || star.decided(j) || zl >= 0.0;
            let coef = |t: usize| if t < n { z[t] } else { star.c[j] };
            if exact {
                for t in 0..s {
                    lower[t][j] = coef(t);
                    upper[t][j] = coef(t);
                }
            } else if zu > 0.0 {
                let k = zu / (zu - zl);
                for t in 0..s {
                    upper[t][j] = k * coef(t);
                }
                upper[n][j] -= k * zl;
                if zu > -zl {
                    for t in 0..s {
                        lower[t][j] = coef(t);
                    }
                }
            }
        }
        out.push((bl, bu));
        let rest = &layers[star.layer + 1..];
        for (idx, next) in rest.iter().enumerate() {
            let (wp, wn) = &self.split_weights[star.layer + 1 + idx];
            let no = next.outputs;
            let ni = next.inputs;
            let mut nl = vec![vec![0.0; no]; s];
            let mut nu = vec![vec![0.0; no]; s];
            for t in 0..s {
                let (lt, ut) = (&lower[t], &upper[t]);
                for o in 0..no {
                    let p = &wp[o * ni..(o + 1) * ni];
                    let q = &wn[o * ni..(o + 1) * ni];
                    let (mut a, mut b) = (0.0, 0.0);
                    for k in 0..ni {
                        a += p[k] * lt[k] + q[k] * ut[k];
                        b += p[k] * ut[k] + q[k] * lt[k];
                    }
                    nl[t][o] = a;
                    nu[t][o] = b;
                }
            }
            for o in 0..no {
                nl[n][o] += next.b[o];
                nu[n][o] += next.b[o];
            }
            let (mut bl, mut bu) = (vec![0.0; no], vec![0.0; no]);
            for o in 0..no {
                let (mut l, mut u) = (nl[n][o], nu[n][o]);
                for t in 0..n {
                    let (a, b) = (nl[t][o], nu[t][o]);
                    l += (a * lo[t]).min(a * hi[t]);
                    u += (b * lo[t]).max(b * hi[t]);
                }
                bl[o] = l;
                bu[o] = u;
            }
            let is_last = idx + 1 == rest.len();
            if next.relu && !is_last {
                for o in 0..no {
                    let (l, u) = (bl[o], bu[o]);
                    if l >= 0.0 {
                        continue;
                    }
                    if u <= 0.0 {
                        for t in 0..s {
                            nl[t][o] = 0.0;
                            nu[t][o] = 0.0;
                        }
                        continue;
                    }
                    let k = u / (u - l);
                    for col in nu.iter_mut() {
                        col[o] *= k;
                    }
                    nu[n][o] -= k * l;
                    if u <= -l {
                        for col in nl.iter_mut() {
                            col[o] = 0.0;
                        }
                    }
                }
            }
            out.push((bl, bu));
            lower = nl;
            upper = nu;
        }
        out
    }

    /// Pre-activation bounds of every layer from the star's layer on, each neuron bounded by
    /// back-substitution through the relaxations of the layers before it (CROWN/DeepPoly style
    /// with the star's exact affine map at the bottom).
    /// Also the next layer's cached linear bounds the second entry came from (if any).
    pub(super) fn backsub_bounds(&self, star: &mut Star) -> (LayerBoundsList, CachedNext) {
        let layers = &self.net.layers;
        let k0 = star.layer;
        // Rigorous bounds of the star's layer and (from the cache, which carries its rounding
        // errors) of the next one: they serve the rigorous re-check as they are.
        let decided = star.decided_flags();
        let map = star.map(&decided);
        let s_mag = map_magnitudes(&map);
        let mut out = vec![certify::star_layer_bounds(&map, &s_mag)];
        let mut cached = None;
        if k0 + 1 < layers.len() {
            let h_max: Vec<f64> = if layers[k0 + 1].enclosure.is_some() {
                let (bl, bu) = &out[0];
                (0..bl.len())
                    .map(|j| {
                        if layers[k0].relu && !decided[j] {
                            bu[j].max(0.0)
                        } else {
                            bl[j].abs().max(bu[j].abs())
                        }
                    })
                    .collect()
            } else {
                Vec::new()
            };
            let nb = self.next_layer_bounds(star, &out[0].clone(), &s_mag);
            out.push(nb.layer_bounds(self.net, &star.lo, &star.hi, &h_max));
            cached = Some(nb);
        }
        let n = self.n_in();
        let (lo, hi) = (&star.lo, &star.hi);
        for t in k0 + 2..layers.len() {
            let layer = &layers[t];
            let needed = layer.relu || t + 1 < layers.len();
            let (mut bl, mut bu) = (vec![0.0; layer.outputs], vec![0.0; layer.outputs]);
            if needed {
                for o in 0..layer.outputs {
                    let row = layer.row(o);
                    let f = self.back_substitute_from(star, &out, t, row, layer.b[o]);
                    bl[o] = box_range(&f[..n], f[n], lo, hi).0;
                    let neg: Vec<f64> = row.iter().map(|v| -v).collect();
                    let f = self.back_substitute_from(star, &out, t, &neg, -layer.b[o]);
                    bu[o] = -box_range(&f[..n], f[n], lo, hi).0;
                    if bl[o] > bu[o] {
                        // Float noise on a (near) constant neuron.
                        std::mem::swap(&mut bl[o], &mut bu[o]);
                    }
                }
            }
            out.push((bl, bu));
        }
        (out, cached)
    }

    /// The next layer's linear bounds for the star, reusing (and updating) the parent's.
    /// `cur` are rigorous bounds of the star layer's pre-activations, `s_mag` its map
    /// magnitudes ([`map_magnitudes`]).
    fn next_layer_bounds(
        &self,
        star: &mut Star,
        cur: &(Vec<f64>, Vec<f64>),
        s_mag: &[f64],
    ) -> std::sync::Arc<NextLayerBounds> {
        let n = self.n_in();
        let k0 = star.layer;
        let layer = &self.net.layers[k0];
        let n_cur = layer.outputs;
        let decided = star.decided_flags();
        let states: Vec<Relax> = (0..n_cur)
            .map(|j| Relax::of(layer.relu, decided[j], cur.0[j], cur.1[j]))
            .collect();
        let changed: Option<Vec<usize>> = star
            .next_bounds
            .as_ref()
            .filter(|nb| nb.layer == k0)
            .map(|old| {
                (0..n_cur)
                    .filter(|&j| {
                        !old.states[j].still_good(states[j])
                            || star.m[j * n..(j + 1) * n] != old.m0[j * n..(j + 1) * n]
                            || star.c[j] != old.c0[j]
                    })
                    .collect()
            });
        // Updating costs twice a fresh sum per changed neuron (remove, add), and a fresh sum
        // runs row by row through the weights (cache friendly): rebuild when many changed.
        let fresh = changed.as_ref().is_none_or(|c| 6 * c.len() > n_cur);
        let map = star.map(&decided);
        if fresh {
            let nb = std::sync::Arc::new(NextLayerBounds::fresh(self.net, &map, states, s_mag));
            star.next_bounds = Some(nb.clone());
            return nb;
        }
        let old = star.next_bounds.as_ref().expect("cached");
        let changed = changed.expect("incremental");
        if changed.is_empty() {
            return old.clone();
        }
        let mut nb = (**old).clone();
        for j in changed {
            let col = &self.weights_t[k0 + 1][j * self.net.layers[k0 + 1].outputs..];
            nb.update(self.net, &map, j, states[j], col);
        }
        let nb = std::sync::Arc::new(nb);
        star.next_bounds = Some(nb.clone());
        nb
    }

    /// Coefficients (over the input, plus constant) of a linear lower bound of
    /// `a_h · h^(t-1) + konst`, where `h^(t-1)` is the post-activation of layer `t - 1`, on the star.
    fn back_substitute_from(
        &self,
        star: &Star,
        bounds: &[(Vec<f64>, Vec<f64>)],
        t: usize,
        a_h: &[f64],
        konst: f64,
    ) -> Vec<f64> {
        let mut konst = konst;
        let mut a = self.relax_back(star, bounds, t - 1, a_h, &mut konst);
        for r in (star.layer + 1..t).rev() {
            let layer = &self.net.layers[r];
            konst += dot(&a, &layer.b);
            let mut a_h = vec![0.0; layer.inputs];
            for (o, &ao) in a.iter().enumerate() {
                if ao == 0.0 {
                    continue;
                }
                for (j, &w) in layer.row(o).iter().enumerate() {
                    a_h[j] += ao * w;
                }
            }
            a = self.relax_back(star, bounds, r - 1, &a_h, &mut konst);
        }
        self.to_input(star, &a, konst)
    }

    /// Coefficients over `z^(t)` bounding `c · relu(z^(t))` from below (ReLU relaxation chosen
    /// by the sign of each coefficient); adds the relaxation offsets to `konst`.
    fn relax_back(
        &self,
        star: &Star,
        bounds: &[(Vec<f64>, Vec<f64>)],
        t: usize,
        a_h: &[f64],
        konst: &mut f64,
    ) -> Vec<f64> {
        let layer = &self.net.layers[t];
        let (bl, bu) = &bounds[t - star.layer];
        a_h.iter()
            .enumerate()
            .map(|(j, &c)| {
                if !layer.relu || (t == star.layer && star.decided(j)) {
                    return c;
                }
                let (l, u) = (bl[j], bu[j]);
                if l >= 0.0 {
                    c
                } else if u <= 0.0 {
                    0.0
                } else if c >= 0.0 {
                    if u > -l {
                        c
                    } else {
                        0.0
                    }
                } else {
                    let k = u / (u - l);
                    *konst -= c * k * l;
                    c * k
                }
            })
            .collect()
    }

    /// Substitutes the star's map `z^(k0) = M x + c` into coefficients over `z^(k0)`.
    fn to_input(&self, star: &Star, a: &[f64], konst: f64) -> Vec<f64> {
        let n = self.n_in();
        let mut f = vec![0.0; n + 1];
        let mut konst = konst;
        for (j, &aj) in a.iter().enumerate() {
            if aj == 0.0 {
                continue;
            }
            let row = &star.m[j * n..(j + 1) * n];
            for t in 0..n {
                f[t] += aj * row[t];
            }
            konst += aj * star.c[j] - aj.abs() * star.err[j];
        }
        f[n] = konst;
        f
    }

    /// Linear lower bounds (over the input, plus constant) of `g · y` on the star for several
    /// output rows `g` at once (each layer's weights are read once for all rows), where `y` is
    /// the network output; with `want_lambda`, also each row's coefficients over the star layer's
    /// post-activations (the sensitivity of the bound to each of its neurons).
    pub(super) fn back_substitute_rows(
        &self,
        star: &Star,
        bounds: &[(Vec<f64>, Vec<f64>)],
        gs: &[&[f64]],
        want_lambda: bool,
    ) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let layers = &self.net.layers;
        let last = layers.len() - 1;
        let k = gs.len();
        let mut konst = vec![0.0; k];
        let mut lambdas = vec![Vec::new(); k];
        let mut a: Vec<Vec<f64>> = gs
            .iter()
            .zip(konst.iter_mut())
            .map(|(g, kc)| {
                if layers[last].relu {
                    self.relax_back(star, bounds, last, g, kc)
                } else {
                    g.to_vec()
                }
            })
            .collect();
        for r in (star.layer + 1..=last).rev() {
            let layer = &layers[r];
            let mut a_h = vec![vec![0.0; layer.inputs]; k];
            for i in 0..k {
                konst[i] += dot(&a[i], &layer.b);
            }
            for o in 0..layer.outputs {
                let w = layer.row(o);
                for i in 0..k {
                    let ao = a[i][o];
                    if ao == 0.0 {
                        continue;
                    }
                    for (acc, &wj) in a_h[i].iter_mut().zip(w) {
                        *acc += ao * wj;
                    }
                }
            }
            if r - 1 == star.layer && want_lambda {
                lambdas.clone_from(&a_h);
            }
            a = a_h
                .iter()
                .zip(konst.iter_mut())
                .map(|(ah, kc)| self.relax_back(star, bounds, r - 1, ah, kc))
                .collect();
        }
        let fs = a
            .iter()
            .zip(&konst)
            .map(|(ai, &kc)| self.to_input(star, ai, kc))
            .collect();
        (fs, lambdas)
    }
}
