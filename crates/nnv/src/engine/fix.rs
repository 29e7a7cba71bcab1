//! Phase fixing: deciding the sign of the next neuron of a star's layer without a split, by
//! the interval range of its row over the box, by the multipliers of earlier LPs of the star
//! (`dual_fix`), or by a minimising and a maximising LP over the star; the LPs' optimal points
//! and multipliers are kept on the star for the neurons after it.
//!
//! Not for: splitting a neuron that stays unstable (`split`), nor bounds of later layers
//! (`bounds`, `overapprox`).
//!
//! Where floating point enters, and why it is safe (an LP optimum fixes a neuron only after the
//! exact check of its multipliers, see `certified`):
//! * Fixing a neuron by the interval range of its row over the box uses a margin of
//!   `t · (1 + |c| + Σ|a| |x|max) + err` with `t = max(tolerance, 2γ_{n+2})` (`range_margin`),
//!   which covers the rounding of the range for every `tolerance`, 0 included.
//! * A neuron may also be fixed by the multipliers of an earlier LP of the star or its
//!   ancestors (`dual_fix`): any `y >= 0` bounds every objective over the polytope; the float
//!   bound only proposes, the exact check of `certify` decides, as for an LP optimum.

use super::star::{box_range, dot, Star, Step};
use super::{LpKind, Search};
use crate::cert;
use crate::lp::{LpOutcome, Row};
use std::sync::atomic::Ordering::Relaxed;

/// The relative margin of a float decision about an affine form over `n` inputs evaluated on a
/// box: the configured `tolerance`, but never less than twice the rounding of the evaluation
/// itself (`γ_{n+2}`, the dot-product bound of the range and its margin), so the interval
/// decisions stay sound even with `tolerance=0`.
fn range_margin(tolerance: f64, n: usize) -> f64 {
    let k = (n + 2) as f64 * f64::EPSILON;
    tolerance.max(2.0 * k / (1.0 - k))
}

