//! Linear bounds of the next layer's pre-activations over a star, updated incrementally as the
//! star's neurons are decided, with rigorous error terms carried along.
//!
//! For a star at layer `k0` (pre-activations `z_j = m_j · x + c_j ± err_j` on its box) and each
//! neuron `o` of layer `k0 + 1`, the cache holds `f64` linear functions `L_o(x)`, `U_o(x)` and
//! bounds `eL_o`, `eU_o` such that, for every `x` of the box (and of any sub-box), the exact
//! `Σ_j w_oj h_j(x)` (`h_j = relu(z_j)` for an undecided neuron, `z_j` for a decided one; the
//! `f64` weights) lies in `[L_o(x) - eL_o, U_o(x) + eU_o]`. So the pre-activation bounds that
//! [`NextLayerBounds::layer_bounds`] derives are valid for the exact network (under the star's
//! phases) and serve both the float over-approximation and its rigorous re-check (see
//! [`crate::certify`]); before this cache carried its errors, every re-check rebuilt those
//! bounds from scratch, which took most of the search time on 256-neuron layers.
//!
//! Error terms, per neuron `j` with slope `s` (the `f64` coefficient of `z_j` in the side's
//! relaxation):
//! * the map: `|s| err_j`;
//! * a triangle side `w relu(z) >= w k (z - l)` (`w < 0` for the lower side), valid on the
//!   rigorous range `[l, u]` for `k >= u / (u - l)` ([`crate::certify::slope_up`]): the rounded
//!   `fl(w k)` and offset differ from it by at most `3 ε |fl(w k)| max(|l|, |u|)`;
//! * the `f64` sums: a fresh build is a dot product of length `K + 1` per coefficient, bounded by
//!   `γ_{K+2} (Σ_j |s_j| s'_j + Σ_j |offset_j|)` (`s'_j >= |m_j x + c_j|` on the box) plus one
//!   rounding of the constant; an incremental update (remove the old contribution of a neuron,
//!   add the new one) rounds each product and each sum once, bounded by
//!   `ε Σ_t (|product_t| + |sum_t|) |x_t|max` (twice the unit roundoff).
//!
//! Terms of removed contributions are never subtracted (the bounds only grow, so they stay
//! valid; they are `~1e-13` relative, far below the search's margins). A value error bound
//! computed with the box at the time stays valid on the smaller boxes of descendants.

// Index loops over parallel coefficient arrays read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use crate::certify::{box_max_up, box_min_down, gamma, slope_up, sub_down, up_bound, StarMap};
use nn::Network;

/// How a neuron of the star's layer enters the next layer's linear bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Relax {
    /// `h = z` on the star (active, or decided inactive with a zeroed row).
    Exact,
    Zero,
    /// Unstable over the box with rigorous pre-activation range `[l, u]`.
    Triangle(f64, f64),
}

impl Relax {
    /// The relaxation of neuron `j` (decided or not) given rigorous bounds `[l, u]` of `z_j`.
    pub(crate) fn of(relu: bool, decided: bool, l: f64, u: f64) -> Relax {
        if !relu || decided || l >= 0.0 {
            Relax::Exact
        } else if u <= 0.0 {
            Relax::Zero
        } else {
            Relax::Triangle(l, u)
        }
    }

    /// `(lam, k, off, zmax)`: `relu(z) >= lam z` everywhere and `relu(z) <= k z + off` on the
    /// range (exact: `1, 1, 0`; zero: all `0`), and `max |z|` over the range (0 unless a
    /// triangle).
    fn slopes(self) -> (f64, f64, f64, f64) {
        match self {
            Relax::Exact => (1.0, 1.0, 0.0, 0.0),
            Relax::Zero => (0.0, 0.0, 0.0, 0.0),
            Relax::Triangle(l, u) => {
                let k = slope_up(l, u);
                let lam = if u > -l { 1.0 } else { 0.0 };
                (lam, k, -k * l, l.abs().max(u.abs()))
            }
        }
    }

