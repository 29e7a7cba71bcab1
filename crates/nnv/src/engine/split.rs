//! Splitting: which neuron of a star's layer is decided next (in the order `overapprox`
//! scored), how many levels of input splitting the root gets and where its box is bisected,
//! and the ReLU split of a star into its active and inactive halves, each tightened by box
//! contraction and re-checked by the over-approximation.
//!
//! Not for: the recursion over the halves (`worker`), nor fixing a neuron without a split
//! (`fix`).
//!
//! Where floating point enters, and why it is safe:
//! * Input splitting (`split_input`) bisects the box before ReLU splitting and drops a half only
//!   when the (certified) over-approximation excludes every disjunct on it; the halves cover the
//!   box, so no input is lost.
//! * The split rows contain the exact halves (`err` bounds the float map, see `star`), and a
//!   contracted box bound is certified like any other prune (see `certified`).

use super::star::{dot, Star, Step};
use super::{LpKind, Mode, Search};
use crate::cert;
use crate::lp::{LpOutcome, Row};

impl Star {
    /// The next undecided neuron of the star's (ReLU) layer in the star's order.
    pub(super) fn next_neuron(&self) -> Option<usize> {
        let p = &self.pattern[self.layer];
        match &self.order {
            Some(order) => order.iter().copied().find(|&j| p[j] == -1),
            None => (0..p.len()).find(|&j| p[j] == -1),
        }
    }
}

impl Search<'_> {
    /// Input splitting levels in all-regions mode: the setting, for networks with at least
    /// `input_split_min_relus_all_regions` ReLU neurons, else none.
    pub(super) fn all_regions_split_depth(&self) -> usize {
        if self.net.relu_count() >= self.settings.input_split_min_relus_all_regions {
            self.settings.input_split_depth_all_regions
        } else {
            0
        }
    }

    /// Levels of input splitting before the ReLU search on the root (0: none): the mode's
    /// setting, where the over-approximation is on and few enough inputs are free.
    pub(super) fn input_split_depth(&self, root: &Star) -> usize {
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
            depth
        } else {
            0
        }
    }

    /// Where to bisect the star's box, `(j, mid)`: along the input with the largest width
    /// times first-layer weight mass, at its midpoint; `None` where the midpoint is not strictly
    /// inside (a width at float resolution).
    pub(super) fn input_bisection(&self, star: &Star) -> Option<(usize, f64)> {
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
        (star.lo[j] < mid && mid < star.hi[j]).then_some((j, mid))
    }

    /// The two halves of the star's box at `x_j = mid` (low, high), each with the star's points
    /// inside it and whether the over-approximation keeps it (certified as every prune). The
    /// halves cover the box (the midpoint belongs to both).
    pub(super) fn input_halves(&self, star: Star, j: usize, mid: f64) -> [(Star, bool); 2] {
        let n = self.n_in();
        let mut halves = [star.clone(), star];
        halves[0].hi[j] = mid;
        halves[1].lo[j] = mid;
        halves.map(|mut h| {
            h.box_points.clear();
            h.points
                .retain(|p| (0..n).all(|t| h.lo[t] <= p[t] && p[t] <= h.hi[t]));
            let keep = self.overapprox_keep(&mut h);
            (h, keep)
        })
    }

    pub(super) fn split_neuron(&self, star: &mut Star) -> Step {
        let n = self.n_in();
        let i = star.neuron;
        let row: Vec<f64> = star.m[i * n..(i + 1) * n].to_vec();
        let ci = star.c[i];
        let err_i = star.err[i];
        let neg: Vec<f64> = row.iter().map(|v| -v).collect();
        // The certificate: the steps so far belong to the node this split ends (or continues).
        let parent = std::mem::take(&mut star.journal);
        let mut other = star.clone();
        star.rows.push(Row {
            a: neg.clone(),
            b: (ci + err_i).next_up(),
        });
        other.rows.push(Row {
            a: row.clone(),
            b: (-ci + err_i).next_up(),
        });
        other.zero_neuron(i, n);
        star.keep_neuron(i);
        star.points.retain(|p| dot(&row, p) + ci >= 0.0);
        other.points.retain(|p| dot(&row, p) + ci <= 0.0);
        if self.settings.contract_box
            && n <= self.settings.contract_max_inputs
            && self.mode == Mode::FirstCounterexample
        {
            // Never while recording (the contracted bounds are not certificate steps).
            debug_assert!(!self.record);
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
            let keep_star = self.overapprox_keep(star);
            match (keep_star, keep_other) {
                (false, false) => {
                    if self.record {
                        let end = cert::End::Split {
                            neuron: i,
                            active: Box::new(star.node()),
                            inactive: Box::new(other.node()),
                        };
                        star.end = Some(end);
                        star.journal = parent;
                    }
                    return Step::Prune;
                }
                (false, true) => {
                    let pruned = star.node();
                    *star = other;
                    self.continue_one_side(star, parent, i, cert::Phase::Inactive, pruned);
                    return Step::Continue;
                }
                (true, false) => {
                    let pruned = other.node();
                    self.continue_one_side(star, parent, i, cert::Phase::Active, pruned);
                    return Step::Continue;
                }
                (true, true) => {}
            }
        }
        star.parent_journal = parent;
        Step::Split(Box::new(other))
    }

    /// The certificate of a split whose other side is pruned: the star's journal becomes the
    /// parent's steps, the one-sided split and the kept side's own steps.
    fn continue_one_side(
        &self,
        star: &mut Star,
        parent: Vec<cert::Step>,
        neuron: usize,
        kept: cert::Phase,
        pruned: cert::Node,
    ) {
        if !self.record {
            return;
        }
        let own = std::mem::replace(&mut star.journal, parent);
        star.journal.push(cert::Step::SplitOne {
            neuron,
            kept,
            other: Box::new(pruned),
        });
        star.journal.extend(own);
    }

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
                LpOutcome::Infeasible
                    if self.infeasible_proof(&rlo, &rhi, &rrows, &y).is_some() =>
                {
                    return false;
                }
                LpOutcome::Optimal { x, value } => {
                    let slack = tol * (1.0 + value.abs());
                    if upper {
                        // max x_j = -value: prove v - x_j >= 0.
                        let v = -value + slack;
                        if v < star.hi[j]
                            && self.bound_proof(&rlo, &rhi, &rrows, &e, &[v], &y).is_some()
                        {
                            star.hi[j] = v;
                        }
                    } else {
                        // min x_j = value: prove x_j - v >= 0.
                        let v = value - slack;
                        if v > star.lo[j]
                            && self
                                .bound_proof(&rlo, &rhi, &rrows, &e, &[-v], &y)
                                .is_some()
                        {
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
}
