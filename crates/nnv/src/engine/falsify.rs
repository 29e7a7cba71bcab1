//! Falsification before the search (first-counterexample mode): simulations at the root's LP
//! point, the centre and random points of the input region, then sign-gradient descent on each
//! live disjunct's violation from the best of them ([`crate::attack`]).
//!
//! Not for: proofs. A failed attack says nothing; the search proper (`worker`) decides.
//!
//! Where floating point enters, and why it is safe: the simulations and the descent are `f64`
//! and only propose candidates; a candidate counts only after the exact check
//! ([`exact_check`]: rational network pass and exact unsafe formula), as every counterexample.

use super::certified::slack;
use super::star::{dot, Star};
use super::Search;
use crate::query::exact_check;

impl Search<'_> {
    /// Random simulations; true if a certain counterexample was found.
    pub(super) fn sample(&self, root: &Star) -> bool {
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
}
