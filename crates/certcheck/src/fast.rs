//! The float tier of the relaxation (docs/certificate.md, "The relaxation", rule 6; README
//! check 11): the rules' back-substitutions evaluated in `f64` with every rounding error
//! accounted for, so that each result is again a valid affine lower bound of the exact
//! network on the node, only slightly weaker than the exact one, at a fraction of its cost.
//!
//! Where floats enter and why that is safe: every value this module returns is a *bound*,
//! never an approximation. Sums and products of single values are rounded to nearest and then
//! moved one step outward (`next_down`/`next_up`), which puts them on the safe side of the
//! exact result. A computed coefficient (a dot product) is not rounded outward, since either
//! side may be the safe one; its error is bounded instead ([`dot`]) and charged to the
//! constant, times a bound of the magnitude of the variable it multiplies. Any non-finite
//! value makes the tier give up (`None`), and the caller then uses the exact rules.

use crate::affine::{DForm, InBox};
use crate::number::{round, Dir, Dyadic};
use crate::onnx::Network;
use std::rc::Rc;

/// The rounding-error bound of a sum of `n` products (or terms) whose absolute values add up
/// to `m` in `f64`.
///
/// Higham (Accuracy and Stability of Numerical Algorithms, 2nd ed., (3.5)): a dot product of
/// `n` terms summed in any order has error at most `γ_n Σ|a_i b_i|` (`γ_n = n u / (1 - n u)`,
/// `u = 2^-53`), plus `n η` for products that underflow (`η = 2^-1074`). The exact `Σ|a_i b_i|`
/// is at most `(m + n η) / (1 - γ_n)` for the computed sum `m` of the `|p_i|` (the same bound
/// applied to `|a|`, `|b|`). For `n u <= 2^-20`, `γ_n / (1 - γ_n)^2 <= 1.01 n u`, so
/// `3 n u m` covers the first part with room for the roundings in computing it, and
/// `(n + 1) 2^-1000` the underflow parts.
fn error_bound(m: f64, n: usize) -> f64 {
    let n = n as f64;
    m * (3.0 * n * (f64::EPSILON / 2.0)) + (n + 1.0) * TINY
}

/// `Σ_i f(a_i) b_i` in `f64` (eight partial sums, so that it vectorises), and a bound on its
/// error given `m >= Σ_i |f(a_i) b_i|`. In this order every product takes part in at most
/// `n / 8 + 10` additions, so `γ_{n+10}` bounds the error ([`error_bound`] with `n + 10`).
fn dot_with(a: &[f64], b: &[f64], m: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let mut acc = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let mut s = 0.0;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += f(*x) * y;
    }
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += f(x[l]) * y[l];
        }
    }
    (acc.iter().sum::<f64>() + s, error_bound(m, a.len() + 10))
}

fn dot(a: &[f64], b: &[f64], m: f64) -> (f64, f64) {
    dot_with(a, b, m, |x| x)
}

/// `Σ_j a_j rows_j` (rows of length `colmax.len()`) in `f64`, and per coordinate a bound on
/// its error: coordinate `i` is a recursive sum of `a.len()` products (zero ones are exact)
/// with `Σ_j |a_j w_ji| <= (Σ_j |a_j|) max_j |w_ji|` (`colmax`, with room in [`error_bound`]
/// for computing `Σ_j |a_j|` in `f64`). Dense on purpose: skipping zeros costs a branch per
/// term that is mispredicted more often than the product costs.
fn combine(a: &[f64], rows: &[Vec<f64>], colmax: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let len = colmax.len();
    let mut s = vec![0.0f64; len];
    let mut abs = 0.0;
    for (aj, row) in a.iter().zip(rows) {
        abs += aj.abs();
        for (s, r) in s.iter_mut().zip(&row[..len]) {
            *s += aj * r;
        }
    }
    let e = colmax
        .iter()
        .map(|c| error_bound(abs * c, a.len()))
        .collect();
    (s, e)
}

