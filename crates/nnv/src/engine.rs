//! Exact star-set reachability (nnenum-style path enumeration) with a floating-point core
//! whose decisions are guarded.
//!
//! A star is a polytope `P` of inputs (an input box plus rows `a·x <= b` added by ReLU splits)
//! with an affine map `x -> M x + c` giving the current layer's pre-activations on `P`. A ReLU
//! neuron whose sign is constant on `P` is fixed; otherwise the star splits into the two halves,
//! so the leaves partition the input region into pieces on which the network is affine.
//!
//! Where floating point enters, and why the answers stay sound (`Settings::certify` on, the
//! default, with an LP backend that returns multipliers such as the dense simplex):
//! * The star's map `M x + c` is `f64`. Each star carries, per neuron of its layer, a rigorous
//!   bound `err` on the difference between the float map and the exact pre-activation (under
//!   the star's decided phases) over its box: composition rounding by the dot-product bound
//!   `γ_{K+n+4} Σ|W||.|`, propagated errors `Σ|W| err`, and the enclosures of inexact weights
//!   (`Search::compose_error`). Split rows are `-(a·x) <= c + err` / `a·x <= -c + err`, rounded
//!   up, so the float polytope of a star contains the exact region of its pattern.
//! * LPs are `f64`. An LP that says "infeasible" prunes, and an LP optimum that says a neuron
//!   is stable fixes it, only after its row multipliers are checked exactly (dyadic rationals,
//!   `certify`): a Farkas ray for emptiness, a dual bound `c·x + offset >= 0` (with `err`) for
//!   the phase. Any `y >= 0` is a valid multiplier vector, so only the conclusion is checked; a
//!   failed check is counted (`Progress::certificate_failures`) and the branch is split or kept.
//!   This covers the root, the neuron-fixing LPs, the leaf LPs and the over-approximation LP.
//! * Fixing a neuron by the interval range of its row over the box uses a margin of
//!   `t · (1 + |c| + Σ|a| |x|max) + err` with `t = max(tolerance, 2γ_{n+2})` (`range_margin`),
//!   which covers the rounding of the range for every `tolerance`, 0 included.
//! * Input atoms over several inputs become float rows whose right-hand side is rounded up and
//!   widened by the coefficients' rounding error times the box magnitude (`query::groups`), so
//!   the float polytope contains the exact one.
//! * The over-approximation (`overapprox_keep`: symbolic-interval / back-substitution bounds
//!   of the remaining layers, `overapprox`, `backsub_bounds`, `overapprox_every_split`) is
//!   computed in `f64` with round-to-nearest and only *proposes* prunes (a disjunct's row whose
//!   float lower bound clears the relative margin `tolerance`, or an infeasible LP over the float
//!   relaxed rows). With `certify` a proposal is taken only after a rigorous re-check
//!   (`certify::rigorous_bounds`, `certify::rigorous_row_lower`): the same back-substitution
//!   redone from the star's map (with its `err`) where every rounding is bounded a priori and
//!   subtracted from the constant term, so the result `f·x + k` is a true lower bound of the
//!   exact row on the star. Intermediate pre-activation bounds are widened the same way, so the
//!   ReLU relaxations chosen from them are valid for the exact network (`c relu(z) >= c z` and
//!   `>= 0` hold everywhere; `c relu(z) >= c k (z - l)` for `c < 0` with the slope rounded up,
//!   `k >= u / (u - l)`); a layer step's rounding is `γ Σ_o |a_o| (Σ_j |W_oj| |h_j|max +
//!   |b_o|)`, the bottom's `Σ |a_j| err_j + γ Σ_j |a_j| (Σ_t |M_jt| |x_t|max + |c_j|)`; inexact
//!   weights add their enclosure widths, inexact spec coefficients `coeff_err` times the input
//!   and output magnitudes; the box minimum is rounded down. A row prunes if that minimum
//!   exceeds `rhs`; an LP prune is redone with the rigorous rows `f·x <= rhs - k` (rounded up),
//!   certified by the LP's multipliers or a re-solve (exact Farkas check). A failed re-check is
//!   counted (`certificate_failures`) and the branch is kept. A row re-check first tries
//!   interval bounds (same error terms) for the layer after the star's, which are cheaper
//!   (the LP re-check too, with the LP's multipliers). The split order from the float scores
//!   only steers the search. So with `certify` every pruning step is certified; with
//!   `certify=false` the over-approximation is trusted up to the margin `tolerance`.
//! * The next layer's linear bounds (`next_bounds`) are cached per star and updated per
//!   decision; they carry rigorous error terms (map errors, rounded triangle slopes, the
//!   rounding of the sums and of every incremental update), so the pre-activation bounds of the
//!   layer after the star's are rigorous as computed and the re-checks above reuse them.
//! * A neuron may also be fixed by the multipliers of an earlier LP of the star or its
//!   ancestors (`dual_fix`): any `y >= 0` bounds every objective over the polytope; the float
//!   bound only proposes, the exact check of `certify` decides, as for an LP optimum.
//! * Input splitting (`split_input`) bisects the box before ReLU splitting and drops a half only
//!   when the (certified) over-approximation excludes every disjunct on it; the halves cover the
//!   box, so no input is lost.
//! * Every counterexample is re-checked exactly: the witness is converted to rationals, run
//!   through the exact rational network and the exact unsafe formula. Only a witness that passes
//!   is `certain` (and only certain witnesses give `sat`); a feasible leaf whose witnesses fail
//!   is reported `uncertain` and makes an otherwise clean search answer `unknown`.
//! * With `certify=false` the LP answers are trusted after relaxing every row by the relative
//!   margin `tolerance` (float-guarded, as before).

// Index loops over parallel coefficient arrays read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use crate::certify;
use crate::lp::{Lp, LpOutcome, LpSolver, Row};
use crate::next_bounds::{map_magnitudes, NextLayerBounds, Relax};
use crate::query::{exact_check, GroupDisjunct, InputGroup};
use crate::region::{Region, RegionStatus};
use crate::settings::Settings;
use crate::Rational;
use nn::Network;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering::Relaxed};
use std::sync::Mutex;
use std::time::Instant;

/// Counters shared with a progress display.
#[derive(Debug, Default)]
pub struct Progress {
    pub branches: AtomicU64,
    pub open: AtomicI64,
    pub lps: AtomicU64,
    pub regions_certain: AtomicU64,
    pub regions_uncertain: AtomicU64,
    /// LP answers that would have pruned but whose certificate did not check exactly (the
    /// branch was kept instead).
    pub certificate_failures: AtomicU64,
    /// LPs per purpose, indexed by [`LpKind`].
    pub lps_by_kind: [AtomicU64; LpKind::COUNT],
    /// Time spent in LP solves (nanoseconds, all threads) and the sum of their row counts
    /// (for the mean LP size).
    pub lp_nanos: AtomicU64,
    pub lp_rows: AtomicU64,
    /// Stars that reached a leaf (every neuron decided), and subtrees closed (leaves, empty
    /// stars, stars with no unsafe disjunct reachable).
    pub leaves: AtomicU64,
    pub pruned: AtomicU64,
    /// The most split rows (ReLU phase constraints from splits) of any star so far.
    pub max_depth: AtomicU64,
    /// Stars that entered hidden/output layer `k` (`k` capped at 7).
    pub layer_entries: [AtomicU64; 8],
    /// Input groups whose search has started.
    pub groups_started: AtomicU64,
    /// Neurons decided by earlier LPs' multipliers instead of an LP (see `Settings::dual_pool`).
    pub dual_fixes: AtomicU64,
}

