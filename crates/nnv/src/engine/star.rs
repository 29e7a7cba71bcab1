//! The star: a polytope of inputs (the input box plus rows added by ReLU splits) with the
//! affine map of the current layer's pre-activations on it, a rigorous bound on that map's
//! error, and the ReLU phases decided so far; the composition of its map with the next layer;
//! and the small float kernels (dot products, box ranges) the other modules evaluate it with.
//!
//! Not for: deciding anything about a star. The LPs are in `certified`, phase fixing in `fix`,
//! splitting in `split`, the over-approximation in `bounds` and `overapprox`; this module only
//! builds, composes and reads stars.
//!
//! Where floating point enters, and why it is safe:
//! * The star's map `M x + c` is `f64`. Each star carries, per neuron of its layer, a rigorous
//!   bound `err` on the difference between the float map and the exact pre-activation (under
//!   the star's decided phases) over its box: composition rounding by the dot-product bound
//!   `γ_{K+n+4} Σ|W||.|`, propagated errors `Σ|W| err`, and the enclosures of inexact weights
//!   (`Search::compose_error`). Split rows are `-(a·x) <= c + err` / `a·x <= -c + err`, rounded
//!   up, so the float polytope of a star contains the exact region of its pattern (the rows are
//!   added in `split`).

use super::Search;
use crate::cert;
use crate::certify;
use crate::lp::Row;
use crate::next_bounds::NextLayerBounds;
use std::sync::atomic::Ordering::Relaxed;

/// A star: polytope over inputs plus the affine map to the current layer.
#[derive(Clone, Debug)]
pub(super) struct Star {
    pub(super) layer: usize,
    pub(super) neuron: usize,
    /// Row-major `n_cur x n_in`.
    pub(super) m: Vec<f64>,
    pub(super) c: Vec<f64>,
    /// Per neuron of the current layer: a rigorous bound on `|z_exact(x) - (m x + c)|` over the
    /// star's box, where `z_exact` is the exact pre-activation under the star's decided phases
    /// (the float map's rounding and inexact weights; see [`Search::compose_error`]).
    pub(super) err: Vec<f64>,
    pub(super) lo: Vec<f64>,
    pub(super) hi: Vec<f64>,
    pub(super) rows: Vec<Row>,
    /// Points of the (relaxed) polytope: LP solutions and inherited witnesses. A neuron with
    /// points on both sides of zero is split without any LP.
    pub(super) points: Vec<Vec<f64>>,
    /// Indices (into the group's disjuncts) not yet excluded for this subtree.
    pub(super) live: Vec<usize>,
    /// Linear bounds of the next layer's pre-activations, updated incrementally per decision.
    pub(super) next_bounds: Option<std::sync::Arc<NextLayerBounds>>,
    /// ReLU phases decided so far, per layer (empty for layers without ReLU): 1 active,
    /// 0 inactive, -1 not yet decided. Complete at a leaf.
    pub(super) pattern: Vec<Vec<i8>>,
    /// Order in which the current layer's undecided neurons are taken (by the split score of the
    /// last over-approximation); `None`: index order.
    pub(super) order: Option<std::sync::Arc<Vec<usize>>>,
    /// Row multipliers of the star's (and its ancestors') optimal neuron LPs: any `y >= 0` gives
    /// a lower bound of every objective over the polytope, and rows are only ever appended, so
    /// an older `y` stays valid with zeros for the newer rows (see [`Search::dual_fix`]).
    pub(super) duals: Vec<Vec<f64>>,
    /// Per box bound (`2j`: lower of `x_j`, `2j + 1`: upper): a point of the star attaining it,
    /// from the last contraction (see [`Search::contract`]).
    pub(super) box_points: Vec<Option<Vec<f64>>>,
    /// The proof certificate's record of this star's decisions since its node began (filled
    /// only when [`Search::record`] is on; see [`crate::cert`]).
    pub(super) journal: Vec<cert::Step>,
    /// At a ReLU split: the steps of the node that ends in the split (the children's own
    /// journals start empty).
    pub(super) parent_journal: Vec<cert::Step>,
    /// How the star's node ends when a decision prunes it (`None`: every disjunct excluded).
    pub(super) end: Option<cert::End>,
}

/// What one decision did to a star.
pub(super) enum Step {
    Continue,
    Split(Box<Star>),
    Prune,
}

/// `Σ |a_i| x_i` for non-negative `x`.
pub(super) fn dot_abs(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(p, q)| p.abs() * q).sum()
}

