//! The search's LPs: each runs over the star's box and rows relaxed by the margin `tolerance`,
//! is counted per purpose ([`LpKind`]) and timed in [`super::Progress`], and its answer prunes a
//! branch or fixes a bound only after its row multipliers are checked exactly
//! ([`crate::certify`]).
//!
//! Not for: deciding what to ask (the callers in `fix`, `split`, `overapprox`, `leaf` and
//! `worker` do), nor the exact arithmetic of the checks (in [`crate::certify`]).
//!
//! Where floating point enters, and why it is safe:
//! * LPs are `f64`. An LP that says "infeasible" prunes, and an LP optimum that says a neuron
//!   is stable fixes it, only after its row multipliers are checked exactly (dyadic rationals,
//!   `certify`): a Farkas ray for emptiness, a dual bound `c·x + offset >= 0` (with `err`) for
//!   the phase. Any `y >= 0` is a valid multiplier vector, so only the conclusion is checked; a
//!   failed check is counted (`Progress::certificate_failures`) and the branch is split or kept.
//!   This covers the root, the neuron-fixing LPs, the leaf LPs and the over-approximation LP.
//! * With `certify=false` the LP answers are trusted after relaxing every row by the relative
//!   margin `tolerance` (float-guarded, as before).

use super::{LpKind, Search};
use crate::certify;
use crate::lp::{Lp, LpOutcome, LpSolver, Row};
use std::sync::atomic::Ordering::Relaxed;
use std::time::Instant;

/// How far the relative margin `tol` relaxes the row `a·x <= b`: `tol (1 + |b| + Σ|a|)`.
pub(super) fn slack(tol: f64, a: &[f64], b: f64) -> f64 {
    tol * (1.0 + b.abs() + a.iter().map(|v| v.abs()).sum::<f64>())
}

impl Search<'_> {
    /// Relaxed copy of the star's constraints (for pruning LPs).
    pub(super) fn relaxed(&self, rows: &[Row]) -> Vec<Row> {
        let tol = self.settings.tolerance;
        rows.iter()
            .map(|r| Row {
                a: r.a.clone(),
                b: r.b + slack(tol, &r.a, r.b),
            })
            .collect()
    }

    /// The star's box widened by the relative margin `tolerance` (for pruning LPs).
    pub(super) fn relaxed_box(&self, lo: &[f64], hi: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let tol = self.settings.tolerance;
        (
            lo.iter().map(|v| v - tol * (1.0 + v.abs())).collect(),
            hi.iter().map(|v| v + tol * (1.0 + v.abs())).collect(),
        )
    }

    pub(super) fn solve(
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
    pub(super) fn solve_duals(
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
        let lp = Lp {
            lo,
            hi,
            rows,
            objective,
        };
        let r = if self.settings.lp_project_narrow {
            crate::lp_project::minimise_projected(self.lp, &lp)
        } else {
            self.lp.minimise_with_duals(&lp)
        };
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
    /// it exactly; a failed proof is counted and the branch is kept. Returns the multipliers
    /// that proved it (empty with certification off), for the proof certificate.
    pub(super) fn infeasible_proof(
        &self,
        lo: &[f64],
        hi: &[f64],
        rows: &[Row],
        y: &Option<Vec<f64>>,
    ) -> Option<Vec<f64>> {
        let zero = vec![0.0; lo.len()];
        self.checked(lo, hi, rows, &zero, y, |y| {
            certify::certifies_infeasible(lo, hi, rows, y)
        })
    }

    /// May an LP's optimum fix a neuron? Yes if certification is off or the multipliers prove
    /// `objective · x + Σ offset >= 0` on the LP's polytope exactly; failures are counted.
    /// Returns the multipliers that proved it (empty with certification off), for the proof
    /// certificate.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn bound_proof(
        &self,
        lo: &[f64],
        hi: &[f64],
        rows: &[Row],
        objective: &[f64],
        offset: &[f64],
        y: &Option<Vec<f64>>,
    ) -> Option<Vec<f64>> {
        self.checked(lo, hi, rows, objective, y, |y| {
            certify::certifies_lower_bound(lo, hi, rows, objective, offset, y)
        })
    }

    /// The multipliers of the LP ([`Search::multipliers`]) if they pass the exact `check`;
    /// `Some(empty)` with certification off; a failure is counted.
    #[allow(clippy::too_many_arguments)]
    fn checked(
        &self,
        lo: &[f64],
        hi: &[f64],
        rows: &[Row],
        objective: &[f64],
        y: &Option<Vec<f64>>,
        check: impl Fn(&[f64]) -> bool,
    ) -> Option<Vec<f64>> {
        if !self.settings.certify {
            return Some(Vec::new());
        }
        let proof = self
            .multipliers(lo, hi, rows, objective, y)
            .filter(|y| check(y));
        self.counted(proof.is_some());
        proof
    }

    /// The outcome `ok` of a certificate check, a failure counted
    /// (`Progress::certificate_failures`; the caller keeps the branch).
    pub(super) fn counted(&self, ok: bool) -> bool {
        if !ok {
            self.progress.certificate_failures.fetch_add(1, Relaxed);
        }
        ok
    }
}
