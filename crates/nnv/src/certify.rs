//! Exact checks of LP certificates, so that an LP answer prunes the search only when it is
//! proved.
//!
//! Every `f64` is a dyadic rational `m 2^e`, so sums of products of `f64` data are computed here
//! exactly as big integers scaled by a power of two (no rounding, no gcd). An LP over
//! `lo <= x <= hi`, `A x <= b` (all `f64`, hence exact rationals) gives multipliers `y >= 0` for
//! the rows; they are used as they are (any `y >= 0` is a valid multiplier vector; only the
//! conclusion is checked):
//!
//! * Infeasibility (Farkas): every feasible `x` has `(y^T A) x <= y^T b`, so if the minimum of
//!   `(y^T A) x` over the box exceeds `y^T b`, no `x` is feasible.
//! * Lower bound: every feasible `x` has `c·x = (c + y^T A) x - (y^T A) x >= min over the box of
//!   (c + y^T A) x - y^T b`; if that is `>= -offset`, then `c·x + offset >= 0` on the polytope.
//!
//! The box minimum of a linear form with exact coefficients `r` picks `lo_j` where `r_j >= 0`
//! and `hi_j` otherwise, which is exact. A certificate that fails to check (the float
//! multipliers were not good enough) is reported as a failure; the search then keeps the
//! branch instead of pruning it.

use crate::lp::Row;
use num_bigint::BigInt;
use num_traits::{Signed, Zero};
use std::cmp::Ordering;

/// The exact value `m 2^e` of a finite `f64`, or a sum of products of them.
#[derive(Clone, Debug, PartialEq)]
pub struct Dyadic {
    m: BigInt,
    e: i32,
}

impl Dyadic {
    pub fn zero() -> Dyadic {
        Dyadic {
            m: BigInt::zero(),
            e: 0,
        }
    }

    /// The exact value of `x`; `None` for NaN and infinities.
    pub fn from_f64(x: f64) -> Option<Dyadic> {
        if !x.is_finite() {
            return None;
        }
        if x == 0.0 {
            return Some(Dyadic::zero());
        }
        let bits = x.to_bits();
        let exp_bits = ((bits >> 52) & 0x7ff) as i32;
        let frac = bits & ((1u64 << 52) - 1);
        // Normal: (2^52 + frac) 2^(exp - 1075); subnormal: frac 2^(-1074).
        let (mant, e) = if exp_bits == 0 {
            (frac, -1074)
        } else {
            (frac | (1u64 << 52), exp_bits - 1075)
        };
        let m = BigInt::from(mant);
        Some(Dyadic {
            m: if x < 0.0 { -m } else { m },
            e,
        })
    }

    pub fn is_zero(&self) -> bool {
        self.m.is_zero()
    }

    pub fn signum(&self) -> Ordering {
        if self.m.is_zero() {
            Ordering::Equal
        } else if self.m.is_positive() {
            Ordering::Greater
        } else {
            Ordering::Less
        }
    }

    pub fn mul(&self, o: &Dyadic) -> Dyadic {
        Dyadic {
            m: &self.m * &o.m,
            e: self.e + o.e,
        }
    }

    pub fn add_assign(&mut self, o: &Dyadic) {
        if o.m.is_zero() {
            return;
        }
        if self.m.is_zero() {
            *self = o.clone();
            return;
        }
        match self.e.cmp(&o.e) {
            Ordering::Equal => self.m += &o.m,
            Ordering::Greater => {
                self.m <<= (self.e - o.e) as usize;
                self.e = o.e;
                self.m += &o.m;
            }
            Ordering::Less => self.m += &o.m << ((o.e - self.e) as usize),
        }
    }

    pub fn neg(&self) -> Dyadic {
        Dyadic {
            m: -&self.m,
            e: self.e,
        }
    }
}