/// An upper bound of the exact value of a sum of `n` non-negative terms (products or single
/// values) whose `f64` sum is `s`: with one sign there is no cancellation, so the error is at
/// most `γ_n` times the exact value plus the underflow parts (see [`error_bound`]);
/// `2 (n + 2) u` covers `γ_n / (1 - γ_n)` and the rounding of this line.
fn upper(s: f64, n: usize) -> f64 {
    let n = n as f64;
    (s * (1.0 + 2.0 * (n + 2.0) * (f64::EPSILON / 2.0)) + (n + 1.0) * TINY).next_up()
}

/// A value at most `p`'s exact value when `p` is a rounded product `fl(x y) < 0`. Where the
/// product is normal, growing it by `1 + 4u` leaves a factor `(1 - u)^2 (1 + 4u) > 1` after
/// the two roundings; where it is subnormal, rounding errs by at most `η / 2` (`η = 2^-1074`)
/// and `- 2η` covers it (and is exact there, and harmless above).
fn below(p: f64) -> f64 {
    p * (1.0 + 2.0 * f64::EPSILON) - 2.0 * f64::from_bits(1)
}

/// `x` if `m`, else `y`, without a branch.
fn pick(m: bool, x: f64, y: f64) -> f64 {
    let m = u64::from(m).wrapping_neg();
    f64::from_bits((x.to_bits() & m) | (y.to_bits() & !m))
}

/// `2^-1000`.
const TINY: f64 = 9.332636185032189e-302;

/// A lower bound of a sum of terms: the `f64` sum less its error bound (Higham (4.4): recursive
/// summation of `n` terms errs by at most `γ_{n-1} Σ|x_i|`; the same slack as in [`dot`]).
#[derive(Default)]
struct LowerSum {
    s: f64,
    m: f64,
    n: usize,
}

impl LowerSum {
    fn add(&mut self, x: f64) {
        self.s += x;
        self.m += x.abs();
        self.n += 1;
    }

    fn value(&self) -> f64 {
        (self.s - error_bound(self.m, self.n)).next_down()
    }
}

fn down_sum(xs: impl IntoIterator<Item = f64>) -> f64 {
    let mut acc = LowerSum::default();
    xs.into_iter().for_each(|x| acc.add(x));
    acc.value()
}

/// An `f64` of a dyadic rounded in `dir` (`None` beyond the `f64` range).
fn rounded(d: &Dyadic, dir: Dir) -> Option<f64> {
    round(&d.mantissa(), &1.into(), d.exponent(), dir)?.to_f64()
}

/// Bounds of one layer as the float tier reads them: `[l, u]`, a bound `mag` of `|h_j|` on the
/// node, and the relaxation they give (rule 2): a coefficient `c > 0` on `h_j` becomes
/// `c pos_j`, a coefficient `c < 0` becomes `c neg_j` plus the constant `-c neg_j lrel_j`
/// (identity: `1, 1, 0`; zero for `u <= 0`: `0, 0, 0`; otherwise `pos_j` is 1 if `u > -l`
/// else 0, `neg_j` the slope and `lrel_j = l < 0`).
pub struct FloatLayer {
    pub l: Vec<f64>,
    pub u: Vec<f64>,
    pub mag: Vec<f64>,
    pos: Vec<f64>,
    neg: Vec<f64>,
    /// `-lrel_j` (`> 0` exactly for a relaxed neuron).
    nlrel: Vec<f64>,
}

impl FloatLayer {
    /// `s` are the slopes (`NaN` where the rules define none); `identity(j)` for neurons that
    /// are never relaxed (decided ones of layer `k`, or a layer without ReLU).
    pub fn new(
        l: Vec<f64>,
        u: Vec<f64>,
        s: &[f64],
        mag: Vec<f64>,
        identity: &dyn Fn(usize) -> bool,
    ) -> Option<FloatLayer> {
        let (mut pos, mut neg, mut nlrel) = (Vec::new(), Vec::new(), Vec::new());
        for (j, ((l, u), s)) in l.iter().zip(&u).zip(s).enumerate() {
            let (p, n, r) = if identity(j) || *l >= 0.0 {
                (1.0, 1.0, 0.0)
            } else if *u <= 0.0 {
                (0.0, 0.0, 0.0)
            } else if s.is_finite() {
                (if *u > -l { 1.0 } else { 0.0 }, *s, *l)
            } else {
                return None;
            };
            pos.push(p);
            neg.push(n);
            nlrel.push(-r);
        }
        Some(FloatLayer {
            l,
            u,
            mag,
            pos,
            neg,
            nlrel,
        })
    }
}