    /// The triangle's `[l, u]`, if it is one.
    pub(crate) fn triangle(self) -> Option<(f64, f64)> {
        match self {
            Relax::Triangle(l, u) => Some((l, u)),
            _ => None,
        }
    }

    /// Can the cached relaxation `self` stand for `new`? A triangle over a wider interval that
    /// contains the new one is still valid (only looser); keeping it when the interval shrank by
    /// less than 10% saves the update.
    pub(crate) fn still_good(self, new: Relax) -> bool {
        match (self, new) {
            (Relax::Triangle(l0, u0), Relax::Triangle(l, u)) => {
                l0 <= l && u <= u0 && (u - l) >= 0.9 * (u0 - l0)
            }
            _ => self == new,
        }
    }
}

/// Lower/upper linear functions (over the input, `n + 1` coefficients per neuron, the bias not
/// included) of the pre-activations of layer `layer + 1`, as the sum of contributions of layer
/// `layer`'s neurons, with rigorous error bounds (see the module comment).
#[derive(Clone, Debug)]
pub(crate) struct NextLayerBounds {
    pub layer: usize,
    /// The star's layer map when the sums were built (rows of later-zeroed neurons included).
    pub m0: Vec<f64>,
    pub c0: Vec<f64>,
    pub states: Vec<Relax>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// Per neuron of layer `layer + 1`: how far the exact sum may lie below `lower` / above
    /// `upper`.
    pub err_lower: Vec<f64>,
    pub err_upper: Vec<f64>,
    /// `|x_t| <= xmax_t` on the box the sums were built on.
    xmax: Vec<f64>,
    /// Per output: `Σ_t |f_t| xmax_t + |f_n|` bounded above, for the lower / upper sums.
    mag_lower: Vec<f64>,
    mag_upper: Vec<f64>,
}

/// An upper bound of the exact value of a sum of at most 8 non-negative `f64` terms whose
/// computed (round-to-nearest) value is `x`: each addition loses at most a factor `1 + u`
/// (`u = 2^-53`), far less than the factor `1 + 10^-14` (itself rounded at most by `1 + u`);
/// `10^-300` covers underflow.
fn grow(x: f64) -> f64 {
    x * (1.0 + 1e-14) + 1e-300
}

/// `Σ |a_t| x_t` for non-negative `x`.
fn dot_abs(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(p, q)| p.abs() * q).sum()
}

/// `s_j >= |m_j · x + c_j|` on the box, per neuron of the star's layer.
pub(crate) fn map_magnitudes(star: &StarMap) -> Vec<f64> {
    let n = star.lo.len();
    let xmax: Vec<f64> = (0..n)
        .map(|t| star.lo[t].abs().max(star.hi[t].abs()))
        .collect();
    (0..star.c.len())
        .map(|j| {
            let row = &star.m[j * n..(j + 1) * n];
            up_bound(row.iter().zip(&xmax).map(|(a, x)| a.abs() * x).sum::<f64>() + star.c[j].abs())
        })
        .collect()
}

/// `Σ a_i b_i` with four independent partial sums (SIMD lanes); the rounding bound
/// `γ_n Σ |a_i b_i|` used with it does not depend on the order of summation.
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

