//! The search loop over one input group: the root star and its LP witness, the root's
//! over-approximation and falsification, the input-split recursion, then the depth-first
//! exploration of the stars (rayon work stealing at every split), one decision per step: fix or
//! split the next neuron, compose with the next layer, or check the leaf.
//!
//! Not for: the decisions themselves (`fix`, `split`, `overapprox`, `leaf`, `falsify`), nor
//! the counters, modes and stop flags it reports through (the parent module).
//!
//! Where floating point enters: nowhere of its own; every prune and fix it acts on is certified
//! where it is decided (the parent module lists where).

use super::star::{Star, Step};
use super::{LpKind, Mode, Search};
use crate::cert;
use crate::lp::LpOutcome;
use std::sync::atomic::Ordering::Relaxed;

impl Search<'_> {
    /// Runs the search from the root (caller installs the rayon pool). Returns the group's
    /// proof tree (complete only if the search closed every branch; meaningful only when
    /// recording).
    pub fn run(&self) -> cert::Node {
        self.progress.groups_started.fetch_add(1, Relaxed);
        let mut root = match self.feasible_root() {
            Ok(root) => root,
            Err(y) => return cert::Node::new(Vec::new(), cert::End::Empty(cert::sparse(&y))),
        };
        // Disjuncts the over-approximation excludes on the whole region need no falsification.
        if self.settings.overapprox && !self.overapprox_keep(&mut root) {
            return root.node();
        }
        if self.mode == Mode::FirstCounterexample && self.sample(&root) {
            return cert::Node::new(Vec::new(), cert::End::Open);
        }
        self.progress.open.fetch_add(1, Relaxed);
        self.progress.branches.fetch_add(1, Relaxed);
        match self.input_split_depth(&root) {
            0 => self.explore(root),
            depth => self.split_input(root, depth),
        }
    }

    /// The root star of the group with the root LP's point as its first witness; `Err` with
    /// the multipliers where the LP proves the input region empty.
    fn feasible_root(&self) -> Result<Star, Vec<f64>> {
        let mut root = self.root();
        // The root needs a witness; an empty input region has no counterexample.
        let (rlo, rhi) = self.relaxed_box(&root.lo, &root.hi);
        let rrows = self.relaxed(&root.rows);
        let (out, y) = self.solve_duals(LpKind::Root, &rlo, &rhi, &rrows, &vec![0.0; self.n_in()]);
        match out {
            LpOutcome::Infeasible => {
                if let Some(y) = self.infeasible_proof(&rlo, &rhi, &rrows, &y) {
                    return Err(y);
                }
            }
            LpOutcome::Optimal { x, .. } => root.points.push(x),
            _ => {}
        }
        Ok(root)
    }

    /// Input splitting before ReLU splitting (to the depth that `input_split_depth` chooses for
    /// the mode and the number of inputs): bisects the star's box along the input with the
    /// largest width times first-layer weight mass, drops the halves the over-approximation
    /// excludes (certified as every prune), and runs the ReLU search on the rest after `depth`
    /// levels. The halves cover the box (the midpoint belongs to both), so nothing is lost; the
    /// smaller boxes tighten every interval and relaxation bound, which is what makes hard
    /// proofs short (as box contraction does).
    fn split_input(&self, mut star: Star, depth: usize) -> cert::Node {
        if depth == 0 || self.should_stop() {
            return self.explore(star);
        }
        let Some((j, mid)) = self.input_bisection(&star) else {
            return self.explore(star);
        };
        let steps = std::mem::take(&mut star.journal);
        let [(mut low, keep_low), (mut high, keep_high)] = self.input_halves(star, j, mid);
        let at = cert::dyadic_text(mid);
        match (keep_low, keep_high) {
            (false, false) => {
                self.progress.pruned.fetch_add(1, Relaxed);
                self.progress.open.fetch_sub(1, Relaxed);
                let end = cert::End::InputSplit {
                    input: j,
                    at,
                    low: Box::new(low.node()),
                    high: Box::new(high.node()),
                };
                cert::Node::new(steps, end)
            }
            (true, true) => {
                self.progress.open.fetch_add(1, Relaxed);
                self.progress.branches.fetch_add(1, Relaxed);
                let (a, b) = rayon::join(
                    || self.split_input(low, depth - 1),
                    || self.split_input(high, depth - 1),
                );
                let end = cert::End::InputSplit {
                    input: j,
                    at,
                    low: Box::new(a),
                    high: Box::new(b),
                };
                cert::Node::new(steps, end)
            }
            (keep_low, _) => {
                let (kept, half, mut other) = if keep_low {
                    (low, cert::Half::Low, high)
                } else {
                    (high, cert::Half::High, low)
                };
                let rest = self.split_input(kept, depth - 1);
                let mut all = steps;
                all.push(cert::Step::InputSplitOne {
                    input: j,
                    at,
                    kept: half,
                    other: Box::new(other.node()),
                });
                all.extend(rest.steps);
                cert::Node::new(all, rest.end)
            }
        }
    }

    /// Steps the star until it is pruned, reaches its leaf or splits; the two halves of a split
    /// are explored in parallel.
    fn explore(&self, mut star: Star) -> cert::Node {
        loop {
            if self.should_stop() {
                break;
            }
            match self.step(&mut star) {
                Step::Continue => {}
                Step::Prune => {
                    self.progress.pruned.fetch_add(1, Relaxed);
                    self.progress.open.fetch_sub(1, Relaxed);
                    return star.node();
                }
                Step::Split(other) => {
                    self.progress
                        .max_depth
                        .fetch_max(other.rows.len() as u64, Relaxed);
                    self.progress.open.fetch_add(1, Relaxed);
                    self.progress.branches.fetch_add(1, Relaxed);
                    let other = *other;
                    let steps = std::mem::take(&mut star.parent_journal);
                    let neuron = star.neuron;
                    let (a, b) = rayon::join(|| self.explore(star), || self.explore(other));
                    let end = cert::End::Split {
                        neuron,
                        active: Box::new(a),
                        inactive: Box::new(b),
                    };
                    return cert::Node::new(steps, end);
                }
            }
        }
        self.progress.open.fetch_sub(1, Relaxed);
        cert::Node::new(std::mem::take(&mut star.journal), cert::End::Open)
    }

    /// Advances the star by one decision.
    fn step(&self, star: &mut Star) -> Step {
        let layers = &self.net.layers;
        let last = star.layer + 1 == layers.len();
        let next_neuron = if layers[star.layer].relu {
            star.next_neuron()
        } else {
            None
        };
        match next_neuron {
            Some(j) => {
                star.neuron = j;
                match self.fix_neuron(star) {
                    Some(fixed) => fixed,
                    None => self.split_neuron(star),
                }
            }
            None if last => {
                self.progress.leaves.fetch_add(1, Relaxed);
                self.leaf(star);
                Step::Prune
            }
            None => {
                // Compose with the next layer.
                self.next_layer(star);
                self.note(star, || cert::Step::Next {});
                if self.settings.overapprox && !self.overapprox_keep(star) {
                    return Step::Prune;
                }
                Step::Continue
            }
        }
    }
}