/// A non-negative error bound computed in `f64`, enlarged to cover the rounding of its own
/// computation (sums of at most a few thousand non-negative terms) and underflow.
pub(super) fn safe_up(e: f64) -> f64 {
    (e * (1.0 + 1e-10) + 1e-300).next_up()
}

pub(super) fn dot(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(p, q)| p * q).sum()
}

/// `(min, max)` of `a·x + c` over the box.
pub(super) fn box_range(a: &[f64], c: f64, lo: &[f64], hi: &[f64]) -> (f64, f64) {
    let (mut l, mut u) = (c, c);
    for j in 0..a.len() {
        let (p, q) = (a[j] * lo[j], a[j] * hi[j]);
        l += p.min(q);
        u += p.max(q);
    }
    (l, u)
}

/// Largest `|x_j|` over the star's box, per input.
pub(super) fn box_abs_max(lo: &[f64], hi: &[f64]) -> Vec<f64> {
    lo.iter()
        .zip(hi)
        .map(|(l, h)| l.abs().max(h.abs()))
        .collect()
}

impl Search<'_> {
    /// Error bound of the first layer's `f64` map (nonzero only for inexact weights).
    pub(super) fn first_layer_error(&self) -> Vec<f64> {
        let l0 = &self.net.layers[0];
        let Some(enc) = &l0.enclosure else {
            return vec![0.0; l0.outputs];
        };
        let xmax = box_abs_max(&self.group.lo, &self.group.hi);
        (0..l0.outputs)
            .map(|o| {
                let w: f64 = (0..l0.inputs)
                    .map(|j| (enc.w_hi[o * l0.inputs + j] - enc.w_lo[o * l0.inputs + j]) * xmax[j])
                    .sum();
                safe_up(w + (enc.b_hi[o] - enc.b_lo[o]))
            })
            .collect()
    }

    /// Error bound of the next layer's `f64` map `m' = W m`, `c' = W c + b` (computed by
    /// [`Search::next_layer`] in this order) from the current one's, over the box:
    /// `err'_o = Σ_k |W_ok| err_k + γ (Σ_k |W_ok| s_k + |b_o|) + (inexact weights)`, with
    /// `s_k >= |m_k x + c_k|` on the box and `γ` the dot-product rounding bound of length
    /// `K + 1` (`K` neurons); inactive neurons contribute nothing (their output is exactly 0).
    fn compose_error(&self, star: &Star) -> Vec<f64> {
        self.compose_error_parts(
            star.layer + 1,
            &star.m,
            &star.c,
            &star.err,
            &star.lo,
            &star.hi,
        )
    }

    /// The map `m, c` of layer `t - 1`'s outputs composed with layer `t`: `(W m, W c + b)`,
    /// summed in the order [`Search::compose_error`] bounds.
    pub(super) fn compose(&self, t: usize, m: &[f64], c: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let next = &self.net.layers[t];
        let n = self.n_in();
        let mut m2 = vec![0.0; next.outputs * n];
        let mut c2 = next.b.clone();
        for o in 0..next.outputs {
            let w = next.row(o);
            let mo = &mut m2[o * n..(o + 1) * n];
            for (k, &wk) in w.iter().enumerate() {
                if wk == 0.0 {
                    continue;
                }
                let row = &m[k * n..(k + 1) * n];
                for j in 0..n {
                    mo[j] += wk * row[j];
                }
                c2[o] += wk * c[k];
            }
        }
        (m2, c2)
    }

    /// [`Search::compose_error`] for the map `m, c` (errors `err`) of layer `t - 1` over the
    /// box `lo..hi`.
    pub(super) fn compose_error_parts(
        &self,
        t: usize,
        m: &[f64],
        c: &[f64],
        err: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> Vec<f64> {
        let n = self.n_in();
        let next = &self.net.layers[t];
        let k = next.inputs;
        let xmax = box_abs_max(lo, hi);
        let s: Vec<f64> = (0..k)
            .map(|j| {
                let row = &m[j * n..(j + 1) * n];
                safe_up(dot_abs(row, &xmax) + c[j].abs())
            })
            .collect();
        let gamma = (k as f64 + n as f64 + 4.0) * f64::EPSILON;
        (0..next.outputs)
            .map(|o| {
                let w = next.row(o);
                let mut prop = 0.0;
                let mut mag = next.b[o].abs();
                for j in 0..k {
                    let a = w[j].abs();
                    prop += a * err[j];
                    mag += a * s[j];
                }
                let mut e = prop + gamma * mag;
                if let Some(enc) = &next.enclosure {
                    for j in 0..k {
                        e += (enc.w_hi[o * k + j] - enc.w_lo[o * k + j]) * (s[j] + err[j]);
                    }
                    e += enc.b_hi[o] - enc.b_lo[o];
                }
                safe_up(e)
            })
            .collect()
    }

    /// Root star of the group.
    pub(super) fn root(&self) -> Star {
        let l0 = &self.net.layers[0];
        Star {
            layer: 0,
            neuron: 0,
            m: l0.w.clone(),
            c: l0.b.clone(),
            err: self.first_layer_error(),
            lo: self.group.lo.clone(),
            hi: self.group.hi.clone(),
            rows: self.group.rows.clone(),
            points: Vec::new(),
            duals: Vec::new(),
            live: (0..self.group.disjuncts.len()).collect(),
            next_bounds: None,
            order: None,
            box_points: Vec::new(),
            journal: Vec::new(),
            parent_journal: Vec::new(),
            end: None,
            pattern: self
                .net
                .layers
                .iter()
                .map(|l| {
                    if l.relu {
                        vec![-1; l.outputs]
                    } else {
                        Vec::new()
                    }
                })
                .collect(),
        }
    }

    /// Composes the star with the next layer: its map becomes that layer's pre-activations
    /// (the error bound from the old map first), no neuron of the new layer decided yet.
    pub(super) fn next_layer(&self, star: &mut Star) {
        let (m, c) = self.compose(star.layer + 1, &star.m, &star.c);
        star.err = self.compose_error(star);
        star.m = m;
        star.c = c;
        star.layer += 1;
        self.progress.layer_entries[star.layer.min(7)].fetch_add(1, Relaxed);
        star.neuron = 0;
        star.order = None;
    }
}