/// `Σ a_i b_i` exactly (`None` if some value is not finite).
fn exact_dot<'a>(pairs: impl Iterator<Item = (f64, f64)> + 'a) -> Option<Dyadic> {
    let mut acc = Dyadic::zero();
    for (a, b) in pairs {
        if a == 0.0 || b == 0.0 {
            continue;
        }
        acc.add_assign(&Dyadic::from_f64(a)?.mul(&Dyadic::from_f64(b)?));
    }
    Some(acc)
}

/// `base + y^T A` per column and `y^T b`, exactly; multipliers below zero (float noise) are
/// dropped, which keeps the certificate valid.
fn combine(
    base: Option<&[f64]>,
    rows: &[Row],
    y: &[f64],
    n: usize,
) -> Option<(Vec<Dyadic>, Dyadic)> {
    if y.len() != rows.len() {
        return None;
    }
    let used: Vec<(usize, Dyadic)> = y
        .iter()
        .enumerate()
        .filter(|(_, &v)| v > 0.0)
        .map(|(i, &v)| Dyadic::from_f64(v).map(|d| (i, d)))
        .collect::<Option<_>>()?;
    let mut r = Vec::with_capacity(n);
    for j in 0..n {
        let mut acc = match base {
            Some(c) => Dyadic::from_f64(c[j])?,
            None => Dyadic::zero(),
        };
        for (i, yi) in &used {
            let a = rows[*i].a[j];
            if a != 0.0 {
                acc.add_assign(&yi.mul(&Dyadic::from_f64(a)?));
            }
        }
        r.push(acc);
    }
    let mut yb = Dyadic::zero();
    for (i, yi) in &used {
        yb.add_assign(&yi.mul(&Dyadic::from_f64(rows[*i].b)?));
    }
    Some((r, yb))
}

/// Exact minimum of `r · x` over the box.
fn box_min(r: &[Dyadic], lo: &[f64], hi: &[f64]) -> Option<Dyadic> {
    let mut acc = Dyadic::zero();
    for (j, rj) in r.iter().enumerate() {
        let v = match rj.signum() {
            Ordering::Equal => continue,
            Ordering::Greater => lo[j],
            Ordering::Less => hi[j],
        };
        acc.add_assign(&rj.mul(&Dyadic::from_f64(v)?));
    }
    Some(acc)
}

/// True if `y` proves `{lo <= x <= hi, A x <= b}` empty (exact check; see the module comment).
pub fn certifies_infeasible(lo: &[f64], hi: &[f64], rows: &[Row], y: &[f64]) -> bool {
    let n = lo.len();
    if (0..n).any(|j| lo[j] > hi[j]) {
        return true;
    }
    let Some((r, yb)) = combine(None, rows, y, n) else {
        return false;
    };
    let Some(mut m) = box_min(&r, lo, hi) else {
        return false;
    };
    m.add_assign(&yb.neg());
    m.signum() == Ordering::Greater
}

/// True if `y` proves `objective · x + Σ offset >= 0` on `{lo <= x <= hi, A x <= b}` (exact).
pub fn certifies_lower_bound(
    lo: &[f64],
    hi: &[f64],
    rows: &[Row],
    objective: &[f64],
    offset: &[f64],
    y: &[f64],
) -> bool {
    let n = lo.len();
    let Some((r, yb)) = combine(Some(objective), rows, y, n) else {
        return false;
    };
    let Some(mut m) = box_min(&r, lo, hi) else {
        return false;
    };
    m.add_assign(&yb.neg());
    let Some(off) = exact_dot(offset.iter().map(|&v| (v, 1.0))) else {
        return false;
    };
    m.add_assign(&off);
    m.signum() != Ordering::Less
}

// ---------------------------------------------------------------------------------------------
// Rigorous over-approximation (back-substitution with a-priori rounding error bounds).
// ---------------------------------------------------------------------------------------------

/// The bottom of a star for [`rigorous_bounds`] / [`rigorous_row_lower`]: on the box
/// `lo <= x <= hi` the exact pre-activations `z_j` of layer `layer` (under the star's decided
/// phases) satisfy `|z_j - (m_j · x + c_j)| <= err_j`; a `decided` neuron passes `z_j` on (its
/// phase is fixed on the star: active, or inactive with a zeroed row), the others apply ReLU.
pub struct StarMap<'a> {
    pub layer: usize,
    /// Row-major `n_cur x n_in`.
    pub m: &'a [f64],
    pub c: &'a [f64],
    pub err: &'a [f64],
    pub decided: &'a [bool],
    pub lo: &'a [f64],
    pub hi: &'a [f64],
}

