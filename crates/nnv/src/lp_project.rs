//! Narrow variables projected out of an LP before it is solved: a smaller LP that is a
//! *relaxation* of the original, so every conclusion drawn from it holds for the original.
//!
//! The search's LPs have one variable per network input, and in the paper's specifications
//! most inputs are pinned (absent cars, the ego's lane features, fixed braking parameters):
//! their box is a single point widened by the relative margin `tolerance`. The dense simplex
//! still pivots on them and scans their bound constraints, at a cost in `n`. Here a variable
//! `j` whose box is narrow (`hi_j - lo_j <= NARROW * (1 + |lo_j| + |hi_j|)`) is removed: each
//! row `a·x <= b` becomes `a_free·x_free <= b - min_{x_N in box} a_N·x_N`, and the objective's
//! narrow part becomes the constant `min_{x_N} c_N·x_N`.
//!
//! Why the answers stay valid for the original LP (the projection is the union over the
//! narrow box of the rows' per-row best case, which contains the original's projection):
//! * "infeasible" of the projected LP implies "infeasible" of the original;
//! * the projected minimum is a lower bound of the original minimum;
//! * row multipliers `y >= 0` of the projected LP (its rows are the original's rows, in the
//!   same order) are multipliers of the original rows as well, and the search checks them
//!   rigorously on the original system before it prunes or fixes anything (`certify`);
//! * the returned point puts the narrow variables at their box centres; it may violate a row
//!   by at most `Σ_N |a_j| (hi_j - lo_j) / 2`. Points only steer the search (split choices,
//!   skipped LPs, witness candidates that are re-checked exactly), never prove anything.
//!
//! The loss against the original LP is at most the narrow boxes' widths times the rows'
//! coefficients, i.e. of the order of the `tolerance` relaxation the boxes already carry.

use crate::lp::{Lp, LpOutcome, LpSolver, Row};

/// Relative box width up to which a variable is projected out.
pub const NARROW: f64 = 1e-6;

/// An LP with its narrow variables projected out (see the module comment).
pub struct Projected {
    /// Indices of the kept (free) variables, in order.
    free: Vec<usize>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    rows: Vec<Row>,
    objective: Vec<f64>,
    /// `min_{x_N} c_N·x_N`, added to the projected minimum.
    constant: f64,
    /// Every variable's box centre (the lifted point's narrow coordinates).
    centre: Vec<f64>,
}

/// `min over [lo, hi] of a·x` for one variable.
fn min_term(a: f64, lo: f64, hi: f64) -> f64 {
    if a >= 0.0 {
        a * lo
    } else {
        a * hi
    }
}

impl Projected {
    /// The projection of `lp`, or `None` when no variable is narrow (or every one is: the
    /// solver needs at least one variable). An empty or NaN box is left to the solver.
    pub fn of(lp: &Lp) -> Option<Projected> {
        let n = lp.lo.len();
        let narrow: Vec<bool> = (0..n)
            .map(|j| {
                let (l, h) = (lp.lo[j], lp.hi[j]);
                l <= h && h - l <= NARROW * (1.0 + l.abs() + h.abs())
            })
            .collect();
        let free: Vec<usize> = (0..n).filter(|&j| !narrow[j]).collect();
        if free.len() == n || free.is_empty() {
            return None;
        }
        let centre: Vec<f64> = (0..n)
            .map(|j| lp.lo[j] + (lp.hi[j] - lp.lo[j]) / 2.0)
            .collect();
        let fixed_part = |a: &[f64]| -> f64 {
            (0..n)
                .filter(|&j| narrow[j] && a[j] != 0.0)
                .map(|j| min_term(a[j], lp.lo[j], lp.hi[j]))
                .sum()
        };
        let rows = lp
            .rows
            .iter()
            .map(|r| Row {
                a: free.iter().map(|&j| r.a[j]).collect(),
                b: r.b - fixed_part(&r.a),
            })
            .collect();
        Some(Projected {
            lo: free.iter().map(|&j| lp.lo[j]).collect(),
            hi: free.iter().map(|&j| lp.hi[j]).collect(),
            objective: free.iter().map(|&j| lp.objective[j]).collect(),
            constant: fixed_part(lp.objective),
            free,
            rows,
            centre,
        })
    }