impl NextLayerBounds {
    /// Builds the sums from scratch, output row by output row (contiguous dot products over the
    /// star's transposed map). `s_mag` is [`map_magnitudes`] of the star.
    pub(crate) fn fresh(
        net: &Network,
        star: &StarMap,
        states: Vec<Relax>,
        s_mag: &[f64],
    ) -> NextLayerBounds {
        let n = star.lo.len();
        let s = n + 1;
        let next = &net.layers[star.layer + 1];
        let ni = next.inputs;
        let xmax: Vec<f64> = (0..n)
            .map(|t| star.lo[t].abs().max(star.hi[t].abs()))
            .collect();
        let g = gamma(ni + 2);
        // Per neuron: the relaxation's slopes and offset, and the error weights: `e1` multiplies
        // `|slope|` (map error and the dot products' rounding), `e2` the magnitude of a
        // triangle side's weight (slope and offset rounding, the offsets' sum).
        let (mut lam, mut kk, mut off) = (vec![0.0; ni], vec![0.0; ni], vec![0.0; ni]);
        let (mut e1, mut e2) = (vec![0.0; ni], vec![0.0; ni]);
        for (j, st) in states.iter().enumerate() {
            let (l, k, o, zmax) = st.slopes();
            lam[j] = l;
            kk[j] = k;
            off[j] = o;
            e1[j] = star.err[j] + g * s_mag[j];
            e2[j] = 3.0 * f64::EPSILON * (1.0 + f64::EPSILON) * k * zmax + g * o.abs();
        }
        // The star's map transposed: coefficient t of every neuron is contiguous.
        let mut mt = vec![0.0; s * ni];
        for j in 0..ni {
            for t in 0..n {
                mt[t * ni + j] = star.m[j * n + t];
            }
            mt[n * ni + j] = star.c[j];
        }
        let no = next.outputs;
        let (mut lower, mut upper) = (vec![0.0; no * s], vec![0.0; no * s]);
        let (mut err_lower, mut err_upper) = (vec![0.0; no], vec![0.0; no]);
        let (mut mag_lower, mut mag_upper) = (vec![0.0; no], vec![0.0; no]);
        let (mut alpha, mut beta) = (vec![0.0; ni], vec![0.0; ni]);
        let (mut pos, mut neg) = (vec![0.0; ni], vec![0.0; ni]);
        let (mut abs_a, mut abs_b) = (vec![0.0; ni], vec![0.0; ni]);
        for o in 0..no {
            let w = next.row(o);
            // A positive weight takes the lower relaxation into the lower bound, a negative one
            // the upper relaxation (and vice versa for the upper bound); one product is 0.
            for j in 0..ni {
                let (p, q) = (w[j].max(0.0), w[j].min(0.0));
                pos[j] = p;
                neg[j] = -q;
                alpha[j] = p * lam[j] + q * kk[j];
                beta[j] = p * kk[j] + q * lam[j];
                abs_a[j] = alpha[j].abs();
                abs_b[j] = beta[j].abs();
            }
            let (fl, fu) = (
                &mut lower[o * s..(o + 1) * s],
                &mut upper[o * s..(o + 1) * s],
            );
            for t in 0..s {
                let col = &mt[t * ni..(t + 1) * ni];
                fl[t] = dot4(&alpha, col);
                fu[t] = dot4(&beta, col);
            }
            fl[n] -= dot4(&neg, &off);
            fu[n] += dot4(&pos, &off);
            err_lower[o] =
                up_bound(dot4(&abs_a, &e1) + dot4(&neg, &e2) + f64::EPSILON * fl[n].abs() + 1e-300);
            err_upper[o] =
                up_bound(dot4(&abs_b, &e1) + dot4(&pos, &e2) + f64::EPSILON * fu[n].abs() + 1e-300);
            mag_lower[o] = up_bound(dot_abs(&fl[..n], &xmax) + fl[n].abs());
            mag_upper[o] = up_bound(dot_abs(&fu[..n], &xmax) + fu[n].abs());
        }
        NextLayerBounds {
            layer: star.layer,
            m0: star.m.to_vec(),
            c0: star.c.to_vec(),
            states,
            lower,
            upper,
            err_lower,
            err_upper,
            xmax,
            mag_lower,
            mag_upper,
        }
    }