/// Unit roundoff `2^-53` is half of `f64::EPSILON`; `gamma(k) >= k u / (1 - k u)` for the
/// lengths used here (`k u < 10^-6`) and includes a margin of a factor 2.
pub(crate) fn gamma(k: usize) -> f64 {
    (k as f64 + 2.0) * f64::EPSILON
}

/// A non-negative bound computed by sums of non-negative `f64` terms (fewer than `10^5`),
/// enlarged to cover their own rounding and any underflow.
pub(crate) fn up_bound(e: f64) -> f64 {
    (e * (1.0 + 1e-10) + 1e-290).next_up()
}

/// A lower bound of the exact `a - e` for `f64` values `a` and `e`.
pub(crate) fn sub_down(a: f64, e: f64) -> f64 {
    nn::interval::down(a - e)
}

/// A rigorous lower bound of `min over the box of f · x + k` (exact reals): the float box
/// minimum (each product rounded once, `n + 1` terms summed) minus `γ_{n+1} (|k| + Σ |f| |x|max)`.
pub fn box_min_down(f: &[f64], k: f64, lo: &[f64], hi: &[f64]) -> f64 {
    let (mut l, mut mag) = (k, k.abs());
    for j in 0..f.len() {
        let (p, q) = (f[j] * lo[j], f[j] * hi[j]);
        l += p.min(q);
        mag += f[j].abs() * lo[j].abs().max(hi[j].abs());
    }
    sub_down(l, up_bound(gamma(f.len() + 1) * mag))
}

/// A rigorous upper bound of `max over the box of f · x + k` (exact reals; see
/// [`box_min_down`]).
#[allow(clippy::needless_range_loop)] // parallel coefficient arrays
pub fn box_max_up(f: &[f64], k: f64, lo: &[f64], hi: &[f64]) -> f64 {
    let (mut u, mut mag) = (k, k.abs());
    for j in 0..f.len() {
        let (p, q) = (f[j] * lo[j], f[j] * hi[j]);
        u += p.max(q);
        mag += f[j].abs() * lo[j].abs().max(hi[j].abs());
    }
    nn::interval::up(u + up_bound(gamma(f.len() + 1) * mag))
}

/// Rigorous bounds of the star layer's exact pre-activations over the box from its map
/// (`m_j · x + c_j ± err_j`, the box range rounded outward); `s[j] >= |m_j · x + c_j|`.
#[allow(clippy::needless_range_loop)] // parallel coefficient arrays
pub(crate) fn star_layer_bounds(star: &StarMap, s: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = star.lo.len();
    let n_cur = star.c.len();
    let (mut bl, mut bu) = (vec![0.0; n_cur], vec![0.0; n_cur]);
    for j in 0..n_cur {
        let row = &star.m[j * n..(j + 1) * n];
        let (mut l, mut u) = (star.c[j], star.c[j]);
        for t in 0..n {
            let (p, q) = (row[t] * star.lo[t], row[t] * star.hi[t]);
            l += p.min(q);
            u += p.max(q);
        }
        let e = up_bound(star.err[j] + gamma(n + 1) * s[j]);
        bl[j] = sub_down(l, e);
        bu[j] = nn::interval::up(u + e);
    }
    (bl, bu)
}

/// Upper bounds of `|h_j|` for the post-activations of layer `t` given rigorous pre-activation
/// bounds.
fn h_abs_max(net: &nn::Network, star: &StarMap, t: usize, b: &(Vec<f64>, Vec<f64>)) -> Vec<f64> {
    let relu = net.layers[t].relu;
    (0..b.0.len())
        .map(|j| {
            if relu && !(t == star.layer && star.decided[j]) {
                b.1[j].max(0.0)
            } else {
                b.0[j].abs().max(b.1[j].abs())
            }
        })
        .collect()
}