    /// The projected LP.
    pub fn lp(&self) -> Lp<'_> {
        Lp {
            lo: &self.lo,
            hi: &self.hi,
            rows: &self.rows,
            objective: &self.objective,
        }
    }

    /// The projected LP's outcome in the original variables: the point lifted with the narrow
    /// variables at their centres, the minimum plus the narrow part's minimum (a lower bound
    /// of the original minimum). Multipliers need no translation (same rows, same order).
    pub fn lift(&self, out: LpOutcome) -> LpOutcome {
        match out {
            LpOutcome::Optimal { x, value } => {
                let mut full = self.centre.clone();
                for (k, &j) in self.free.iter().enumerate() {
                    full[j] = x[k];
                }
                LpOutcome::Optimal {
                    x: full,
                    value: value + self.constant,
                }
            }
            other => other,
        }
    }
}

/// `solver.minimise_with_duals` on the projection of `lp` when it has narrow variables (else on
/// `lp` itself).
pub fn minimise_projected(solver: &dyn LpSolver, lp: &Lp) -> (LpOutcome, Option<Vec<f64>>) {
    match Projected::of(lp) {
        Some(p) => {
            let (out, y) = solver.minimise_with_duals(&p.lp());
            (p.lift(out), y)
        }
        None => solver.minimise_with_duals(lp),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lp::MicroLp;
    use crate::simplex::DenseSimplex;
    use proptest::prelude::*;

    fn value(out: &LpOutcome) -> Option<f64> {
        match out {
            LpOutcome::Optimal { value, .. } => Some(*value),
            _ => None,
        }
    }

    /// A pinned variable that makes the LP infeasible: the projection must see it.
    #[test]
    fn a_pinned_variable_decides_feasibility() {
        // x0 + x1 <= 1 with x1 pinned at 2 (width 1e-9), x0 in [0, 1]: infeasible.
        let rows = [Row {
            a: vec![1.0, 1.0],
            b: 1.0,
        }];
        let lp = Lp {
            lo: &[0.0, 2.0 - 1e-9],
            hi: &[1.0, 2.0 + 1e-9],
            rows: &rows,
            objective: &[1.0, 0.0],
        };
        let p = Projected::of(&lp).expect("x1 is narrow");
        assert_eq!(p.free, vec![0]);
        let (out, y) = minimise_projected(&DenseSimplex, &lp);
        assert_eq!(out, LpOutcome::Infeasible);
        assert_eq!(y.unwrap(), vec![1.0]);
        // Pinned at 0.5 instead: feasible, minimum 0 at x0 = 0, x1 at its centre.
        let lp = Lp {
            lo: &[0.0, 0.5 - 1e-9],
            hi: &[1.0, 0.5 + 1e-9],
            ..lp
        };
        match minimise_projected(&DenseSimplex, &lp).0 {
            LpOutcome::Optimal { x, value } => {
                assert_eq!(value, 0.0);
                assert_eq!(x, vec![0.0, 0.5]);
            }
            o => panic!("{o:?}"),
        }
    }

    proptest! {
        /// Against the unprojected LP (an independent solver): the projected minimum is a
        /// lower bound within the narrow widths, and "infeasible" is never claimed for a
        /// feasible LP.
        #[test]
        fn projection_is_a_tight_relaxation(
            free in prop::collection::vec((-5.0f64..5.0, 0.1f64..4.0), 1..4),
            pinned in prop::collection::vec(-5.0f64..5.0, 1..4),
            rows in prop::collection::vec((prop::collection::vec(-3.0f64..3.0, 8), -4.0f64..6.0), 1..6),
            obj in prop::collection::vec(-2.0f64..2.0, 8),
        ) {
            let w = 1e-8;
            let mut lo: Vec<f64> = free.iter().map(|&(l, _)| l).collect();
            let mut hi: Vec<f64> = free.iter().map(|&(l, d)| l + d).collect();
            lo.extend(pinned.iter().map(|v| v - w));
            hi.extend(pinned.iter().map(|v| v + w));
            let n = lo.len();
            let rows: Vec<Row> = rows
                .into_iter()
                .map(|(a, b)| Row { a: a[..n].to_vec(), b })
                .collect();
            let lp = Lp { lo: &lo, hi: &hi, rows: &rows, objective: &obj[..n] };
            let full = MicroLp.minimise(&lp);
            let (proj, _) = minimise_projected(&DenseSimplex, &lp);
            match (value(&full), value(&proj)) {
                (Some(f), Some(p)) => {
                    let slack = 1e-6 * (1.0 + f.abs());
                    prop_assert!(p <= f + slack, "projected {p} above the minimum {f}");
                    prop_assert!(p >= f - slack - 1e-3, "projected {p} far below {f}");
                }
                (Some(f), None) => prop_assert!(
                    !matches!(proj, LpOutcome::Infeasible),
                    "feasible LP (min {f}) called infeasible"
                ),
                _ => {}
            }
        }
    }
}
