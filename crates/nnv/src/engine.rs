//! Exact star-set reachability (nnenum-style path enumeration) with a floating-point core
//! whose decisions are guarded.
//!
//! A star is a polytope `P` of inputs (an input box plus rows `a·x <= b` added by ReLU splits)
//! with an affine map `x -> M x + c` giving the current layer's pre-activations on `P`. A ReLU
//! neuron whose sign is constant on `P` is fixed; otherwise the star splits into the two halves,
//! so the leaves partition the input region into pieces on which the network is affine.
//!
//! Where floating point enters, and why the answers stay sound:
//! * `M`, `c`, the split rows and all LPs are `f64`. Every *pruning* decision (dropping a set
//!   because it is empty, fixing a neuron's phase, discarding a disjunct by over-approximation)
//!   is taken only when the float result clears a relative margin (`Settings::tolerance`):
//!   LPs that prune run on the polytope with every row relaxed by that margin, so an LP that is
//!   wrong by less than the margin cannot remove a real point. Splitting instead of fixing is
//!   always sound, so doubtful cases split. This is a float-guarded, not a certified, argument
//!   for `unsat` (no exact Farkas certificate is checked).
//! * Every counterexample is re-checked exactly: the witness is converted to rationals, run
//!   through the exact rational network and the exact unsafe formula. Only a witness that passes
//!   is `certain` (and only certain witnesses give `sat`); a feasible leaf whose witnesses fail
//!   is reported `uncertain` and makes an otherwise clean search answer `unknown`.

use crate::lp::{Lp, LpOutcome, LpSolver, Row};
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
    lo: Vec<f64>,
    hi: Vec<f64>,
    rows: Vec<Row>,
    witness: Option<Vec<f64>>,
    /// Indices (into the group's disjuncts) not yet excluded for this subtree.
    live: Vec<usize>,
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
}

enum Step {
    Continue,
    Split(Box<Star>),
    Prune,
}