/// Per neuron `o` of layer `t`: `(Σ_j |W_oj| hmax_j + |b_o|, Σ_j (w_hi - w_lo)_oj hmax_j +
/// (b_hi - b_lo)_o)`, the magnitude of its affine map and the width of its exact weights.
fn layer_magnitudes(net: &nn::Network, t: usize, hmax: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let layer = &net.layers[t];
    let ni = layer.inputs;
    let mut mag = vec![0.0; layer.outputs];
    let mut width = vec![0.0; layer.outputs];
    for o in 0..layer.outputs {
        let row = layer.row(o);
        let v: f64 = row.iter().zip(hmax).map(|(w, h)| w.abs() * h).sum();
        mag[o] = up_bound(v + layer.b[o].abs());
        if let Some(enc) = &layer.enclosure {
            let w: f64 = (0..ni)
                .map(|j| (enc.w_hi[o * ni + j] - enc.w_lo[o * ni + j]) * hmax[j])
                .sum();
            width[o] = up_bound(w + (enc.b_hi[o] - enc.b_lo[o]));
        }
    }
    (mag, width)
}

/// Rigorous pre-activation bounds of every layer from the star's layer to the last, with the
/// magnitudes the back-substitution needs.
pub struct RigorousBounds {
    /// `bounds[t - layer]`: lower and upper bounds of layer `t`'s pre-activations on the box.
    pub bounds: Vec<(Vec<f64>, Vec<f64>)>,
    /// `hmax[t - layer]`: bounds of `|h|` of layer `t`'s post-activations.
    hmax: Vec<Vec<f64>>,
    /// `mags[t - layer - 1]`: [`layer_magnitudes`] of layer `t > layer`.
    mags: Vec<(Vec<f64>, Vec<f64>)>,
    /// `s_j >= |m_j · x + c_j|` on the box, for the bottom substitution.
    s: Vec<f64>,
}

/// Rigorous bounds of every layer's pre-activations (exact network under the star's phases)
/// over the box, by back-substitution with [`lower_from`] for each neuron. The last layer's
/// bounds are needed for its ReLUs or for output magnitudes (`outputs`); otherwise they are left
/// infinite (cheaper: a star at the last hidden layer then needs only its own bounds).
///
/// With `coarse`, layer `star.layer + 1` is bounded by interval arithmetic instead (the sum of
/// `W_oj h_j` over the intervals of `h`, minus `γ_{n+1} (Σ_j |W_oj| |h_j|max + |b_o|)`):
/// looser but much cheaper, for a first attempt at a re-check.
#[allow(clippy::needless_range_loop)] // parallel coefficient arrays
pub fn rigorous_bounds(
    net: &nn::Network,
    star: &StarMap,
    outputs: bool,
    coarse: bool,
) -> RigorousBounds {
    rigorous_bounds_given(net, star, outputs, coarse, None)
}