impl Search<'_> {
    /// Decides neuron `star.neuron` of the star's layer without a split where its sign is
    /// constant on the star: by the interval range of its row over the box, then (unless the
    /// star's points already lie on both sides of zero) by earlier multipliers or LPs.
    /// `Some(Step::Continue)`: decided; `Some(Step::Prune)`: the star is (provably) empty;
    /// `None`: the neuron is to be split.
    pub(super) fn fix_neuron(&self, star: &mut Star) -> Option<Step> {
        let n = self.n_in();
        let i = star.neuron;
        let row: Vec<f64> = star.m[i * n..(i + 1) * n].to_vec();
        let ci = star.c[i];
        let margin = self.fix_margin(star);
        if self.settings.interval_fix {
            let (l, u) = box_range(&row, ci, &star.lo, &star.hi);
            if l >= margin {
                self.decide(star, cert::Phase::Active, &[]);
                return Some(Step::Continue);
            }
            if u <= -margin {
                self.decide(star, cert::Phase::Inactive, &[]);
                return Some(Step::Continue);
            }
        }
        let (need_min, need_max) = self.sides_to_bound(star, &row, ci);
        if !(need_min || need_max) {
            return None;
        }
        self.fix_by_lp(star, &row, margin, need_min, need_max)
    }

    /// The margin a float bound of neuron `star.neuron` must clear to fix it:
    /// `t · (1 + |c_i| + Σ|a| |x|max) + err_i` ([`range_margin`]).
    fn fix_margin(&self, star: &Star) -> f64 {
        let n = self.n_in();
        let i = star.neuron;
        let row = &star.m[i * n..(i + 1) * n];
        let ci = star.c[i];
        let scale: f64 = row
            .iter()
            .zip(star.lo.iter().zip(&star.hi))
            .map(|(a, (l, h))| a.abs() * l.abs().max(h.abs()))
            .sum::<f64>();
        // The float margin covers the rounding of `box_range` (`range_margin`); `err_i` covers
        // the difference between the float map and the exact pre-activation.
        let err_i = star.err[i];
        range_margin(self.settings.tolerance, n) * (1.0 + ci.abs() + scale) + err_i
    }

    /// Which bounds of the neuron (row `row`, constant `ci`) an LP has to try, `(min, max)`:
    /// with `witness_one_sided`, none when the star's points lie on both sides of zero (the
    /// neuron is split without an LP) and only the side that could prove the sign of points all
    /// on one side; otherwise both.
    fn sides_to_bound(&self, star: &Star, row: &[f64], ci: f64) -> (bool, bool) {
        let vals: Vec<f64> = star.points.iter().map(|p| dot(row, p) + ci).collect();
        let has_pos = vals.iter().any(|&v| v > 0.0);
        let has_neg = vals.iter().any(|&v| v < 0.0);
        let one_sided = self.settings.witness_one_sided;
        match (has_pos, has_neg) {
            (true, true) if one_sided => (false, false),
            (true, false) if one_sided => (true, false),
            (false, true) if one_sided => (false, true),
            _ => (true, true),
        }
    }

    /// Fixes the neuron by earlier multipliers ([`Search::dual_fix`]) or by the minimising and
    /// maximising LPs over the relaxed star (answers as [`Search::fix_neuron`]); keeps the LPs'
    /// points and multipliers on the star otherwise.
    fn fix_by_lp(
        &self,
        star: &mut Star,
        row: &[f64],
        margin: f64,
        need_min: bool,
        need_max: bool,
    ) -> Option<Step> {
        let i = star.neuron;
        let ci = star.c[i];
        let err_i = star.err[i];
        let neg: Vec<f64> = row.iter().map(|v| -v).collect();
        let (rlo, rhi) = self.relaxed_box(&star.lo, &star.hi);
        let rrows = self.relaxed(&star.rows);
        if let Some((active, y)) = self.dual_fix(star, &rlo, &rhi, &rrows, need_min, need_max) {
            let phase = if active {
                cert::Phase::Active
            } else {
                cert::Phase::Inactive
            };
            self.decide(star, phase, &y);
            return Some(Step::Continue);
        }
        // The minimising LP of `row` can prove the neuron active, the one of `-row` inactive:
        // the objective plus its constant `off[0]` clears `margin` on the relaxed star, and
        // `objective·x + off[0] - err_i >= 0` is proved there.
        let sides = [
            (
                need_min,
                LpKind::FixMin,
                row,
                [ci, -err_i],
                cert::Phase::Active,
            ),
            (
                need_max,
                LpKind::FixMax,
                &neg[..],
                [-ci, -err_i],
                cert::Phase::Inactive,
            ),
        ];
        for (want, kind, objective, off, phase) in sides {
            if !want {
                continue;
            }
            let (out, y) = self.solve_duals(kind, &rlo, &rhi, &rrows, objective);
            match out {
                LpOutcome::Infeasible => {
                    if let Some(y) = self.infeasible_proof(&rlo, &rhi, &rrows, &y) {
                        self.note_end(star, || cert::End::Empty(cert::sparse(&y)));
                        return Some(Step::Prune);
                    }
                }
                LpOutcome::Optimal { x, value } => {
                    let proof = (value + off[0] >= margin)
                        .then(|| self.bound_proof(&rlo, &rhi, &rrows, objective, &off, &y))
                        .flatten();
                    if let Some(proof) = proof {
                        self.decide(star, phase, &proof);
                        return Some(Step::Continue);
                    }
                    self.add_point(star, x);
                    self.add_dual(star, y);
                }
                _ => {}
            }
        }
        None
    }

    /// Decides the star's current neuron and records the fix with the multipliers that proved
    /// it (none: by the box range).
    fn decide(&self, star: &mut Star, phase: cert::Phase, y: &[f64]) {
        let neuron = star.neuron;
        match phase {
            cert::Phase::Active => star.keep_neuron(neuron),
            cert::Phase::Inactive => star.zero_neuron(neuron, self.n_in()),
        }
        self.note(star, || cert::Step::Fix {
            neuron,
            phase,
            y: cert::sparse(y),
        });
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
    /// ([`Search::bound_proof`]) decides, as for an LP optimum. `Some((true, y))`: active,
    /// `Some((false, y))`: inactive, with the multipliers that proved it. Costs `O(rows · n)` per multiplier vector instead of an LP.
    fn dual_fix(
        &self,
        star: &Star,
        rlo: &[f64],
        rhi: &[f64],
        rrows: &[Row],
        need_min: bool,
        need_max: bool,
    ) -> Option<(bool, Vec<f64>)> {
        if star.duals.is_empty() {
            return None;
        }
        let n = self.n_in();
        let i = star.neuron;
        let row = &star.m[i * n..(i + 1) * n];
        let ci = star.c[i];
        let err_i = star.err[i];
        let margin = self.fix_margin(star);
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
                if low < margin {
                    continue;
                }
                if let Some(proof) = self.bound_proof(rlo, rhi, rrows, obj, &off, &padded()) {
                    self.progress.dual_fixes.fetch_add(1, Relaxed);
                    return Some((active, proof));
                }
            }
        }
        None
    }

    /// Keeps a point of the star (at most `point_pool`, the oldest dropped first).
    pub(super) fn add_point(&self, star: &mut Star, x: Vec<f64>) {
        if star.points.len() >= self.settings.point_pool.max(1) {
            star.points.remove(0);
        }
        star.points.push(x);
    }
}