fn slack(tol: f64, a: &[f64], b: f64) -> f64 {
    tol * (1.0 + b.abs() + a.iter().map(|v| v.abs()).sum::<f64>())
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

impl Search<'_> {
    fn n_in(&self) -> usize {
        self.net.input_dim()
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

    fn solve(&self, lo: &[f64], hi: &[f64], rows: &[Row], objective: &[f64]) -> LpOutcome {
        self.progress.lps.fetch_add(1, Relaxed);
        self.lp.minimise(&Lp {
            lo,
            hi,
            rows,
            objective,
        })
    }

    /// Root star of the group.
    fn root(&self) -> Star {
        let l0 = &self.net.layers[0];
        Star {
            layer: 0,
            neuron: 0,
            m: l0.w.clone(),
            c: l0.b.clone(),
            lo: self.group.lo.clone(),
            hi: self.group.hi.clone(),
            rows: self.group.rows.clone(),
            witness: None,
            live: (0..self.group.disjuncts.len()).collect(),
        }
    }

    /// Runs the search from the root (caller installs the rayon pool).
    pub fn run(&self) {
        let mut root = self.root();
        // The root needs a witness; an empty input region has no counterexample.
        let (rlo, rhi) = self.relaxed_box(&root.lo, &root.hi);
        let rrows = self.relaxed(&root.rows);
        match self.solve(&rlo, &rhi, &rrows, &vec![0.0; self.n_in()]) {
            LpOutcome::Infeasible => return,
            LpOutcome::Optimal { x, .. } => root.witness = Some(x),
            LpOutcome::Failed(_) => {}
        }
        if self.mode == Mode::FirstCounterexample && self.sample(&root) {
            return;
        }
        self.progress.open.fetch_add(1, Relaxed);
        self.progress.branches.fetch_add(1, Relaxed);
        self.explore(root);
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
        if let Some(w) = &root.witness {
            points.push(w.clone());
        }
        points.push((0..n).map(|i| 0.5 * (g.inner_lo[i] + g.inner_hi[i])).collect());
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
                Step::Prune => break,
                Step::Split(other) => {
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
        let layer_done = !layer.relu || star.neuron >= layer.outputs;
        if layer_done {
            if last {
                self.leaf(star);
                return Step::Prune;
            }
            // Compose with the next layer.
            let next = &layers[star.layer + 1];
            let n = self.n_in();
            let mut m = vec![0.0; next.outputs * n];
            let mut c = next.b.clone();
            for o in 0..next.outputs {
                let w = next.row(o);
                let mo = &mut m[o * n..(o + 1) * n];
                for (k, &wk) in w.iter().enumerate() {
                    if wk == 0.0 {
                        continue;
                    }
                    let row = &star.m[k * n..(k + 1) * n];
                    for j in 0..n {
                        mo[j] += wk * row[j];
                    }
                    c[o] += wk * star.c[k];
                }
            }
            star.m = m;
            star.c = c;
            star.layer += 1;
            star.neuron = 0;
            if self.settings.overapprox && !self.overapprox_keep(star) {
                return Step::Prune;
            }
            return Step::Continue;
        }
        self.decide_neuron(star)
    }

    fn zero_neuron(star: &mut Star, i: usize, n: usize) {
        star.m[i * n..(i + 1) * n].iter_mut().for_each(|v| *v = 0.0);
        star.c[i] = 0.0;
    }

    fn decide_neuron(&self, star: &mut Star) -> Step {
        let n = self.n_in();
        let i = star.neuron;
        let tol = self.settings.tolerance;
        let row: Vec<f64> = star.m[i * n..(i + 1) * n].to_vec();
        let ci = star.c[i];
        let scale: f64 = row
            .iter()
            .zip(star.lo.iter().zip(&star.hi))
            .map(|(a, (l, h))| a.abs() * l.abs().max(h.abs()))
            .sum::<f64>();
        let margin = tol * (1.0 + ci.abs() + scale);
        if self.settings.interval_fix {
            let (l, u) = box_range(&row, ci, &star.lo, &star.hi);
            if l >= margin {
                star.neuron += 1;
                return Step::Continue;
            }
            if u <= -margin {
                Self::zero_neuron(star, i, n);
                star.neuron += 1;
                return Step::Continue;
            }
        }
        let (rlo, rhi) = self.relaxed_box(&star.lo, &star.hi);
        let rrows = self.relaxed(&star.rows);
        let wv = star.witness.as_ref().map(|w| dot(&row, w) + ci);
        let neg: Vec<f64> = row.iter().map(|v| -v).collect();
        // (need_min, need_max)
        let (need_min, need_max) = match wv {
            Some(v) if self.settings.witness_one_sided && v > 0.0 => (true, false),
            Some(v) if self.settings.witness_one_sided && v < 0.0 => (false, true),
            _ => (true, true),
        };
        let mut min_pt = None;
        let mut max_pt = None;
        if need_min {
            match self.solve(&rlo, &rhi, &rrows, &row) {
                LpOutcome::Infeasible => return Step::Prune,
                LpOutcome::Optimal { x, value } => {
                    if value + ci >= margin {
                        // Positive on the whole (relaxed) star: active.
                        star.neuron += 1;
                        return Step::Continue;
                    }
                    min_pt = Some(x);
                }
                LpOutcome::Failed(_) => {}
            }
        }
        if need_max {
            match self.solve(&rlo, &rhi, &rrows, &neg) {
                LpOutcome::Infeasible => return Step::Prune,
                LpOutcome::Optimal { x, value } => {
                    if -value + ci <= -margin {
                        Self::zero_neuron(star, i, n);
                        star.neuron += 1;
                        return Step::Continue;
                    }
                    max_pt = Some(x);
                }
                LpOutcome::Failed(_) => {}
            }
        }
        // Split: `star` becomes the active half, `other` the inactive half.
        let mut other = star.clone();
        star.rows.push(Row { a: neg.clone(), b: ci });
        other.rows.push(Row {
            a: row.clone(),
            b: -ci,
        });
        Self::zero_neuron(&mut other, i, n);
        let w_pos = match wv {
            Some(v) if v > 0.0 => star.witness.clone(),
            _ => max_pt,
        };
        let w_neg = match wv {
            Some(v) if v < 0.0 => star.witness.clone(),
            _ => min_pt,
        };
        star.witness = w_pos;
        other.witness = w_neg;
        star.neuron += 1;
        other.neuron += 1;
        if self.settings.contract_box {
            self.contract(star);
            self.contract(&mut other);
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

    /// Tightens the star's box by LPs (outward by the margin, so it stays an over-approximation).
    fn contract(&self, star: &mut Star) {
        let n = self.n_in();
        let (rlo, rhi) = self.relaxed_box(&star.lo, &star.hi);
        let rrows = self.relaxed(&star.rows);
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            if let LpOutcome::Optimal { value, .. } = self.solve(&rlo, &rhi, &rrows, &e) {
                let v = value - self.settings.tolerance * (1.0 + value.abs());
                star.lo[j] = star.lo[j].max(v);
            }
            e[j] = -1.0;
            if let LpOutcome::Optimal { value, .. } = self.solve(&rlo, &rhi, &rrows, &e) {
                let v = -value + self.settings.tolerance * (1.0 + value.abs());
                star.hi[j] = star.hi[j].min(v);
            }
            if star.lo[j] > star.hi[j] {
                // Float noise on a flat dimension: keep the hull of both.
                let (a, b) = (star.lo[j].min(star.hi[j]), star.lo[j].max(star.hi[j]));
                star.lo[j] = a;
                star.hi[j] = b;
            }
        }
    }

    /// Symbolic-interval over-approximation from the star to the outputs. Drops the disjuncts
    /// it excludes from `star.live`; returns false if none is left.
    fn overapprox_keep(&self, star: &mut Star) -> bool {
        if star.live.is_empty() {
            return false;
        }
        let n = self.n_in();
        let s = n + 1; // stride: n coefficients + constant
        let layers = &self.net.layers;
        let layer = &layers[star.layer];
        let n_cur = layer.outputs;
        let lo = &star.lo;
        let hi = &star.hi;
        let range = |f: &[f64]| box_range(&f[..n], f[n], lo, hi);
        // Post-activation bounds of the current layer.
        let mut lower = vec![0.0; n_cur * s];
        let mut upper = vec![0.0; n_cur * s];
        for j in 0..n_cur {
            let mut z = star.m[j * n..(j + 1) * n].to_vec();
            z.push(star.c[j]);
            let (zl, zu) = range(&z);
            let fixed = !layer.relu || j < star.neuron || zl >= 0.0;
            if fixed {
                lower[j * s..(j + 1) * s].copy_from_slice(&z);
                upper[j * s..(j + 1) * s].copy_from_slice(&z);
            } else if zu <= 0.0 {
                // zero
            } else {
                let k = zu / (zu - zl);
                for t in 0..s {
                    upper[j * s + t] = k * z[t];
                }
                upper[j * s + n] -= k * zl;
                if zu > -zl {
                    lower[j * s..(j + 1) * s].copy_from_slice(&z);
                }
            }
        }
        for next in &layers[star.layer + 1..] {
            let mut nl = vec![0.0; next.outputs * s];
            let mut nu = vec![0.0; next.outputs * s];
            for o in 0..next.outputs {
                let (lrow, urow) = (&mut nl[o * s..(o + 1) * s], &mut nu[o * s..(o + 1) * s]);
                lrow[n] = next.b[o];
                urow[n] = next.b[o];
                for (k, &w) in next.row(o).iter().enumerate() {
                    if w == 0.0 {
                        continue;
                    }
                    let (pl, pu) = if w > 0.0 {
                        (&lower[k * s..(k + 1) * s], &upper[k * s..(k + 1) * s])
                    } else {
                        (&upper[k * s..(k + 1) * s], &lower[k * s..(k + 1) * s])
                    };
                    for t in 0..s {
                        lrow[t] += w * pl[t];
                        urow[t] += w * pu[t];
                    }
                }
            }
            if next.relu {
                for o in 0..next.outputs {
                    let (l, _) = range(&nl[o * s..(o + 1) * s]);
                    let (_, u) = range(&nu[o * s..(o + 1) * s]);
                    if l >= 0.0 {
                        continue;
                    }
                    if u <= 0.0 {
                        nl[o * s..(o + 1) * s].iter_mut().for_each(|v| *v = 0.0);
                        nu[o * s..(o + 1) * s].iter_mut().for_each(|v| *v = 0.0);
                        continue;
                    }
                    let k = u / (u - l);
                    for t in 0..s {
                        nu[o * s + t] *= k;
                    }
                    nu[o * s + n] -= k * l;
                    if u <= -l {
                        nl[o * s..(o + 1) * s].iter_mut().for_each(|v| *v = 0.0);
                    }
                }
            }
            lower = nl;
            upper = nu;
        }
        // For each live disjunct: lower linear bound of each row's left side, minus rhs.
        let tol = self.settings.tolerance;
        let mut keep = Vec::with_capacity(star.live.len());
        for &di in &star.live {
            let d = &self.group.disjuncts[di];
            let mut lp_rows = Vec::with_capacity(d.rows.len());
            let mut excluded = false;
            for r in &d.rows {
                let mut f = r.a_x.clone();
                f.push(0.0);
                for (j, &a) in r.a_y.iter().enumerate() {
                    if a == 0.0 {
                        continue;
                    }
                    let src = if a > 0.0 { &lower } else { &upper };
                    for t in 0..s {
                        f[t] += a * src[j * s + t];
                    }
                }
                let (fl, _) = range(&f);
                let margin = slack(tol, &f[..n], f[n] - r.rhs) + r.coeff_err;
                if fl - r.rhs > margin {
                    excluded = true;
                    break;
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
                if self.solve(&rlo, &rhi, &rows, &vec![0.0; n]) == LpOutcome::Infeasible {
                    excluded = true;
                }
            }
            if !excluded {
                keep.push(di);
            }
        }
        star.live = keep;
        !star.live.is_empty()
    }

    /// Output constraints of a disjunct as rows over `x` on the star's output map.
    fn output_rows(&self, star: &Star, d: &GroupDisjunct, relax: bool) -> Vec<Row> {
        let n = self.n_in();
        let tol = self.settings.tolerance;
        d.rows
            .iter()
            .map(|r| {
                let mut a = r.a_x.clone();
                let mut b = r.rhs;
                for (j, &ay) in r.a_y.iter().enumerate() {
                    if ay == 0.0 {
                        continue;
                    }
                    for t in 0..n {
                        a[t] += ay * star.m[j * n + t];
                    }
                    b -= ay * star.c[j];
                }
                if relax {
                    b += slack(tol, &a, b) + r.coeff_err;
                }
                Row { a, b }
            })
            .collect()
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
            let x = match self.solve(&rlo, &rhi, &rows, &vec![0.0; n]) {
                LpOutcome::Infeasible => continue,
                LpOutcome::Optimal { x, .. } => Some(x),
                LpOutcome::Failed(_) => None,
            };
            let mut certain = None;
            let mut last_try = x.clone();
            if let Some(x) = &x {
                certain = exact_check(self.net, self.group, d, x).ok();
            }
            if certain.is_none() && self.settings.interior_witness {
                if let Some(xi) = self.interior_point(star, d) {
                    certain = exact_check(self.net, self.group, d, &xi).ok();
                    last_try = Some(xi);
                }
            }
            let status = if certain.is_some() {
                RegionStatus::Certain
            } else {
                RegionStatus::Uncertain
            };
            let (xr, yr) = match certain {
                Some(pair) => pair,
                None => {
                    let x = last_try.unwrap_or_else(|| {
                        (0..n).map(|j| 0.5 * (star.lo[j] + star.hi[j])).collect()
                    });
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
            let region = Region::new(star_polytope(star, n), &star.m, &star.c, n, &xr, &yr, d.index, status);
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
        match self.solve(&lo, &hi, &lp_rows, &obj) {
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