/// [`rigorous_bounds`] with the bounds of layer `star.layer + 1` supplied by the caller
/// (`next`, which must be rigorous bounds of that layer's exact pre-activations on the box, as
/// the engine's incremental cache provides), which saves their construction, the costliest part.
pub(crate) fn rigorous_bounds_given(
    net: &nn::Network,
    star: &StarMap,
    outputs: bool,
    coarse: bool,
    next: Option<(Vec<f64>, Vec<f64>)>,
) -> RigorousBounds {
    let mut next = next;
    let n = star.lo.len();
    let k0 = star.layer;
    let xmax: Vec<f64> = (0..n)
        .map(|t| star.lo[t].abs().max(star.hi[t].abs()))
        .collect();
    let n_cur = net.layers[k0].outputs;
    let s: Vec<f64> = (0..n_cur)
        .map(|j| {
            let row = &star.m[j * n..(j + 1) * n];
            up_bound(row.iter().zip(&xmax).map(|(a, x)| a.abs() * x).sum::<f64>() + star.c[j].abs())
        })
        .collect();
    let (bl, bu) = star_layer_bounds(star, &s);
    let mut rb = RigorousBounds {
        bounds: vec![(bl, bu)],
        hmax: Vec::new(),
        mags: Vec::new(),
        s,
    };
    for t in k0 + 1..net.layers.len() {
        let prev = rb.bounds.last().expect("bottom");
        let hmax = h_abs_max(net, star, t - 1, prev);
        rb.mags.push(layer_magnitudes(net, t, &hmax));
        rb.hmax.push(hmax);
        let layer = &net.layers[t];
        let width = &rb.mags[t - k0 - 1].1;
        let (mut bl, mut bu) = (
            vec![f64::NEG_INFINITY; layer.outputs],
            vec![f64::INFINITY; layer.outputs],
        );
        let skip = t + 1 == net.layers.len() && !layer.relu && !outputs;
        if t == k0 + 1 {
            if let Some(b) = next.take() {
                rb.bounds.push(b);
                continue;
            }
        }
        if t == k0 + 1 && !skip && coarse {
            let (mag, width) = &rb.mags[0];
            let prev = &rb.bounds[0];
            let cur_relu = net.layers[k0].relu;
            let (hlo, hhi): (Vec<f64>, Vec<f64>) = (0..layer.inputs)
                .map(|j| {
                    if cur_relu && !star.decided[j] {
                        (prev.0[j].max(0.0), prev.1[j].max(0.0))
                    } else {
                        (prev.0[j], prev.1[j])
                    }
                })
                .unzip();
            for o in 0..layer.outputs {
                let (mut l, mut u) = (layer.b[o], layer.b[o]);
                for (j, &w) in layer.row(o).iter().enumerate() {
                    let (p, q) = (w * hlo[j], w * hhi[j]);
                    l += p.min(q);
                    u += p.max(q);
                }
                let e = up_bound(gamma(layer.inputs + 1) * mag[o] + width[o]);
                bl[o] = sub_down(l, e);
                bu[o] = nn::interval::up(u + e);
            }
            rb.bounds.push((bl, bu));
            continue;
        }
        if t == k0 + 1 && !skip {
            let (bl, bu) = first_layer_bounds(net, star, &rb, width);
            rb.bounds.push((bl, bu));
            continue;
        }
        for o in (0..layer.outputs).filter(|_| !skip) {
            let row = layer.row(o).to_vec();
            let neg: Vec<f64> = row.iter().map(|v| -v).collect();
            let (f, k) = lower_from(net, star, &rb, t - 1, row, layer.b[o], width[o]);
            bl[o] = box_min_down(&f, k, star.lo, star.hi);
            let (f, k) = lower_from(net, star, &rb, t - 1, neg, -layer.b[o], width[o]);
            bu[o] = -box_min_down(&f, k, star.lo, star.hi);
        }
        rb.bounds.push((bl, bu));
    }
    let last = net.layers.len() - 1;
    rb.hmax
        .push(h_abs_max(net, star, last, &rb.bounds[last - k0]));
    rb
}