impl Search<'_> {
    /// Appends a decision to the star's certificate record (when recording).
    pub(super) fn note(&self, star: &mut Star, step: impl FnOnce() -> cert::Step) {
        if self.record {
            star.journal.push(step());
        }
    }

    /// Sets how the star's node ends (when recording).
    pub(super) fn note_end(&self, star: &mut Star, end: impl FnOnce() -> cert::End) {
        if self.record {
            star.end = Some(end());
        }
    }
}

impl Star {
    /// The star's certificate node so far, ended by its recorded end (`Excluded` if none).
    pub(super) fn node(&mut self) -> cert::Node {
        let end = self.end.take().unwrap_or(cert::End::Excluded);
        cert::Node::new(std::mem::take(&mut self.journal), end)
    }

    /// Whether neuron `j` of the star's layer has a decided phase (the layer has ReLUs).
    pub(super) fn decided(&self, j: usize) -> bool {
        self.pattern[self.layer][j] != -1
    }

    /// Decides neuron `i` of the star's layer inactive: its output is 0 on the star.
    pub(super) fn zero_neuron(&mut self, i: usize, n: usize) {
        self.m[i * n..(i + 1) * n].iter_mut().for_each(|v| *v = 0.0);
        self.c[i] = 0.0;
        self.err[i] = 0.0;
        self.pattern[self.layer][i] = 0;
    }

    /// Decides neuron `i` of the star's layer active: its output is its pre-activation.
    pub(super) fn keep_neuron(&mut self, i: usize) {
        self.pattern[self.layer][i] = 1;
    }

    /// Per neuron of the star's layer: whether its phase is decided (false for a layer without
    /// ReLU).
    pub(super) fn decided_flags(&self) -> Vec<bool> {
        let n_cur = self.c.len();
        (0..n_cur)
            .map(|j| self.pattern[self.layer].get(j).is_some_and(|&p| p != -1))
            .collect()
    }

    /// The star as a [`certify::StarMap`] with its decided neurons.
    pub(super) fn map<'s>(&'s self, decided: &'s [bool]) -> certify::StarMap<'s> {
        certify::StarMap {
            layer: self.layer,
            m: &self.m,
            c: &self.c,
            err: &self.err,
            decided,
            lo: &self.lo,
            hi: &self.hi,
        }
    }

    /// The star's polytope as `A x <= b` including its box.
    pub(super) fn polytope(&self, n: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
        let mut a = Vec::with_capacity(2 * n + self.rows.len());
        let mut b = Vec::with_capacity(2 * n + self.rows.len());
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            a.push(e.clone());
            b.push(self.hi[j]);
            e[j] = -1.0;
            a.push(e);
            b.push(-self.lo[j]);
        }
        for r in &self.rows {
            a.push(r.a.clone());
            b.push(r.b);
        }
        (a, b)
    }
}