    /// Replaces neuron `j`'s contribution (its cached state and row) by the star's current one
    /// with relaxation `st`; `w_col[o]` is the weight from neuron `j` to neuron `o` of the next
    /// layer.
    pub(crate) fn update(
        &mut self,
        net: &Network,
        star: &StarMap,
        j: usize,
        st: Relax,
        w_col: &[f64],
    ) {
        let n = star.lo.len();
        let old_row = self.m0[j * n..(j + 1) * n].to_vec();
        let old = (self.states[j], self.c0[j]);
        self.add(net, w_col, old.0, &old_row, old.1, 0.0, -1.0);
        let row = &star.m[j * n..(j + 1) * n];
        self.add(net, w_col, st, row, star.c[j], star.err[j], 1.0);
        self.states[j] = st;
        self.m0[j * n..(j + 1) * n].copy_from_slice(row);
        self.c0[j] = star.c[j];
    }

    /// Adds `sign *` the contribution of a neuron (weights `w_col` into the next layer, relaxation `st`, map row `row`, offset
    /// `c`, map error `err_j`) to every output's sums. The rounding of the update is bounded
    /// with the magnitudes: each product `p_t` and each new sum `f_t` rounds once, `ε (Σ_t
    /// (|p_t| + |f_t|) X_t)` in value over the box `|x_t| <= X_t` the cache was built on (which
    /// contains every later box), where `Σ_t |p_t| X_t <= |slope| s_j` and `Σ_t |f_t| X_t` is
    /// bounded by the running magnitude (`mag_*`, grown by the triangle inequality).
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        net: &Network,
        w_col: &[f64],
        st: Relax,
        row: &[f64],
        c: f64,
        err_j: f64,
        sign: f64,
    ) {
        if st == Relax::Zero {
            return;
        }
        let n = row.len();
        let s = n + 1;
        let next = &net.layers[self.layer + 1];
        let (lam, k, off, zmax) = st.slopes();
        let s_j = up_bound(dot_abs(row, &self.xmax) + c.abs());
        let own_err = if sign > 0.0 { err_j } else { 0.0 };
        let relax = if sign > 0.0 {
            3.0 * f64::EPSILON * (1.0 + f64::EPSILON) * k * zmax
        } else {
            0.0
        };
        for o in 0..next.outputs {
            let w = w_col[o];
            if w == 0.0 {
                continue;
            }
            // The two sides' slopes and offsets (see `side`; one product of each sum is 0).
            let (p, q) = (w.max(0.0), w.min(0.0));
            let (sl, su) = (p * lam + q * k, p * k + q * lam);
            let (ol, ou) = (q * off, p * off);
            let (fl, fu) = (
                &mut self.lower[o * s..(o + 1) * s],
                &mut self.upper[o * s..(o + 1) * s],
            );
            let (a, b) = (sign * sl, sign * su);
            for t in 0..n {
                fl[t] += a * row[t];
                fu[t] += b * row[t];
            }
            fl[n] += sign * (sl * c + ol);
            fu[n] += sign * (su * c + ou);
            let (step_l, step_u) = (sl.abs() * s_j + ol.abs(), su.abs() * s_j + ou.abs());
            self.mag_lower[o] = grow(self.mag_lower[o] + step_l);
            self.mag_upper[o] = grow(self.mag_upper[o] + step_u);
            self.err_lower[o] = grow(
                self.err_lower[o]
                    + sl.abs() * own_err
                    + relax * -q
                    + f64::EPSILON * (2.0 * step_l + self.mag_lower[o]),
            );
            self.err_upper[o] = grow(
                self.err_upper[o]
                    + su.abs() * own_err
                    + relax * p
                    + f64::EPSILON * (2.0 * step_u + self.mag_upper[o]),
            );
        }
    }

    /// Rigorous bounds of the pre-activations of layer `layer + 1` over the box `lo..hi` (a
    /// sub-box of the ones the sums were built on). `h_max[j] >= |h_j|` is needed only for a
    /// layer with inexact weights (their enclosure widths).
    pub(crate) fn layer_bounds(
        &self,
        net: &Network,
        lo: &[f64],
        hi: &[f64],
        h_max: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let n = lo.len();
        let s = n + 1;
        let next = &net.layers[self.layer + 1];
        let ni = next.inputs;
        let (mut bl, mut bu) = (vec![0.0; next.outputs], vec![0.0; next.outputs]);
        for o in 0..next.outputs {
            let width = match &next.enclosure {
                Some(enc) => up_bound(
                    (0..ni)
                        .map(|j| (enc.w_hi[o * ni + j] - enc.w_lo[o * ni + j]) * h_max[j])
                        .sum::<f64>()
                        + (enc.b_hi[o] - enc.b_lo[o]),
                ),
                None => 0.0,
            };
            let fl = &self.lower[o * s..(o + 1) * s];
            let kl = fl[n] + next.b[o];
            let el = up_bound(self.err_lower[o] + width + f64::EPSILON * kl.abs());
            bl[o] = box_min_down(&fl[..n], sub_down(kl, el), lo, hi);
            let fu = &self.upper[o * s..(o + 1) * s];
            let ku = fu[n] + next.b[o];
            let eu = up_bound(self.err_upper[o] + width + f64::EPSILON * ku.abs());
            bu[o] = box_max_up(&fu[..n], nn::interval::up(ku + eu), lo, hi);
        }
        (bl, bu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::certify::star_layer_bounds;
    use crate::Rational;
    use nn::Layer;
    use num_traits::Zero;
    use proptest::prelude::*;

    fn q(v: f64) -> Rational {
        Rational::from_float(v).unwrap()
    }

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    const N: usize = 3;
    const K: usize = 7;
    const NEXT: usize = 5;

    /// The star of the test: map, errors, decided flags and box.
    struct TestStar {
        m: Vec<f64>,
        c: Vec<f64>,
        err: Vec<f64>,
        decided: Vec<bool>,
        lo: Vec<f64>,
        hi: Vec<f64>,
    }

    impl TestStar {
        fn map(&self) -> StarMap<'_> {
            StarMap {
                layer: 0,
                m: &self.m,
                c: &self.c,
                err: &self.err,
                decided: &self.decided,
                lo: &self.lo,
                hi: &self.hi,
            }
        }

        fn states(&self) -> Vec<Relax> {
            let map = self.map();
            let (bl, bu) = star_layer_bounds(&map, &map_magnitudes(&map));
            (0..K)
                .map(|j| Relax::of(true, self.decided[j], bl[j], bu[j]))
                .collect()
        }
    }

    /// The exact pre-activations of the next layer at `x` when the star layer's exact
    /// pre-activations are `m x + c + sign_j err_j`.
    fn exact_next(net: &Network, st: &TestStar, x: &[f64], signs: u32) -> Vec<Rational> {
        let h: Vec<Rational> = (0..K)
            .map(|j| {
                let mut z = q(st.c[j]);
                for t in 0..N {
                    z += q(st.m[j * N + t]) * q(x[t]);
                }
                let d = q(st.err[j]);
                z = if signs >> j & 1 == 1 { z + d } else { z - d };
                if st.decided[j] || z > Rational::zero() {
                    z
                } else {
                    Rational::zero()
                }
            })
            .collect();
        let l = &net.layers[1];
        (0..NEXT)
            .map(|o| (0..K).fold(q(l.b[o]), |acc, j| acc + q(l.w[o * K + j]) * &h[j]))
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]

        /// The cache's bounds, after a fresh build and any sequence of incremental updates
        /// (neurons decided active or inactive, the box shrunk), contain the exact next-layer
        /// pre-activations at the box's corners and at random points. With `stable` (positive
        /// weights and box, every neuron active) the bounds are tight up to rounding, so the
        /// check fails when the rounding terms are dropped.
        #[test]
        fn cached_bounds_contain_exact_values(
            seed in any::<u64>(),
            stable in any::<bool>(),
            actions in proptest::collection::vec((0usize..K, 0u8..3), 0..10),
            shrink in 0.05f64..0.45,
        ) {
            let mut rng = Rng(seed | 1);
            let draw = |rng: &mut Rng| {
                let v = rng.next();
                if stable { 0.1 + v } else { 2.0 * v - 1.0 }
            };
            let w0: Vec<f64> = (0..N * K).map(|_| draw(&mut rng)).collect();
            let b0: Vec<f64> = (0..K).map(|_| draw(&mut rng) / 3.0).collect();
            let w1: Vec<f64> = (0..K * NEXT).map(|_| draw(&mut rng)).collect();
            let b1: Vec<f64> = (0..NEXT).map(|_| draw(&mut rng) / 3.0).collect();
            let net = Network::new(vec![
                Layer::from_f64(N, K, w0.clone(), b0.clone(), true).unwrap(),
                Layer::from_f64(K, NEXT, w1.clone(), b1, false).unwrap(),
            ])
            .unwrap();
            let (lo, hi): (Vec<f64>, Vec<f64>) = if stable {
                (vec![1.0 / 3.0; N], vec![0.7; N])
            } else {
                (0..N).map(|_| {
                    let l = -rng.next();
                    (l, l + 0.1 + rng.next())
                }).unzip()
            };
            let mut st = TestStar {
                m: w0,
                c: b0,
                err: (0..K).map(|_| rng.next() * 1e-12).collect(),
                decided: vec![false; K],
                lo,
                hi,
            };
            let mut wt = vec![0.0; K * NEXT];
            for o in 0..NEXT {
                for j in 0..K {
                    wt[j * NEXT + o] = w1[o * K + j];
                }
            }
            let mut nb = NextLayerBounds::fresh(&net, &st.map(), st.states(), &map_magnitudes(&st.map()));
            for (j, action) in actions {
                match action {
                    0 => {
                        st.m[j * N..(j + 1) * N].iter_mut().for_each(|v| *v = 0.0);
                        st.c[j] = 0.0;
                        st.err[j] = 0.0;
                        st.decided[j] = true;
                    }
                    1 => st.decided[j] = true,
                    _ => {
                        for t in 0..N {
                            let d = shrink * (st.hi[t] - st.lo[t]) / 2.0;
                            st.lo[t] += d;
                            st.hi[t] -= d;
                        }
                    }
                }
                let states = st.states();
                for i in 0..K {
                    let row_changed = st.m[i * N..(i + 1) * N] != nb.m0[i * N..(i + 1) * N]
                        || st.c[i] != nb.c0[i];
                    if row_changed || !nb.states[i].still_good(states[i]) {
                        nb.update(&net, &st.map(), i, states[i], &wt[i * NEXT..]);
                    }
                }
            }
            let (bl, bu) = nb.layer_bounds(&net, &st.lo, &st.hi, &[]);
            let mut points: Vec<Vec<f64>> = (0..1usize << N)
                .map(|mask| (0..N).map(|t| if mask >> t & 1 == 1 { st.hi[t] } else { st.lo[t] }).collect())
                .collect();
            for _ in 0..6 {
                points.push((0..N).map(|t| st.lo[t] + rng.next() * (st.hi[t] - st.lo[t])).collect());
            }
            for (k, x) in points.iter().enumerate() {
                for signs in [0u32, u32::MAX, (k as u32).wrapping_mul(0x9e37_79b9)] {
                    let z = exact_next(&net, &st, x, signs);
                    for o in 0..NEXT {
                        prop_assert!(q(bl[o]) <= z[o], "lower bound {} above exact at {x:?}", bl[o]);
                        prop_assert!(z[o] <= q(bu[o]), "upper bound {} below exact at {x:?}", bu[o]);
                    }
                }
            }
        }
    }
}