/// What an LP of the search is for (for the statistics in [`Progress::lps_by_kind`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LpKind {
    /// Feasibility of the input region.
    Root,
    /// Lower bound of a neuron (fix active or find a negative point).
    FixMin,
    /// Upper bound of a neuron.
    FixMax,
    /// Box contraction.
    Contract,
    /// Over-approximation with relaxed output rows.
    Overapprox,
    /// Leaf: the star meets an unsafe disjunct.
    Leaf,
    /// Leaf: a maximally interior witness.
    Interior,
}

impl LpKind {
    pub const COUNT: usize = 7;
    pub const ALL: [LpKind; LpKind::COUNT] = [
        LpKind::Root,
        LpKind::FixMin,
        LpKind::FixMax,
        LpKind::Contract,
        LpKind::Overapprox,
        LpKind::Leaf,
        LpKind::Interior,
    ];
}

/// What the search should produce.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Stop at the first certain counterexample.
    FirstCounterexample,
    /// Enumerate every leaf region containing an unsafe point.
    AllRegions,
}

/// A star: polytope over inputs plus the affine map to the current layer.
#[derive(Clone, Debug)]
struct Star {
    layer: usize,
    neuron: usize,
    /// Row-major `n_cur x n_in`.
    m: Vec<f64>,
    c: Vec<f64>,
    /// Per neuron of the current layer: a rigorous bound on `|z_exact(x) - (m x + c)|` over the
    /// star's box, where `z_exact` is the exact pre-activation under the star's decided phases
    /// (the float map's rounding and inexact weights; see [`Search::compose_error`]).
    err: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    rows: Vec<Row>,
    /// Points of the (relaxed) polytope: LP solutions and inherited witnesses. A neuron with
    /// points on both sides of zero is split without any LP.
    points: Vec<Vec<f64>>,
    /// Indices (into the group's disjuncts) not yet excluded for this subtree.
    live: Vec<usize>,
    /// Linear bounds of the next layer's pre-activations, updated incrementally per decision.
    next_bounds: Option<std::sync::Arc<NextLayerBounds>>,
    /// ReLU phases decided so far, per layer (empty for layers without ReLU): 1 active,
    /// 0 inactive, -1 not yet decided. Complete at a leaf.
    pattern: Vec<Vec<i8>>,
    /// Order in which the current layer's undecided neurons are taken (by the split score of the
    /// last over-approximation); `None`: index order.
    order: Option<std::sync::Arc<Vec<usize>>>,
    /// Row multipliers of the star's (and its ancestors') optimal neuron LPs: any `y >= 0` gives
    /// a lower bound of every objective over the polytope, and rows are only ever appended, so
    /// an older `y` stays valid with zeros for the newer rows (see [`Search::dual_fix`]).
    duals: Vec<Vec<f64>>,
    /// Per box bound (`2j`: lower of `x_j`, `2j + 1`: upper): a point of the star attaining it,
    /// from the last contraction (see [`Search::contract`]).
    box_points: Vec<Option<Vec<f64>>>,
}

/// Rigorous bounds of a star for re-checking the over-approximation's prunes, built on first
/// use: `slots[0]` the cheap ones (from `next`, the rigorous bounds of the next layer that the
/// incremental cache gave, or else with interval bounds for it), `slots[1]` the full ones (see
/// [`certify::rigorous_bounds`]).
#[derive(Default)]
struct Rigorous {
    next: Option<(Vec<f64>, Vec<f64>)>,
    slots: [Option<certify::RigorousBounds>; 2],
}

/// Found counterexample (exact).
#[derive(Clone, Debug)]
pub struct Found {
    pub input: Vec<Rational>,
    pub output: Vec<Rational>,
}

/// The search over one input group.
pub struct Search<'a> {
    pub net: &'a Network,
    pub group: &'a InputGroup,
    pub settings: &'a Settings,
    pub lp: &'a dyn LpSolver,
    pub mode: Mode,
    pub deadline: Option<Instant>,
    pub progress: &'a Progress,
    pub stop: &'a AtomicBool,
    pub timed_out: &'a AtomicBool,
    pub found: &'a Mutex<Option<Found>>,
    pub on_region: &'a (dyn Fn(Region) + Sync),
    /// Per layer: the weights split into positive and negative parts (row-major).
    pub split_weights: Vec<(Vec<f64>, Vec<f64>)>,
    /// Per layer: the weights transposed (column `j`, the weights out of input `j`, contiguous).
    pub weights_t: Vec<Vec<f64>>,
}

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

enum Step {
    Continue,
    Split(Box<Star>),
    Prune,
}

/// The relative margin of a float decision about an affine form over `n` inputs evaluated on a
/// box: the configured `tolerance`, but never less than twice the rounding of the evaluation
/// itself (`γ_{n+2}`, the dot-product bound of the range and its margin), so the interval
/// decisions stay sound even with `tolerance=0`.
fn range_margin(tolerance: f64, n: usize) -> f64 {
    let k = (n + 2) as f64 * f64::EPSILON;
    tolerance.max(2.0 * k / (1.0 - k))
}

fn slack(tol: f64, a: &[f64], b: f64) -> f64 {
    tol * (1.0 + b.abs() + a.iter().map(|v| v.abs()).sum::<f64>())
}

/// `Σ |a_i| x_i` for non-negative `x`.
fn dot_abs(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(p, q)| p.abs() * q).sum()
}

/// A non-negative error bound computed in `f64`, enlarged to cover the rounding of its own
/// computation (sums of at most a few thousand non-negative terms) and underflow.
fn safe_up(e: f64) -> f64 {
    (e * (1.0 + 1e-10) + 1e-300).next_up()
}

fn dot(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(p, q)| p * q).sum()
}

/// `(min, max)` of `a·x + c` over the box.
fn box_range(a: &[f64], c: f64, lo: &[f64], hi: &[f64]) -> (f64, f64) {
    let (mut l, mut u) = (c, c);
    for j in 0..a.len() {
        let (p, q) = (a[j] * lo[j], a[j] * hi[j]);
        l += p.min(q);
        u += p.max(q);
    }
    (l, u)
}

/// Removes the rows after the first `keep` (the box rows) that hold on the whole box
/// `[lo, hi]`: the polytope's intersection with the box is unchanged, and a wide network's
/// pattern polytope is mostly such rows (neurons stable on the box). A row is dropped only when
/// an upper bound of its maximum over the box, with the float sum's rounding error bounded,
/// is at most its right-hand side.
fn drop_rows_implied_by_box(
    a: &mut Vec<Vec<f64>>,
    b: &mut Vec<f64>,
    keep: usize,
    lo: &[f64],
    hi: &[f64],
) {
    let mut k = 0;
    let implied = |row: &[f64], rhs: f64| {
        let (mut s, mut mag) = (0.0f64, 0.0f64);
        for j in 0..row.len() {
            let t = (row[j] * lo[j]).max(row[j] * hi[j]);
            s += t;
            mag += t.abs();
        }
        // Each product and partial sum errs by at most half an ulp of the running magnitude
        // (bounded by twice that here), plus half the smallest subnormal per product should it
        // underflow.
        let n = row.len() as f64;
        let err = (n + 2.0) * f64::EPSILON * mag + (n + 1.0) * f64::from_bits(1);
        s.is_finite() && err.is_finite() && s + err <= rhs
    };
    let rows = std::mem::take(a);
    let rhs = std::mem::take(b);
    for (row, r) in rows.into_iter().zip(rhs) {
        if k < keep || !implied(&row, r) {
            a.push(row);
            b.push(r);
        }
        k += 1;
    }
}