/// The bounds of layer `star.layer + 1`: [`lower_from`] specialised to one relaxation step and
/// the bottom, with the star's map transposed so every coefficient is one contiguous dot
/// product (the same terms and error bounds, in a different order of summation, which the
/// bounds do not depend on).
fn first_layer_bounds(
    net: &nn::Network,
    star: &StarMap,
    rb: &RigorousBounds,
    width: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let n = star.lo.len();
    let k0 = star.layer;
    let cur = &net.layers[k0];
    let next = &net.layers[k0 + 1];
    let ni = next.inputs;
    let (bl0, bu0) = &rb.bounds[0];
    // Per neuron: slope for a positive coefficient (`lam`), slope for a negative one (`kk`),
    // the lower end `l` of the triangle (0 when not a triangle), and `max |z|`.
    let (mut lam, mut kk, mut tl, mut zmax) =
        (vec![0.0; ni], vec![0.0; ni], vec![0.0; ni], vec![0.0; ni]);
    for j in 0..ni {
        let (l, u) = (bl0[j], bu0[j]);
        zmax[j] = l.abs().max(u.abs());
        if !cur.relu || star.decided[j] || l >= 0.0 {
            lam[j] = 1.0;
            kk[j] = 1.0;
        } else if u <= 0.0 {
        } else {
            lam[j] = if u > -l { 1.0 } else { 0.0 };
            kk[j] = slope_up(l, u);
            tl[j] = l;
        }
    }
    let mut mt = vec![0.0; n * ni];
    for j in 0..ni {
        for q in 0..n {
            mt[q * ni + j] = star.m[j * n + q];
        }
    }
    let out = next.outputs;
    let (mut bl, mut bu) = (vec![0.0; out], vec![0.0; out]);
    let mut a_z = vec![0.0; ni];
    let mut f = vec![0.0; n];
    for o in 0..out {
        let row = next.row(o);
        for (sign, dst) in [(1.0, 0usize), (-1.0, 1)] {
            let (mut konst, mut off_mag, mut relax_err) = (sign * next.b[o], next.b[o].abs(), 0.0);
            for j in 0..ni {
                let c = sign * row[j];
                if c >= 0.0 {
                    a_z[j] = c * lam[j];
                } else {
                    let ck = c * kk[j];
                    a_z[j] = ck;
                    if tl[j] != 0.0 {
                        let off = -(ck * tl[j]);
                        konst += off;
                        off_mag += off.abs();
                        relax_err += ck.abs() * zmax[j];
                    }
                }
            }
            let mut err = width[o]
                + 3.0 * f64::EPSILON * relax_err
                + gamma(ni + 1) * off_mag
                + (ni as f64) * 1e-300;
            let konst_before = konst.abs();
            let map_err = dot_lanes(&a_z, star.err, true);
            let map_mag = dot_lanes(&a_z, &rb.s, true);
            konst += dot_lanes(&a_z, star.c, false);
            for q in 0..n {
                f[q] = dot_lanes(&a_z, &mt[q * ni..(q + 1) * ni], false);
            }
            err += map_err + gamma(ni + 2) * (map_mag + konst_before) + ((n + ni) as f64) * 1e-300;
            let low = box_min_down(&f, sub_down(konst, up_bound(err)), star.lo, star.hi);
            if dst == 0 {
                bl[o] = low;
            } else {
                bu[o] = -low;
            }
        }
    }
    (bl, bu)
}

/// `Σ a_i b_i` (or `Σ |a_i| b_i`) with four independent partial sums (SIMD lanes); the
/// rounding bound `γ_n Σ |a_i b_i|` used with it does not depend on the order of summation.
fn dot_lanes(a: &[f64], b: &[f64], abs_a: bool) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            let v = if abs_a { x[l].abs() } else { x[l] };
            acc[l] += v * y[l];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += if abs_a { x.abs() } else { *x } * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `k >= u / (u - l)` (exact reals) for `l < 0 < u`: the upper ReLU relaxation `k (z - l)` on
/// `[l, u]` stays valid for any larger slope, so the rounded quotient is enlarged by
/// `(1 + 2 ε)` and one ulp (each of the two roundings loses at most a factor `1 + u`).
pub(crate) fn slope_up(l: f64, u: f64) -> f64 {
    ((u / (u - l)) * (1.0 + 2.0 * f64::EPSILON)).next_up()
}