/// Layer `k`'s forms `z_j` as `f64` (`gf_j`, coefficients then constant) with per-value
/// rounding errors: independent of the box and the phases, so built once per layer state.
pub struct FloatForms {
    g: Vec<Vec<f64>>,
    /// Transposed: per coordinate (the constant last), every neuron's value, and the largest
    /// magnitude.
    gt: Vec<Vec<f64>>,
    gmax: Vec<f64>,
    /// Per neuron: `|value - gf|` bounds, or `None` when every value is an `f64`.
    err: Vec<Option<Vec<f64>>>,
}

impl FloatForms {
    pub fn new(z: &[DForm]) -> Option<FloatForms> {
        let (mut g, mut errs) = (Vec::new(), Vec::new());
        for f in z {
            let (mut row, mut err) = (Vec::new(), None::<Vec<f64>>);
            for (i, c) in f.c.iter().chain([&f.k]).enumerate() {
                if let Some(v) = c.to_f64() {
                    row.push(v);
                    continue;
                }
                let (d, u) = (rounded(c, Dir::Down)?, rounded(c, Dir::Up)?);
                row.push(d);
                err.get_or_insert_with(|| vec![0.0; f.c.len() + 1])[i] = (u - d).next_up();
            }
            g.push(row);
            errs.push(err);
        }
        let width = z.first().map_or(1, |f| f.c.len() + 1);
        let gt: Vec<Vec<f64>> = (0..width)
            .map(|i| g.iter().map(|g: &Vec<f64>| g[i]).collect())
            .collect();
        let gmax = gt
            .iter()
            .map(|c| c.iter().fold(0.0, |m, v| v.abs().max(m)))
            .collect();
        let forms = FloatForms {
            g,
            gt,
            gmax,
            err: errs,
        };
        let finite = forms.g.iter().flatten().all(|v| v.is_finite())
            && forms.err.iter().flatten().flatten().all(|v| v.is_finite());
        finite.then_some(forms)
    }
}

/// The node as the float tier sees it: a box containing `B`, and layer `k`'s forms `g_j`
/// (`z_j`, or 0 for an inactive neuron) with a radius `r_j >= max over the box of
/// |g_j(x) - gf_j(x)|` for their `f64` versions `gf_j`.
pub struct FloatNode {
    lo: Vec<f64>,
    hi: Vec<f64>,
    mag: Vec<f64>,
    forms: Rc<FloatForms>,
    /// Per neuron: 0 for an inactive one (`g_j = 0`), else 1.
    active: Vec<f64>,
    /// Some `r_j` is not zero.
    has_radius: bool,
    r: Vec<f64>,
}