impl Search<'_> {
    fn n_in(&self) -> usize {
        self.net.input_dim()
    }

    /// Input splitting levels in all-regions mode: the setting, for networks with at least
    /// `input_split_min_relus_all_regions` ReLU neurons, else none.
    fn all_regions_split_depth(&self) -> usize {
        if self.net.relu_count() >= self.settings.input_split_min_relus_all_regions {
            self.settings.input_split_depth_all_regions
        } else {
            0
        }
    }

    fn should_stop(&self) -> bool {
        if self.stop.load(Relaxed) {
            return true;
        }
        if let Some(d) = self.deadline {
            if Instant::now() >= d {
                self.timed_out.store(true, Relaxed);
                self.stop.store(true, Relaxed);
                return true;
            }
        }
        false
    }

    /// Relaxed copy of the star's constraints (for pruning LPs).
    fn relaxed(&self, rows: &[Row]) -> Vec<Row> {
        let tol = self.settings.tolerance;
        rows.iter()
            .map(|r| Row {
                a: r.a.clone(),
                b: r.b + slack(tol, &r.a, r.b),
            })
            .collect()
    }

    fn relaxed_box(&self, lo: &[f64], hi: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let tol = self.settings.tolerance;
        (
            lo.iter().map(|v| v - tol * (1.0 + v.abs())).collect(),
            hi.iter().map(|v| v + tol * (1.0 + v.abs())).collect(),
        )
    }

    fn solve(
        &self,
        kind: LpKind,
        lo: &[f64],
        hi: &[f64],
        rows: &[Row],
        objective: &[f64],
    ) -> LpOutcome {
        self.solve_duals(kind, lo, hi, rows, objective).0
    }

    /// [`Search::solve`] with the solver's row multipliers (for certificates).
    fn solve_duals(
        &self,
        kind: LpKind,
        lo: &[f64],
        hi: &[f64],
        rows: &[Row],
        objective: &[f64],
    ) -> (LpOutcome, Option<Vec<f64>>) {
        self.progress.lps.fetch_add(1, Relaxed);
        self.progress.lps_by_kind[kind as usize].fetch_add(1, Relaxed);
        self.progress.lp_rows.fetch_add(rows.len() as u64, Relaxed);
        let t = Instant::now();
        let r = self.lp.minimise_with_duals(&Lp {
            lo,
            hi,
            rows,
            objective,
        });
        self.progress
            .lp_nanos
            .fetch_add(t.elapsed().as_nanos() as u64, Relaxed);
        r
    }

    /// Multipliers for a certificate: the backend's, or (for a backend without them) those of
    /// the dense simplex on the same LP.
    fn multipliers(
        &self,
        lo: &[f64],
        hi: &[f64],
        rows: &[Row],
        objective: &[f64],
        y: &Option<Vec<f64>>,
    ) -> Option<Vec<f64>> {
        if y.is_some() {
            return y.clone();
        }
        self.progress.lps.fetch_add(1, Relaxed);
        let lp = Lp {
            lo,
            hi,
            rows,
            objective,
        };
        crate::simplex::DenseSimplex.minimise_with_duals(&lp).1
    }

    /// May an LP's "infeasible" prune? Yes if certification is off or the multipliers prove
    /// it exactly; a failed proof is counted and the branch is kept.
    fn infeasible_proved(
        &self,
        lo: &[f64],
        hi: &[f64],
        rows: &[Row],
        y: &Option<Vec<f64>>,
    ) -> bool {
        if !self.settings.certify {
            return true;
        }
        let zero = vec![0.0; lo.len()];
        let ok = self
            .multipliers(lo, hi, rows, &zero, y)
            .is_some_and(|y| certify::certifies_infeasible(lo, hi, rows, &y));
        if !ok {
            self.progress.certificate_failures.fetch_add(1, Relaxed);
        }
        ok
    }

    /// May an LP's optimum fix a neuron? Yes if certification is off or the multipliers prove
    /// `objective · x + Σ offset >= 0` on the LP's polytope exactly; failures are counted.
    #[allow(clippy::too_many_arguments)]
    fn bound_proved(
        &self,
        lo: &[f64],
        hi: &[f64],
        rows: &[Row],
        objective: &[f64],
        offset: &[f64],
        y: &Option<Vec<f64>>,
    ) -> bool {
        if !self.settings.certify {
            return true;
        }
        let ok = self
            .multipliers(lo, hi, rows, objective, y)
            .is_some_and(|y| certify::certifies_lower_bound(lo, hi, rows, objective, offset, &y));
        if !ok {
            self.progress.certificate_failures.fetch_add(1, Relaxed);
        }
        ok
    }

    /// Largest `|x_j|` over the star's box, per input.
    fn box_abs_max(lo: &[f64], hi: &[f64]) -> Vec<f64> {
        lo.iter()
            .zip(hi)
            .map(|(l, h)| l.abs().max(h.abs()))
            .collect()
    }

    /// Error bound of the first layer's `f64` map (nonzero only for inexact weights).
    fn first_layer_error(&self) -> Vec<f64> {
        let l0 = &self.net.layers[0];
        let Some(enc) = &l0.enclosure else {
            return vec![0.0; l0.outputs];
        };
        let xmax = Self::box_abs_max(&self.group.lo, &self.group.hi);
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
    /// [`Search::step`] in this order) from the current one's, over the box:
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
    fn compose(&self, t: usize, m: &[f64], c: &[f64]) -> (Vec<f64>, Vec<f64>) {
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
    fn compose_error_parts(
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
        let xmax = Self::box_abs_max(lo, hi);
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
    fn root(&self) -> Star {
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

    /// Runs the search from the root (caller installs the rayon pool).
    pub fn run(&self) {
        self.progress.groups_started.fetch_add(1, Relaxed);
        let mut root = self.root();
        // The root needs a witness; an empty input region has no counterexample.
        let (rlo, rhi) = self.relaxed_box(&root.lo, &root.hi);
        let rrows = self.relaxed(&root.rows);
        let (out, y) = self.solve_duals(LpKind::Root, &rlo, &rhi, &rrows, &vec![0.0; self.n_in()]);
        match out {
            LpOutcome::Infeasible if self.infeasible_proved(&rlo, &rhi, &rrows, &y) => return,
            LpOutcome::Optimal { x, .. } => root.points.push(x),
            _ => {}
        }
        // Disjuncts the over-approximation excludes on the whole region need no falsification.
        if self.settings.overapprox && !self.overapprox_keep(&mut root) {
            return;
        }
        if self.mode == Mode::FirstCounterexample && self.sample(&root) {
            return;
        }
        self.progress.open.fetch_add(1, Relaxed);
        self.progress.branches.fetch_add(1, Relaxed);
        // Inputs fixed to a point (width 0) are never split, so only the free ones count.
        let free = (0..self.n_in())
            .filter(|&j| root.lo[j] < root.hi[j])
            .count();
        let (depth, max_free) = match self.mode {
            Mode::FirstCounterexample => (
                self.settings.input_split_depth,
                self.settings.input_split_max_inputs,
            ),
            Mode::AllRegions => (
                self.all_regions_split_depth(),
                self.settings.input_split_max_inputs_all_regions,
            ),
        };
        if depth > 0 && self.settings.overapprox && free <= max_free {
            self.split_input(root, depth);
        } else {
            self.explore(root);
        }
    }

    /// Input splitting before ReLU splitting (first-counterexample mode, few inputs): bisects
    /// the star's box along the input with the largest width times first-layer weight mass,
    /// drops the halves the over-approximation excludes (certified as every prune), and runs the
    /// ReLU search on the rest after `depth` levels. The halves cover the box (the midpoint
    /// belongs to both), so nothing is lost; the smaller boxes tighten every interval and
    /// relaxation bound, which is what makes hard proofs short (as box contraction does).
    fn split_input(&self, star: Star, depth: usize) {
        if depth == 0 || self.should_stop() {
            return self.explore(star);
        }
        let n = self.n_in();
        let l0 = &self.net.layers[0];
        let j = (0..n)
            .map(|j| {
                let mass: f64 = (0..l0.outputs).map(|k| l0.w[k * n + j].abs()).sum();
                (j, (star.hi[j] - star.lo[j]) * mass)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
            .map_or(0, |(j, _)| j);
        let mid = 0.5 * (star.lo[j] + star.hi[j]);
        if !(star.lo[j] < mid && mid < star.hi[j]) {
            return self.explore(star);
        }
        let mut halves = [star.clone(), star];
        halves[0].hi[j] = mid;
        halves[1].lo[j] = mid;
        let kept: Vec<Star> = halves
            .into_iter()
            .filter_map(|mut h| {
                h.box_points.clear();
                h.points
                    .retain(|p| (0..n).all(|t| h.lo[t] <= p[t] && p[t] <= h.hi[t]));
                self.overapprox_keep(&mut h).then_some(h)
            })
            .collect();
        match kept.len() {
            0 => {
                self.progress.pruned.fetch_add(1, Relaxed);
                self.progress.open.fetch_sub(1, Relaxed);
            }
            1 => {
                let h = kept.into_iter().next().expect("one half");
                self.split_input(h, depth - 1);
            }
            _ => {
                self.progress.open.fetch_add(1, Relaxed);
                self.progress.branches.fetch_add(1, Relaxed);
                let mut it = kept.into_iter();
                let (a, b) = (it.next().expect("half"), it.next().expect("half"));
                rayon::join(
                    || self.split_input(a, depth - 1),
                    || self.split_input(b, depth - 1),
                );
            }
        }
    }

    /// Random simulations; true if a certain counterexample was found.
    fn sample(&self, root: &Star) -> bool {
        let n = self.n_in();
        let g = self.group;
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut points: Vec<Vec<f64>> = Vec::new();
        points.extend(root.points.iter().cloned());
        points.push(
            (0..n)
                .map(|i| 0.5 * (g.inner_lo[i] + g.inner_hi[i]))
                .collect(),
        );
        for _ in 0..self.settings.sample_first {
            points.push(
                (0..n)
                    .map(|i| g.inner_lo[i] + next() * (g.inner_hi[i] - g.inner_lo[i]))
                    .collect(),
            );
        }
        for x in points.iter().take(self.settings.sample_first + 2) {
            let y = self.net.forward_f64(x);
            for d in &g.disjuncts {
                let plausible = d.rows.iter().all(|r| {
                    dot(&r.a_x, x) + dot(&r.a_y, &y) <= r.rhs + slack(1e-6, &r.a_y, r.rhs)
                });
                if plausible && g.rows.iter().all(|r| dot(&r.a, x) <= r.b) {
                    if let Ok((xr, yr)) = exact_check(self.net, g, d, x) {
                        self.record_found(xr, yr);
                        return true;
                    }
                }
            }
        }
        self.attack(&points, &root.live)
    }

    /// Sign-gradient descent on each disjunct's violation from the best sampled points
    /// (see [`crate::attack`]); candidates are re-checked exactly. True if one passed.
    fn attack(&self, points: &[Vec<f64>], live: &[usize]) -> bool {
        let g = self.group;
        let (restarts, steps) = (self.settings.attack_restarts, self.settings.attack_steps);
        if restarts == 0 || steps == 0 || (0..self.n_in()).any(|j| g.inner_lo[j] > g.inner_hi[j]) {
            return false;
        }
        for d in live.iter().map(|&k| &g.disjuncts[k]) {
            let mut ranked: Vec<(f64, &Vec<f64>)> = points
                .iter()
                .map(|x| (crate::attack::violation(self.net, d, x), x))
                .collect();
            ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (_, start) in ranked.iter().take(restarts) {
                if self.should_stop() {
                    return false;
                }
                let mut check = |x: &[f64]| {
                    if !g.rows.iter().all(|r| dot(&r.a, x) <= r.b) {
                        return false;
                    }
                    match exact_check(self.net, g, d, x) {
                        Ok((xr, yr)) => {
                            self.record_found(xr, yr);
                            true
                        }
                        Err(_) => false,
                    }
                };
                let found = crate::attack::descend(
                    self.net,
                    d,
                    &g.inner_lo,
                    &g.inner_hi,
                    start,
                    steps,
                    &mut check,
                );
                if found {
                    return true;
                }
            }
        }
        false
    }

    fn record_found(&self, input: Vec<Rational>, output: Vec<Rational>) {
        let mut f = self.found.lock().expect("lock");
        if f.is_none() {
            *f = Some(Found { input, output });
        }
        if self.mode == Mode::FirstCounterexample {
            self.stop.store(true, Relaxed);
        }
    }

    fn explore(&self, mut star: Star) {
        loop {
            if self.should_stop() {
                break;
            }
            match self.step(&mut star) {
                Step::Continue => {}
                Step::Prune => {
                    self.progress.pruned.fetch_add(1, Relaxed);
                    break;
                }
                Step::Split(other) => {
                    self.progress
                        .max_depth
                        .fetch_max(other.rows.len() as u64, Relaxed);
                    self.progress.open.fetch_add(1, Relaxed);
                    self.progress.branches.fetch_add(1, Relaxed);
                    let other = *other;
                    rayon::join(|| self.explore(star), || self.explore(other));
                    return;
                }
            }
        }
        self.progress.open.fetch_sub(1, Relaxed);
    }

    /// Advances the star by one decision.
    fn step(&self, star: &mut Star) -> Step {
        let layers = &self.net.layers;
        let layer = &layers[star.layer];
        let last = star.layer + 1 == layers.len();
        let next_neuron = if layer.relu {
            Self::next_neuron(star)
        } else {
            None
        };
        let layer_done = next_neuron.is_none();
        if layer_done {
            if last {
                self.progress.leaves.fetch_add(1, Relaxed);
                self.leaf(star);
                return Step::Prune;
            }
            // Compose with the next layer.
            let (m, c) = self.compose(star.layer + 1, &star.m, &star.c);
            star.err = self.compose_error(star);
            star.m = m;
            star.c = c;
            star.layer += 1;
            self.progress.layer_entries[star.layer.min(7)].fetch_add(1, Relaxed);
            star.neuron = 0;
            star.order = None;
            if self.settings.overapprox && !self.overapprox_keep(star) {
                return Step::Prune;
            }
            return Step::Continue;
        }
        star.neuron = next_neuron.expect("undecided neuron");
        self.decide_neuron(star)
    }

    /// The next undecided neuron of the star's (ReLU) layer in the star's order.
    fn next_neuron(star: &Star) -> Option<usize> {
        let p = &star.pattern[star.layer];
        match &star.order {
            Some(order) => order.iter().copied().find(|&j| p[j] == -1),
            None => (0..p.len()).find(|&j| p[j] == -1),
        }
    }

    /// Whether neuron `j` of the star's layer has a decided phase (the layer has ReLUs).
    fn decided(star: &Star, j: usize) -> bool {
        star.pattern[star.layer][j] != -1
    }

    /// Decides neuron `i` of the star's layer inactive: its output is 0 on the star.
    fn zero_neuron(star: &mut Star, i: usize, n: usize) {
        star.m[i * n..(i + 1) * n].iter_mut().for_each(|v| *v = 0.0);
        star.c[i] = 0.0;
        star.err[i] = 0.0;
        star.pattern[star.layer][i] = 0;
    }

    /// Decides neuron `i` of the star's layer active: its output is its pre-activation.
    fn keep_neuron(star: &mut Star, i: usize) {
        star.pattern[star.layer][i] = 1;
    }

    fn decide_neuron(&self, star: &mut Star) -> Step {
        let n = self.n_in();
        let i = star.neuron;
        let tol = range_margin(self.settings.tolerance, n);
        let row: Vec<f64> = star.m[i * n..(i + 1) * n].to_vec();
        let ci = star.c[i];
        let scale: f64 = row
            .iter()
            .zip(star.lo.iter().zip(&star.hi))
            .map(|(a, (l, h))| a.abs() * l.abs().max(h.abs()))
            .sum::<f64>();
        // The float margin covers the rounding of `box_range` (`range_margin`); `err_i` covers
        // the difference between the float map and the exact pre-activation.
        let err_i = star.err[i];
        let margin = tol * (1.0 + ci.abs() + scale) + err_i;
        if self.settings.interval_fix {
            let (l, u) = box_range(&row, ci, &star.lo, &star.hi);
            if l >= margin {
                Self::keep_neuron(star, i);
                return Step::Continue;
            }
            if u <= -margin {
                Self::zero_neuron(star, i, n);
                return Step::Continue;
            }
        }
        let vals: Vec<f64> = star.points.iter().map(|p| dot(&row, p) + ci).collect();
        let has_pos = vals.iter().any(|&v| v > 0.0);
        let has_neg = vals.iter().any(|&v| v < 0.0);
        let neg: Vec<f64> = row.iter().map(|v| -v).collect();
        let one_sided = self.settings.witness_one_sided;
        let (need_min, need_max) = match (has_pos, has_neg) {
            (true, true) if one_sided => (false, false),
            (true, false) if one_sided => (true, false),
            (false, true) if one_sided => (false, true),
            _ => (true, true),
        };
        if need_min || need_max {
            let (rlo, rhi) = self.relaxed_box(&star.lo, &star.hi);
            let rrows = self.relaxed(&star.rows);
            if let Some(active) = self.dual_fix(star, &rlo, &rhi, &rrows, need_min, need_max) {
                if active {
                    Self::keep_neuron(star, i);
                } else {
                    Self::zero_neuron(star, i, n);
                }
                return Step::Continue;
            }
            if need_min {
                let (out, y) = self.solve_duals(LpKind::FixMin, &rlo, &rhi, &rrows, &row);
                match out {
                    LpOutcome::Infeasible if self.infeasible_proved(&rlo, &rhi, &rrows, &y) => {
                        return Step::Prune;
                    }
                    LpOutcome::Optimal { x, value } => {
                        // Positive on the whole (relaxed) star: active, once proved that
                        // `row·x + ci - err_i >= 0` there.
                        if value + ci >= margin
                            && self.bound_proved(&rlo, &rhi, &rrows, &row, &[ci, -err_i], &y)
                        {
                            Self::keep_neuron(star, i);
                            return Step::Continue;
                        }
                        self.add_point(star, x);
                        self.add_dual(star, y);
                    }
                    _ => {}
                }
            }
            if need_max {
                let (out, y) = self.solve_duals(LpKind::FixMax, &rlo, &rhi, &rrows, &neg);
                match out {
                    LpOutcome::Infeasible if self.infeasible_proved(&rlo, &rhi, &rrows, &y) => {
                        return Step::Prune;
                    }
                    LpOutcome::Optimal { x, value } => {
                        // `-row·x - ci - err_i >= 0` proves the neuron inactive.
                        if -value + ci <= -margin
                            && self.bound_proved(&rlo, &rhi, &rrows, &neg, &[-ci, -err_i], &y)
                        {
                            Self::zero_neuron(star, i, n);
                            return Step::Continue;
                        }
                        self.add_point(star, x);
                        self.add_dual(star, y);
                    }
                    _ => {}
                }
            }
        }
        // Split: `star` becomes the active half, `other` the inactive half.
        // The exact phase `z >= 0` implies `-row·x <= ci + err_i` (and `z <= 0` implies
        // `row·x <= -ci + err_i`), so the rows (rounded up) contain the exact halves.
        let mut other = star.clone();
        star.rows.push(Row {
            a: neg.clone(),
            b: (ci + err_i).next_up(),
        });
        other.rows.push(Row {
            a: row.clone(),
            b: (-ci + err_i).next_up(),
        });
        Self::zero_neuron(&mut other, i, n);
        Self::keep_neuron(star, i);
        star.points.retain(|p| dot(&row, p) + ci >= 0.0);
        other.points.retain(|p| dot(&row, p) + ci <= 0.0);
        // Contraction pays off where it prunes (proofs); enumerating all regions of a mostly
        // unsafe input region gains little from it, so it runs in first-counterexample mode.
        if self.settings.contract_box
            && n <= self.settings.contract_max_inputs
            && self.mode == Mode::FirstCounterexample
        {
            let keep_star = self.contract(star);
            let keep_other = self.contract(&mut other);
            match (keep_star, keep_other) {
                (true, true) => {}
                (true, false) => return self.after_split_one(star),
                (false, true) => {
                    *star = other;
                    return self.after_split_one(star);
                }
                (false, false) => return Step::Prune,
            }
        }
        if self.settings.overapprox && self.settings.overapprox_every_split {
            let keep_other = self.overapprox_keep(&mut other);
            if !self.overapprox_keep(star) {
                if keep_other {
                    *star = other;
                    return Step::Continue;
                }
                return Step::Prune;
            }
            if !keep_other {
                return Step::Continue;
            }
        }
        Step::Split(Box::new(other))
    }

    /// Keeps the multipliers of an optimal neuron LP (see [`Star::duals`]).
    fn add_dual(&self, star: &mut Star, y: Option<Vec<f64>>) {
        let Some(y) = y else { return };
        if self.settings.dual_pool == 0 || y.iter().all(|&v| v <= 0.0) {
            return;
        }
        if star.duals.len() >= self.settings.dual_pool {
            star.duals.remove(0);
        }
        star.duals.push(y);
    }

    /// Decides neuron `star.neuron` without an LP where an earlier LP's multipliers already
    /// prove its phase: for `y >= 0`, `a·x >= min over the box of (a + y^T A) x - y^T b` on the
    /// (relaxed) polytope, for every `a`. The float value only proposes; the exact check
    /// ([`Search::bound_proved`]) decides, as for an LP optimum. `Some(true)`: active,
    /// `Some(false)`: inactive. Costs `O(rows · n)` per multiplier vector instead of an LP.
    fn dual_fix(
        &self,
        star: &Star,
        rlo: &[f64],
        rhi: &[f64],
        rrows: &[Row],
        need_min: bool,
        need_max: bool,
    ) -> Option<bool> {
        if star.duals.is_empty() {
            return None;
        }
        let n = self.n_in();
        let i = star.neuron;
        let row = &star.m[i * n..(i + 1) * n];
        let ci = star.c[i];
        let err_i = star.err[i];
        let scale: f64 = row
            .iter()
            .zip(star.lo.iter().zip(&star.hi))
            .map(|(a, (l, h))| a.abs() * l.abs().max(h.abs()))
            .sum::<f64>();
        let margin = range_margin(self.settings.tolerance, n) * (1.0 + ci.abs() + scale) + err_i;
        let neg: Vec<f64> = row.iter().map(|v| -v).collect();
        let mut r = vec![0.0; n];
        for y in &star.duals {
            // `y^T A` and `y^T b` over the rows the multipliers were computed for.
            let (mut ya, mut yb) = (vec![0.0; n], 0.0);
            for (k, &yk) in y.iter().enumerate().take(rrows.len()) {
                if yk <= 0.0 {
                    continue;
                }
                for t in 0..n {
                    ya[t] += yk * rrows[k].a[t];
                }
                yb += yk * rrows[k].b;
            }
            let padded = || {
                let mut p = y.clone();
                p.resize(rrows.len(), 0.0);
                Some(p)
            };
            let sides = [
                (need_min, row, [ci, -err_i], true),
                (need_max, &neg[..], [-ci, -err_i], false),
            ];
            for (want, obj, off, active) in sides {
                if !want {
                    continue;
                }
                for t in 0..n {
                    r[t] = obj[t] + ya[t];
                }
                let low = box_range(&r, -yb, rlo, rhi).0 + off[0];
                if low >= margin && self.bound_proved(rlo, rhi, rrows, obj, &off, &padded()) {
                    self.progress.dual_fixes.fetch_add(1, Relaxed);
                    return Some(active);
                }
            }
        }
        None
    }

    fn add_point(&self, star: &mut Star, x: Vec<f64>) {
        if star.points.len() >= self.settings.point_pool.max(1) {
            star.points.remove(0);
        }
        star.points.push(x);
    }

    /// After a split where one half turned out empty: the other half goes on alone.
    fn after_split_one(&self, star: &mut Star) -> Step {
        if self.settings.overapprox
            && self.settings.overapprox_every_split
            && !self.overapprox_keep(star)
        {
            return Step::Prune;
        }
        Step::Continue
    }

    /// Tightens the star's box by LPs (outward by the margin, so it stays an over-approximation;
    /// each new bound is certified like any other pruning). A bound whose attaining point from an
    /// earlier contraction still satisfies the newest row cannot move, so its LP is skipped.
    /// Returns false if the star is (provably) empty.
    fn contract(&self, star: &mut Star) -> bool {
        let n = self.n_in();
        let (rlo, rhi) = self.relaxed_box(&star.lo, &star.hi);
        let rrows = self.relaxed(&star.rows);
        let tol = self.settings.tolerance;
        if star.box_points.len() != 2 * n {
            star.box_points = vec![None; 2 * n];
        }
        let newest = rrows.last();
        for k in 0..2 * n {
            let (j, upper) = (k / 2, k % 2 == 1);
            if let (Some(p), Some(r)) = (&star.box_points[k], newest) {
                if dot(&r.a, p) <= r.b {
                    continue;
                }
            }
            let mut e = vec![0.0; n];
            e[j] = if upper { -1.0 } else { 1.0 };
            let (out, y) = self.solve_duals(LpKind::Contract, &rlo, &rhi, &rrows, &e);
            match out {
                LpOutcome::Infeasible if self.infeasible_proved(&rlo, &rhi, &rrows, &y) => {
                    return false;
                }
                LpOutcome::Optimal { x, value } => {
                    let slack = tol * (1.0 + value.abs());
                    if upper {
                        // max x_j = -value: prove v - x_j >= 0.
                        let v = -value + slack;
                        if v < star.hi[j] && self.bound_proved(&rlo, &rhi, &rrows, &e, &[v], &y) {
                            star.hi[j] = v;
                        }
                    } else {
                        // min x_j = value: prove x_j - v >= 0.
                        let v = value - slack;
                        if v > star.lo[j] && self.bound_proved(&rlo, &rhi, &rrows, &e, &[-v], &y) {
                            star.lo[j] = v;
                        }
                    }
                    star.box_points[k] = Some(x);
                }
                _ => star.box_points[k] = None,
            }
        }
        for j in 0..n {
            if star.lo[j] > star.hi[j] {
                // A flat dimension after float noise: keep the hull of both bounds.
                let (a, b) = (star.lo[j].min(star.hi[j]), star.lo[j].max(star.hi[j]));
                star.lo[j] = a;
                star.hi[j] = b;
            }
        }
        true
    }

    /// Over-approximation from the star to the outputs: symbolic intervals (linear lower and
    /// upper functions of the input) give pre-activation bounds of the remaining layers, and each
    /// output row of a live disjunct is bounded below by back-substitution through the ReLU
    /// relaxations (which keeps the correlation between outputs, e.g. for `Y_1 - Y_0`). Drops the
    /// disjuncts it excludes from `star.live`; returns false if none is left.
    fn overapprox_keep(&self, star: &mut Star) -> bool {
        if star.live.is_empty() {
            return false;
        }
        let n = self.n_in();
        let bounds = if self.settings.backsub_bounds {
            self.backsub_bounds(star)
        } else {
            self.forward_bounds(star)
        };
        // Rigorous bounds for re-checking a pruning decision, built at the first one.
        let mut rigorous = Rigorous {
            next: (self.settings.backsub_bounds && bounds.len() > 1).then(|| bounds[1].clone()),
            ..Rigorous::default()
        };
        let tol = self.settings.tolerance;
        let (lo, hi) = (&star.lo, &star.hi);
        let mut keep = Vec::with_capacity(star.live.len());
        let layer = &self.net.layers[star.layer];
        let score = self.settings.split_by_score && layer.relu;
        let mut scores = vec![0.0; if score { layer.outputs } else { 0 }];
        for &di in &star.live {
            let d = &self.group.disjuncts[di];
            let mut lp_rows = Vec::with_capacity(d.rows.len());
            let mut excluded = false;
            // The row whose lower bound is closest to excluding the disjunct, and its
            // sensitivities to the star layer's neurons.
            let mut closest: (f64, Vec<f64>) = (f64::NEG_INFINITY, Vec::new());
            let gs: Vec<&[f64]> = d.rows.iter().map(|r| r.a_y.as_slice()).collect();
            let (fs, mut lambdas) = self.back_substitute_rows(star, &bounds, &gs, score);
            for (ri, (r, mut f)) in d.rows.iter().zip(fs).enumerate() {
                for t in 0..n {
                    f[t] += r.a_x[t];
                }
                let (fl, _) = box_range(&f[..n], f[n], lo, hi);
                let margin = slack(tol, &f[..n], f[n] - r.rhs) + r.coeff_err;
                if fl - r.rhs > margin && self.row_excludes_proved(star, &mut rigorous, r) {
                    excluded = true;
                    break;
                }
                if score && fl - r.rhs > closest.0 {
                    closest = (fl - r.rhs, std::mem::take(&mut lambdas[ri]));
                }
                lp_rows.push(Row {
                    a: f[..n].to_vec(),
                    b: r.rhs - f[n] + margin,
                });
            }
            if !excluded && self.settings.overapprox_lp && !lp_rows.is_empty() {
                let (rlo, rhi) = self.relaxed_box(lo, hi);
                let mut rows = self.relaxed(&star.rows);
                rows.extend(lp_rows);
                let (out, y) =
                    self.solve_duals(LpKind::Overapprox, &rlo, &rhi, &rows, &vec![0.0; n]);
                if out == LpOutcome::Infeasible
                    && self.overapprox_lp_proved(star, &mut rigorous, d, &rlo, &rhi, &y)
                {
                    excluded = true;
                }
            }
            if !excluded {
                keep.push(di);
                if score && closest.1.len() == scores.len() {
                    self.add_split_scores(star, &bounds[0], &closest.1, &mut scores);
                }
            }
        }
        if score && !keep.is_empty() {
            let mut order: Vec<usize> = (0..scores.len()).collect();
            order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
            star.order = Some(std::sync::Arc::new(order));
        }
        star.live = keep;
        !star.live.is_empty()
    }

    /// The star as a [`certify::StarMap`] with its decided neurons.
    fn star_map<'s>(star: &'s Star, decided: &'s [bool]) -> certify::StarMap<'s> {
        certify::StarMap {
            layer: star.layer,
            m: &star.m,
            c: &star.c,
            err: &star.err,
            decided,
            lo: &star.lo,
            hi: &star.hi,
        }
    }

    fn decided_flags(star: &Star) -> Vec<bool> {
        let n_cur = star.c.len();
        (0..n_cur)
            .map(|j| star.pattern[star.layer].get(j).is_some_and(|&p| p != -1))
            .collect()
    }

    /// The rigorous linear lower bounds of every row of a disjunct on the star (building the
    /// rigorous layer bounds on first use).
    fn rigorous_rows(
        &self,
        star: &Star,
        rigorous: &mut Rigorous,
        rows: &[&crate::spec::F64Row],
        coarse: bool,
    ) -> Vec<(Vec<f64>, f64)> {
        let decided = Self::decided_flags(star);
        let map = Self::star_map(star, &decided);
        let next = &rigorous.next;
        let rb = rigorous.slots[usize::from(!coarse)].get_or_insert_with(|| {
            // Output bounds only where a row needs the output magnitudes.
            let outputs = self
                .group
                .disjuncts
                .iter()
                .any(|d| d.rows.iter().any(|r| r.coeff_err > 0.0));
            match next {
                Some(b) if coarse => {
                    certify::rigorous_bounds_given(self.net, &map, outputs, false, Some(b.clone()))
                }
                _ => certify::rigorous_bounds(self.net, &map, outputs, coarse),
            }
        });
        rows.iter()
            .map(|r| certify::rigorous_row_lower(self.net, &map, rb, &r.a_x, &r.a_y, r.coeff_err))
            .collect()
    }

    /// May the float over-approximation's "row `r` exceeds its bound on the whole box" exclude
    /// its disjunct? Yes if certification is off, or if the rigorous lower bound of the row
    /// (exact network, all roundings bounded) exceeds `rhs` too; a failure is counted.
    fn row_excludes_proved(
        &self,
        star: &Star,
        rigorous: &mut Rigorous,
        r: &crate::spec::F64Row,
    ) -> bool {
        if !self.settings.certify {
            return true;
        }
        // `low > rhs` exactly (the `f64` comparison of two `f64`s is exact; NaN fails); first
        // with the coarse (cheap) rigorous bounds, then with the full ones.
        let ok = [true, false].into_iter().any(|coarse| {
            let (f, k) = self
                .rigorous_rows(star, rigorous, &[r], coarse)
                .pop()
                .expect("one row");
            certify::box_min_down(&f, k, &star.lo, &star.hi) > r.rhs
        });
        if !ok {
            self.progress.certificate_failures.fetch_add(1, Relaxed);
        }
        ok
    }

    /// May the over-approximation LP's (certified) infeasibility exclude disjunct `d`? Its
    /// output rows came from the float back-substitution; here they are replaced by the
    /// rigorous ones `f · x <= rhs - k` (implied by the disjunct on the star), and the LP
    /// multipliers `y` (or, failing that, a re-solve) must prove that system empty exactly.
    fn overapprox_lp_proved(
        &self,
        star: &Star,
        rigorous: &mut Rigorous,
        d: &GroupDisjunct,
        rlo: &[f64],
        rhi: &[f64],
        y: &Option<Vec<f64>>,
    ) -> bool {
        if !self.settings.certify {
            return true;
        }
        let refs: Vec<&crate::spec::F64Row> = d.rows.iter().collect();
        let mut rows = Vec::new();
        // The LP's own multipliers on the coarse, then on the full rigorous rows; then a re-solve.
        for coarse in [true, false] {
            let lows = self.rigorous_rows(star, rigorous, &refs, coarse);
            rows = self.relaxed(&star.rows);
            for (r, (f, k)) in d.rows.iter().zip(lows) {
                rows.push(Row {
                    a: f,
                    b: nn::interval::up(r.rhs - k),
                });
            }
            if y.as_ref().is_some_and(|y| {
                y.len() == rows.len() && certify::certifies_infeasible(rlo, rhi, &rows, y)
            }) {
                return true;
            }
        }
        let n = self.n_in();
        let (out, y2) = self.solve_duals(LpKind::Overapprox, rlo, rhi, &rows, &vec![0.0; n]);
        out == LpOutcome::Infeasible && self.infeasible_proved(rlo, rhi, &rows, &y2)
    }

    /// Adds to `scores` how much splitting each undecided unstable neuron of the star's layer
    /// could tighten a bound whose sensitivity to the neuron's output is `lambda_j`: the
    /// triangle relaxation's worst gap `u (-l) / (u - l)` times `|lambda_j|` (BaBSR-like).
    fn add_split_scores(
        &self,
        star: &Star,
        bounds: &(Vec<f64>, Vec<f64>),
        lambda: &[f64],
        scores: &mut [f64],
    ) {
        for (j, s) in scores.iter_mut().enumerate() {
            if Self::decided(star, j) {
                continue;
            }
            let (l, u) = (bounds.0[j], bounds.1[j]);
            if l < 0.0 && u > 0.0 {
                *s += lambda[j].abs() * u * (-l) / (u - l);
            }
        }
    }

    /// Pre-activation bounds `(lo, hi)` of every layer from the star's layer on, by forward
    /// symbolic intervals. For the star's own layer, decided neurons get exact bounds.
    /// Linear functions are stored coefficient-major (`s = n + 1` vectors over the neurons) so
    /// the layer products are contiguous dot products.
    fn forward_bounds(&self, star: &Star) -> Vec<(Vec<f64>, Vec<f64>)> {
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
            let exact = !layer.relu || Self::decided(star, j) || zl >= 0.0;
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
    fn backsub_bounds(&self, star: &mut Star) -> Vec<(Vec<f64>, Vec<f64>)> {
        let layers = &self.net.layers;
        let k0 = star.layer;
        // Rigorous bounds of the star's layer and (from the cache, which carries its rounding
        // errors) of the next one: they serve the rigorous re-check as they are.
        let decided = Self::decided_flags(star);
        let map = Self::star_map(star, &decided);
        let s_mag = map_magnitudes(&map);
        let mut out = vec![certify::star_layer_bounds(&map, &s_mag)];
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
        out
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
        let decided = Self::decided_flags(star);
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
        let map = Self::star_map(star, &decided);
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
                if !layer.relu || (t == star.layer && Self::decided(star, j)) {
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
    fn back_substitute_rows(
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

    /// Output constraints of a disjunct as rows over `x` on the star's output map.
    fn output_rows(&self, star: &Star, d: &GroupDisjunct, relax: bool) -> Vec<Row> {
        let n = self.n_in();
        let tol = self.settings.tolerance;
        let xmax = Self::box_abs_max(&star.lo, &star.hi);
        let gamma = (self.net.output_dim() as f64 + n as f64 + 4.0) * f64::EPSILON;
        d.rows
            .iter()
            .map(|r| {
                let mut a = r.a_x.clone();
                let mut b = r.rhs;
                // Rigorous bound of the rounding in `a`, `b` over the box plus the map errors.
                let mut mag = dot_abs(&r.a_x, &xmax) + r.rhs.abs();
                let mut map_err = 0.0;
                for (j, &ay) in r.a_y.iter().enumerate() {
                    if ay == 0.0 {
                        continue;
                    }
                    let mj = &star.m[j * n..(j + 1) * n];
                    for t in 0..n {
                        a[t] += ay * mj[t];
                    }
                    b -= ay * star.c[j];
                    mag += ay.abs() * (dot_abs(mj, &xmax) + star.c[j].abs());
                    map_err += ay.abs() * star.err[j];
                }
                if relax {
                    b += slack(tol, &a, b) + r.coeff_err + safe_up(map_err + gamma * mag);
                }
                Row { a, b }
            })
            .collect()
    }

    /// The whole activation region of `pattern` in the group's input region, as `A x <= b`:
    /// the box, the group's rows, and one phase row per ReLU neuron (`-(m_j x) <= c_j + err_j`
    /// for an active one, `m_j x <= -c_j + err_j` for an inactive one, rounded up; `err`
    /// bounds the float maps over the group's box as in the search), so it contains the exact
    /// region. With input splitting, the leaves of one pattern in different boxes all report
    /// this same polytope, which covers every piece (merging leaves by pattern loses nothing).
    fn pattern_polytope(&self, pattern: &[Vec<i8>]) -> (Vec<Vec<f64>>, Vec<f64>) {
        let n = self.n_in();
        let g = self.group;
        let mut root = self.root();
        root.rows.clear();
        let (mut a, mut b) = star_polytope(&root, n);
        for r in &g.rows {
            a.push(r.a.clone());
            b.push(r.b);
        }
        let l0 = &self.net.layers[0];
        let (mut m, mut c, mut err) = (l0.w.clone(), l0.b.clone(), self.first_layer_error());
        for (t, layer) in self.net.layers.iter().enumerate() {
            if layer.relu {
                for j in 0..layer.outputs {
                    let row = &m[j * n..(j + 1) * n];
                    if pattern[t][j] == 1 {
                        a.push(row.iter().map(|v| -v).collect());
                        b.push((c[j] + err[j]).next_up());
                    } else {
                        a.push(row.to_vec());
                        b.push((-c[j] + err[j]).next_up());
                        m[j * n..(j + 1) * n].iter_mut().for_each(|v| *v = 0.0);
                        c[j] = 0.0;
                        err[j] = 0.0;
                    }
                }
            }
            if t + 1 == self.net.layers.len() {
                break;
            }
            let e = self.compose_error_parts(t + 1, &m, &c, &err, &g.lo, &g.hi);
            let (m2, c2) = self.compose(t + 1, &m, &c);
            (m, c, err) = (m2, c2, e);
        }
        drop_rows_implied_by_box(&mut a, &mut b, 2 * n, &g.lo, &g.hi);
        (a, b)
    }

    /// A leaf: the network is affine on the star; check every live disjunct.
    fn leaf(&self, star: &Star) {
        let n = self.n_in();
        for &di in &star.live {
            if self.should_stop() {
                return;
            }
            let d = &self.group.disjuncts[di];
            let (rlo, rhi) = self.relaxed_box(&star.lo, &star.hi);
            let mut rows = self.relaxed(&star.rows);
            rows.extend(self.output_rows(star, d, true));
            let (out, y) = self.solve_duals(LpKind::Leaf, &rlo, &rhi, &rows, &vec![0.0; n]);
            let x = match out {
                LpOutcome::Infeasible if self.infeasible_proved(&rlo, &rhi, &rows, &y) => continue,
                LpOutcome::Optimal { x, .. } => Some(x),
                _ => None,
            };
            // The last exactly evaluated point that failed (reported when none passes, without
            // a second exact pass).
            let mut certain = None;
            let mut last_failed = None;
            if let Some(x) = &x {
                match exact_check(self.net, self.group, d, x) {
                    Ok(p) => certain = Some(p),
                    Err(p) => last_failed = Some(p),
                }
            }
            if certain.is_none() && self.settings.interior_witness {
                if let Some(xi) = self.interior_point(star, d) {
                    match exact_check(self.net, self.group, d, &xi) {
                        Ok(p) => certain = Some(p),
                        Err(p) => last_failed = Some(p),
                    }
                }
            }
            let status = if certain.is_some() {
                RegionStatus::Certain
            } else {
                RegionStatus::Uncertain
            };
            let (xr, yr) = match certain.or(last_failed) {
                Some(pair) => pair,
                None => {
                    let x: Vec<f64> = (0..n).map(|j| 0.5 * (star.lo[j] + star.hi[j])).collect();
                    match exact_check(self.net, self.group, d, &x) {
                        Ok(p) | Err(p) => p,
                    }
                }
            };
            match status {
                RegionStatus::Certain => {
                    self.progress.regions_certain.fetch_add(1, Relaxed);
                }
                RegionStatus::Uncertain => {
                    self.progress.regions_uncertain.fetch_add(1, Relaxed);
                }
            }
            let polytope = if self.mode == Mode::AllRegions && self.all_regions_split_depth() > 0 {
                self.pattern_polytope(&star.pattern)
            } else {
                star_polytope(star, n)
            };
            let region = Region::new(
                polytope,
                &star.m,
                &star.c,
                n,
                star.pattern.clone(),
                &xr,
                &yr,
                d.index,
                status,
            );
            (self.on_region)(region);
            if status == RegionStatus::Certain {
                self.record_found(xr, yr);
                if self.mode == Mode::FirstCounterexample {
                    return;
                }
            }
        }
    }

    /// A point of the star's unsafe part as far from its boundary rows as possible (the box is
    /// handled by clamping, so flat input dimensions do not force the margin to 0).
    fn interior_point(&self, star: &Star, d: &GroupDisjunct) -> Option<Vec<f64>> {
        let n = self.n_in();
        let g = self.group;
        let mut rows: Vec<Row> = star.rows.clone();
        rows.extend(self.output_rows(star, d, false));
        let mut lo: Vec<f64> = (0..n).map(|j| g.inner_lo[j].max(star.lo[j])).collect();
        let mut hi: Vec<f64> = (0..n).map(|j| g.inner_hi[j].min(star.hi[j])).collect();
        for j in 0..n {
            if lo[j] > hi[j] {
                lo[j] = star.lo[j];
                hi[j] = star.hi[j];
            }
        }
        lo.push(0.0);
        hi.push(1e3);
        let lp_rows: Vec<Row> = rows
            .iter()
            .map(|r| {
                let norm = r.a.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
                let mut a = r.a.clone();
                a.push(norm);
                Row { a, b: r.b }
            })
            .collect();
        let mut obj = vec![0.0; n];
        obj.push(-1.0);
        match self.solve(LpKind::Interior, &lo, &hi, &lp_rows, &obj) {
            LpOutcome::Optimal { mut x, .. } => {
                x.pop();
                Some(x)
            }
            _ => None,
        }
    }
}

/// The star's polytope as `A x <= b` including its box.
fn star_polytope(star: &Star, n: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut a = Vec::with_capacity(2 * n + star.rows.len());
    let mut b = Vec::with_capacity(2 * n + star.rows.len());
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        a.push(e.clone());
        b.push(star.hi[j]);
        e[j] = -1.0;
        a.push(e);
        b.push(-star.lo[j]);
    }
    for r in &star.rows {
        a.push(r.a.clone());
        b.push(r.b);
    }
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::drop_rows_implied_by_box;
    use crate::Rational;
    use proptest::prelude::*;

    proptest! {
        /// A dropped row holds (in exact rationals) at every box corner, hence on the whole box;
        /// the box rows are always kept.
        #[test]
        fn dropped_rows_hold_on_the_box(
            rows in proptest::collection::vec(
                (proptest::collection::vec(-1e3f64..1e3, 3), -3e3f64..3e3), 1..12),
            lo in proptest::collection::vec(-2.0f64..0.0, 3),
            width in proptest::collection::vec(0.0f64..2.0, 3),
        ) {
            let hi: Vec<f64> = lo.iter().zip(&width).map(|(l, w)| l + w).collect();
            let keep = 2;
            let mut a: Vec<Vec<f64>> = rows.iter().map(|r| r.0.clone()).collect();
            let mut b: Vec<f64> = rows.iter().map(|r| r.1).collect();
            let (a0, b0) = (a.clone(), b.clone());
            drop_rows_implied_by_box(&mut a, &mut b, keep, &lo, &hi);
            let q = |v: f64| Rational::from_float(v).unwrap();
            let mut kept = 0;
            for (i, (row, rhs)) in a0.iter().zip(&b0).enumerate() {
                let present = kept < a.len() && a[kept] == *row && b[kept] == *rhs;
                if present {
                    kept += 1;
                    continue;
                }
                prop_assert!(i >= keep, "box row {i} dropped");
                for mask in 0..8u32 {
                    let s: Rational = (0..3)
                        .map(|j| q(row[j]) * q(if mask >> j & 1 == 1 { hi[j] } else { lo[j] }))
                        .sum();
                    prop_assert!(s <= q(*rhs), "dropped row {i} fails at corner {mask}");
                }
            }
            prop_assert_eq!(kept, a.len());
        }
    }
}