/// A linear lower bound `f · x + k` (exact reals, valid on the box wherever the star map is)
/// of `a_h · h^(t) + konst`, where `h^(t)` are the post-activations of layer `t >= star.layer`
/// and the exact weights of `a_h · h^(t) + konst` differ from the given ones by at most
/// `err` in value. Every rounding of the float back-substitution is bounded a priori and
/// subtracted from the constant:
/// * ReLU relaxations: `c relu(z) >= c z` or `>= 0` for `c >= 0` (any `z`), exact for stable
///   neurons by the rigorous bounds, and `c relu(z) >= c k (z - l)` for `c < 0` with
///   `k >= u / (u - l)` ([`slope_up`]); the rounded coefficient `fl(c k)` and offset differ from
///   it by at most `3 ε |fl(c k)| max(|l|, |u|)` over `[l, u]`; the offsets' sum by
///   `γ (|konst| + Σ |offset|)`.
/// * A layer `z = W h + b`: the rounded `fl(a W)` differs from `a W` by `γ_{no} Σ_o |a_o| |W_oj|`
///   per coefficient, i.e. by `γ Σ_o |a_o| (Σ_j |W_oj| hmax_j)` in value, `fl(a · b)` by
///   `γ Σ |a_o| |b_o|`; inexact weights add `Σ_o |a_o| width_o`.
/// * The bottom `z = M x + c ± err`: `Σ |a_j| err_j + γ Σ_j |a_j| s_j` (`s_j >= |M_j x + c_j|`).
fn lower_from(
    net: &nn::Network,
    star: &StarMap,
    rb: &RigorousBounds,
    t_top: usize,
    a_h: Vec<f64>,
    konst: f64,
    err: f64,
) -> (Vec<f64>, f64) {
    let n = star.lo.len();
    let k0 = star.layer;
    let (mut t, mut a_h, mut konst, mut err) = (t_top, a_h, konst, err);
    loop {
        let layer = &net.layers[t];
        let (bl, bu) = &rb.bounds[t - k0];
        let len = a_h.len();
        let mut a_z = vec![0.0; len];
        let (mut off_mag, mut relax_err) = (konst.abs(), 0.0);
        for j in 0..len {
            let c = a_h[j];
            if c == 0.0 {
                continue;
            }
            let (l, u) = (bl[j], bu[j]);
            if !layer.relu || (t == k0 && star.decided[j]) || l >= 0.0 {
                a_z[j] = c;
            } else if u <= 0.0 {
                // relu(z) = 0 on the whole range.
            } else if c > 0.0 {
                if u > -l {
                    a_z[j] = c;
                }
            } else {
                let ck = c * slope_up(l, u);
                let off = -(ck * l);
                a_z[j] = ck;
                konst += off;
                off_mag += off.abs();
                relax_err += ck.abs() * l.abs().max(u.abs());
            }
        }
        err += 3.0 * f64::EPSILON * relax_err + gamma(len + 1) * off_mag + (len as f64) * 1e-300;
        if t == k0 {
            let mut f = vec![0.0; n];
            let (mut map_err, mut map_mag) = (0.0, konst.abs());
            for (j, &aj) in a_z.iter().enumerate() {
                if aj == 0.0 {
                    continue;
                }
                let row = &star.m[j * n..(j + 1) * n];
                for q in 0..n {
                    f[q] += aj * row[q];
                }
                konst += aj * star.c[j];
                map_err += aj.abs() * star.err[j];
                map_mag += aj.abs() * rb.s[j];
            }
            err += map_err + gamma(len + 2) * map_mag + ((n + len) as f64) * 1e-300;
            return (f, sub_down(konst, up_bound(err)));
        }
        // Through layer t: z^(t) = W h^(t-1) + b.
        let (mag, width) = &rb.mags[t - k0 - 1];
        let ni = layer.inputs;
        let mut next = vec![0.0; ni];
        let konst_before = konst.abs();
        let (mut step_mag, mut step_width) = (0.0, 0.0);
        for (o, &ao) in a_z.iter().enumerate() {
            if ao == 0.0 {
                continue;
            }
            for (acc, &w) in next.iter_mut().zip(layer.row(o)) {
                *acc += ao * w;
            }
            konst += ao * layer.b[o];
            step_mag += ao.abs() * mag[o];
            step_width += ao.abs() * width[o];
        }
        err += gamma(layer.outputs + 1) * (step_mag + konst_before)
            + step_width
            + ((ni + layer.outputs) as f64) * 1e-300;
        a_h = next;
        t -= 1;
    }
}