impl FloatNode {
    /// `forms` are layer `k`'s `z_j`; `inactive(j)` for the inactive neurons.
    pub fn new(
        bx: &InBox,
        forms: Rc<FloatForms>,
        inactive: &dyn Fn(usize) -> bool,
    ) -> Option<FloatNode> {
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for i in 0..bx.dim() {
            let (l, h) = bx.bounds(i);
            lo.push(round(l.numer(), l.denom(), 0, Dir::Down)?.to_f64()?);
            hi.push(round(h.numer(), h.denom(), 0, Dir::Up)?.to_f64()?);
        }
        let mag: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| l.abs().max(h.abs()))
            .collect();
        let active: Vec<f64> = (0..forms.g.len())
            .map(|j| if inactive(j) { 0.0 } else { 1.0 })
            .collect();
        // r_j = |k error| + Σ_i |c_i error| mag_i (all terms >= 0; exactly 0 when every
        // value is an f64, or the neuron is inactive).
        let r: Vec<f64> = forms
            .err
            .iter()
            .zip(&active)
            .map(|(e, a)| match e {
                Some(e) if *a != 0.0 => {
                    let n = e.len() - 1;
                    let sum = e[..n]
                        .iter()
                        .zip(&mag)
                        .fold(e[n], |acc, (e, m)| acc + e * m);
                    upper(sum, n + 1)
                }
                _ => 0.0,
            })
            .collect();
        let node = FloatNode {
            lo,
            hi,
            mag,
            forms,
            active,
            has_radius: r.iter().any(|r| *r != 0.0),
            r,
        };
        node.finite().then_some(node)
    }

    fn finite(&self) -> bool {
        self.mag.iter().chain(&self.r).all(|v| v.is_finite())
    }

    /// Bounds `[l_j, u_j]` of layer `k`'s `g_j` over the box (rule 1, by this tier).
    pub fn layer_k(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        let n = self.lo.len();
        let (mut l, mut u) = (Vec::new(), Vec::new());
        for ((g, r), a) in self.forms.g.iter().zip(&self.r).zip(&self.active) {
            if *a == 0.0 {
                // g_j = 0.
                l.push(0.0);
                u.push(0.0);
                continue;
            }
            let (c, k) = (&g[..n], g[n]);
            l.push((self.min(c, k) - r).next_down());
            let neg: Vec<f64> = c.iter().map(|v| -v).collect();
            u.push((-self.min(&neg, -k) + r).next_up());
        }
        l.iter().chain(&u).all(|v| v.is_finite()).then_some((l, u))
    }

    /// A lower bound of the minimum of `c · x + k` over the box.
    pub fn min(&self, c: &[f64], k: f64) -> f64 {
        let terms = c.iter().enumerate().map(|(i, c)| {
            let e = if *c > 0.0 { self.lo[i] } else { self.hi[i] };
            (c * e).next_down()
        });
        down_sum(terms.chain([k]))
    }

    /// The float tier's `lower(t, a, κ)` (docs/certificate.md rule 3): `(c, k)` with
    /// `c · x + k <= a · h_t(x) + κ` at every point of the node whose decided phases hold.
    /// `layers[t']` are the bounds of layers `k..=t` (from the exact rules or this tier; any
    /// valid bounds do).
    pub fn lower(
        &self,
        net: &Network,
        k: usize,
        layers: &[Option<FloatLayer>],
        mut t: usize,
        mut a: Vec<f64>,
        kappa: f64,
    ) -> Option<(Vec<f64>, f64)> {
        let mut consts = LowerSum::default();
        consts.add(kappa);
        loop {
            let relu = net.layers.get(t)?.relu;
            if relu {
                let r = layers.get(t)?.as_ref()?;
                if r.pos.len() != a.len() {
                    return None;
                }
                // Branch-free (signs are unpredictable, and mispredictions cost more than the
                // arithmetic; written as selects so that it vectorises): the factor chosen by
                // the sign, then for a relaxed neuron (`c < 0`, `lrel < 0`) the rounding of
                // `c s` moved down.
                for (c, ((p, n), nl)) in a.iter_mut().zip(r.pos.iter().zip(&r.neg).zip(&r.nlrel)) {
                    let x = *c;
                    let v = x * pick(x > 0.0, *p, *n);
                    *c = pick((x < 0.0) & (*nl > 0.0), below(v), v);
                }
                // A lower bound of the constants -c'_j l_j of the relaxed neurons, the only ones
                // with both c'_j < 0 and -lrel_j > 0 (elsewhere min(c', 0) or lrel is 0).
                // The terms have one sign (c' <= 0, -lrel >= 0): |Σ| is the sum of magnitudes.
                let m = (a
                    .iter()
                    .zip(&r.nlrel)
                    .map(|(c, l)| c.min(0.0) * l)
                    .sum::<f64>())
                .abs();
                let (v, e) = dot_with(&a, &r.nlrel, upper(m, a.len()), |c| c.min(0.0));
                consts.add((v - e).next_down());
            }
            if t <= k {
                if t < k || a.len() != self.r.len() {
                    return None;
                }
                // Σ a_j g_j >= Σ a_j gf_j - Σ |a_j| r_j; Σ a_j gf_j = c · x + c0 up to the
                // combination's errors, charged with |x_i| <= mag_i.
                // g_j = 0 for an inactive neuron (its coefficient is dropped, exactly).
                for (c, act) in a.iter_mut().zip(&self.active) {
                    *c *= act;
                }
                let abs = a.iter().fold(0.0, |s, v| s + v.abs());
                let mut c = Vec::with_capacity(self.forms.gt.len());
                for ((col, gmax), m) in self
                    .forms
                    .gt
                    .iter()
                    .zip(&self.forms.gmax)
                    .zip(self.mag.iter().chain([&1.0]))
                {
                    let (v, e) = dot(&a, col, abs * gmax);
                    consts.add(-(e * m).next_up());
                    c.push(v);
                }
                consts.add(c.pop()?);
                if self.has_radius {
                    let rad: f64 = a.iter().zip(&self.r).map(|(a, r)| a.abs() * r).sum();
                    consts.add(-upper(rad, a.len()));
                }
                let k = consts.value();
                return (k.is_finite() && c.iter().all(|v| v.is_finite())).then_some((c, k));
            }
            // a · z_t = (a W_t) · h_{t-1} + a · b_t, the coefficients' errors charged with
            // |h_{t-1,i}| <= mag_i.
            let layer = net.layers.get(t)?;
            let below = layers.get(t - 1)?.as_ref()?;
            let m = a
                .iter()
                .zip(&layer.bf)
                .fold(0.0, |s, (a, b)| s + (a * b).abs());
            let (kb, eb) = dot(&a, &layer.bf, m);
            consts.add((kb - eb).next_down());
            let (next, e) = combine(&a, &layer.wf, &layer.colmax);
            // Σ e_i mag_i: all terms >= 0.
            let charge: f64 = e.iter().zip(&below.mag).map(|(e, m)| e * m).sum();
            consts.add(-upper(charge, e.len()));
            if !next.iter().all(|v| v.is_finite()) {
                return None;
            }
            a = next;
            t -= 1;
        }
    }
}