/// A linear lower bound `f · x + k` (exact reals) of `a_x · x + a_y · y` on the star, where `y`
/// is the exact network output (under the star's phases) and `a_x`, `a_y` are `f64`s; plus
/// `coeff_err · (Σ |x|max + Σ |y|max)` subtracted when the `f64` coefficients are within
/// `coeff_err` of exact ones.
pub fn rigorous_row_lower(
    net: &nn::Network,
    star: &StarMap,
    rb: &RigorousBounds,
    a_x: &[f64],
    a_y: &[f64],
    coeff_err: f64,
) -> (Vec<f64>, f64) {
    let last = net.layers.len() - 1;
    let (mut f, k) = lower_from(net, star, rb, last, a_y.to_vec(), 0.0, 0.0);
    let mut e = 0.0;
    for (q, &ax) in a_x.iter().enumerate() {
        let xm = star.lo[q].abs().max(star.hi[q].abs());
        f[q] += ax;
        e += f64::EPSILON * f[q].abs() * xm + coeff_err * xm;
    }
    if coeff_err > 0.0 {
        e += coeff_err * rb.hmax[last - star.layer].iter().sum::<f64>();
    }
    (f, sub_down(k, up_bound(e + 1e-300)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Rational;
    use proptest::prelude::*;

    fn to_rational(d: &Dyadic) -> Rational {
        let two = Rational::from_integer(BigInt::from(2));
        let p = num_traits::pow::Pow::pow(&two, d.e);
        Rational::from_integer(d.m.clone()) * p
    }

    proptest! {
        /// Dyadic sums of products equal the rational ones.
        #[test]
        fn dyadic_arithmetic_is_exact(v in proptest::collection::vec((-1e6f64..1e6, -1e-6f64..1e6), 1..12)) {
            let d = exact_dot(v.iter().copied()).unwrap();
            let q: Rational = v
                .iter()
                .map(|&(a, b)| Rational::from_float(a).unwrap() * Rational::from_float(b).unwrap())
                .sum();
            prop_assert_eq!(to_rational(&d), q);
        }
    }

    #[test]
    fn subnormals_and_signs() {
        for x in [5e-324, -5e-324, 1.5, -0.1, f64::MAX, f64::MIN_POSITIVE] {
            let d = Dyadic::from_f64(x).unwrap();
            assert_eq!(to_rational(&d), Rational::from_float(x).unwrap(), "{x}");
        }
        assert!(Dyadic::from_f64(f64::NAN).is_none());
    }

    #[test]
    fn certificates() {
        // x + y <= -1 on [0, 1]^2 is empty: y = (1) certifies it, y = (0) does not.
        let rows = [Row {
            a: vec![1.0, 1.0],
            b: -1.0,
        }];
        assert!(certifies_infeasible(
            &[0.0, 0.0],
            &[1.0, 1.0],
            &rows,
            &[1.0]
        ));
        assert!(!certifies_infeasible(
            &[0.0, 0.0],
            &[1.0, 1.0],
            &rows,
            &[0.0]
        ));
        // -x - y >= -1 under x + y <= 1: min of (-1, -1)·x is -1; with offset 1 it is >= 0.
        let rows = [Row {
            a: vec![1.0, 1.0],
            b: 1.0,
        }];
        let (lo, hi) = ([0.0, 0.0], [2.0, 2.0]);
        assert!(certifies_lower_bound(
            &lo,
            &hi,
            &rows,
            &[-1.0, -1.0],
            &[1.0],
            &[1.0]
        ));
        assert!(!certifies_lower_bound(
            &lo,
            &hi,
            &rows,
            &[-1.0, -1.0],
            &[0.9],
            &[1.0]
        ));
        // Without the row's multiplier only the box bound -4 is proved.
        assert!(!certifies_lower_bound(
            &lo,
            &hi,
            &rows,
            &[-1.0, -1.0],
            &[1.0],
            &[0.0]
        ));
        assert!(certifies_lower_bound(
            &lo,
            &hi,
            &rows,
            &[-1.0, -1.0],
            &[4.0],
            &[0.0]
        ));
    }
}