/// Layer `k + 1` by intervals (docs/certificate.md rule 4, `interval_next`), each product and
/// sum rounded outward: `h` are the ranges of layer `k`'s post-activations.
pub fn interval_layer(w: &[Vec<f64>], b: &[f64], h: &[(f64, f64)]) -> Option<(Vec<f64>, Vec<f64>)> {
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for (row, b) in w.iter().zip(b) {
        let (mut l, mut u) = (*b, *b);
        for (w, (hl, hu)) in row.iter().zip(h) {
            let (a, z) = if *w > 0.0 { (hl, hu) } else { (hu, hl) };
            l = (l + (w * a).next_down()).next_down();
            u = (u + (w * z).next_up()).next_up();
        }
        if !(l.is_finite() && u.is_finite()) {
            return None;
        }
        lo.push(l);
        hi.push(u);
    }
    Some((lo, hi))
}

#[cfg(test)]
mod tests {
    //! The error bounds against exact arithmetic, on inputs chosen to make rounding matter:
    //! heavy cancellation, wide exponent ranges, subnormal products.
    use super::*;
    use crate::number::{self, Dyadic};

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        /// A double with a random mantissa, sign and an exponent in `e0 ± spread`.
        fn float(&mut self, e0: i32, spread: u32) -> f64 {
            let m = 1.0 + (self.next() >> 12) as f64 / (1u64 << 52) as f64;
            let e = e0 + (self.next() % (2 * spread as u64 + 1)) as i32 - spread as i32;
            let s = if self.next() & 1 == 0 { 1.0 } else { -1.0 };
            s * m * 2f64.powi(e)
        }
    }

    fn exact(x: f64) -> Dyadic {
        Dyadic::from_f64(x).unwrap()
    }

    /// `|v - exact| <= e`, in exact arithmetic.
    fn within(v: f64, e: f64, exact_value: &Dyadic) -> bool {
        let d = exact(v).sub(exact_value);
        let abs = if d.is_negative() { d.neg() } else { d };
        abs.cmp_to(&exact(e)).is_le()
    }

    #[test]
    fn dot_and_combine_errors_are_bounded() {
        let mut r = Rng(0x9e37_79b9_7f4a_7c15);
        for case in 0..400 {
            let n = 1 + (r.next() % 300) as usize;
            // Exponents around 0 (cancellation), spread wide, or deep in the subnormals.
            let (e0, spread) = [(0, 4), (0, 60), (-530, 4)][case % 3];
            let a: Vec<f64> = (0..n).map(|_| r.float(e0, spread)).collect();
            let mut b: Vec<f64> = (0..n).map(|_| r.float(e0, spread)).collect();
            if case % 4 == 0 {
                // Pairs that nearly cancel.
                for i in (1..n).step_by(2) {
                    b[i] = -b[i - 1] * a[i - 1] / a[i];
                }
            }
            let value = number::dot(
                a.iter()
                    .map(|x| exact(*x))
                    .collect::<Vec<_>>()
                    .iter()
                    .zip(b.iter().map(|x| exact(*x)).collect::<Vec<_>>().iter()),
            );
            let m: f64 = a.iter().zip(&b).map(|(x, y)| (x * y).abs()).sum();
            let (v, e) = dot(&a, &b, m);
            assert!(within(v, e, &value), "dot, case {case}: {v} ± {e}");
            // dot_with: the negative parts only.
            let neg = number::dot(
                a.iter()
                    .map(|x| exact(x.min(0.0)))
                    .collect::<Vec<_>>()
                    .iter()
                    .zip(b.iter().map(|x| exact(*x)).collect::<Vec<_>>().iter()),
            );
            let mn: f64 = a.iter().zip(&b).map(|(x, y)| (x.min(0.0) * y).abs()).sum();
            let (v, e) = dot_with(&a, &b, mn, |x| x.min(0.0));
            assert!(within(v, e, &neg), "dot_with, case {case}");
            // combine: rows b_j = (b[j]), one coordinate; colmax as the reader computes it.
            let rows: Vec<Vec<f64>> = b.iter().map(|x| vec![*x]).collect();
            let colmax = [b.iter().fold(0.0f64, |m, v| m.max(v.abs()))];
            let (v, e) = combine(&a, &rows, &colmax);
            assert!(within(v[0], e[0], &value), "combine, case {case}");
            // upper: sums of non-negative products (and the negated sum for non-positive ones).
            let p: Vec<f64> = a.iter().zip(&b).map(|(x, y)| (x * y).abs()).collect();
            let s: f64 = p.iter().sum();
            let exact_s = number::sum(a.iter().zip(&b).map(|(x, y)| {
                let d = exact(*x).mul(&exact(*y));
                if d.is_negative() {
                    d.neg()
                } else {
                    d
                }
            }));
            assert!(
                exact(upper(s, n)).cmp_to(&exact_s).is_ge(),
                "upper, case {case}"
            );
            assert!(exact(upper(0.0, n)).is_positive(), "upper of an empty sum");
            // below: a rounded negative product, bounded by its exact value.
            let (x, y) = (-a[0].abs(), b[0].abs());
            let exact_p = exact(x).mul(&exact(y));
            assert!(
                exact(below(x * y)).cmp_to(&exact_p).is_le(),
                "below, case {case}"
            );
            // LowerSum.
            let mut acc = LowerSum::default();
            p.iter().zip(&a).for_each(|(p, a)| acc.add(p * a.signum()));
            let exact_sum = number::sum(p.iter().zip(&a).map(|(p, a)| exact(p * a.signum())));
            assert!(
                exact(acc.value()).cmp_to(&exact_sum).is_le(),
                "LowerSum, case {case}"
            );
        }
    }

    #[test]
    fn to_f64_is_exact_or_none() {
        let mut r = Rng(7);
        for _ in 0..2000 {
            let x = r.float(0, 1000);
            let d = exact(x);
            assert_eq!(d.to_f64(), Some(x));
            // One more bit than a double holds.
            let wide = d.add(&Dyadic::new(1.into(), d.exponent() - 60));
            if !d.is_zero() {
                assert_eq!(wide.to_f64(), None);
            }
        }
        assert_eq!(
            exact(f64::MIN_POSITIVE / 8.0).to_f64(),
            Some(f64::MIN_POSITIVE / 8.0)
        );
        assert_eq!(Dyadic::new(1.into(), -1075).to_f64(), None);
        assert_eq!(Dyadic::new(1.into(), 1024).to_f64(), None);
    }
}
