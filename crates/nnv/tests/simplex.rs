//! The dense dual simplex against the `microlp` library on random LPs: same feasibility verdict,
//! same optimal value, feasible solutions, and multipliers that really certify the answer.

// Index loops over the small coefficient arrays read more clearly here.
#![allow(clippy::needless_range_loop)]

use nnv::lp::{Lp, LpOutcome, LpSolver, MicroLp, Row};
use nnv::simplex::DenseSimplex;
use proptest::prelude::*;

#[derive(Clone, Debug)]
struct RandomLp {
    lo: Vec<f64>,
    hi: Vec<f64>,
    rows: Vec<Row>,
    objective: Vec<f64>,
}

/// Rows through a random point of the box shifted by random slacks (negative slacks can make
/// the LP infeasible), a random objective (sometimes zero, as in the search's feasibility LPs).
fn random_lp() -> impl Strategy<Value = RandomLp> {
    (1usize..9, 0usize..40, any::<bool>()).prop_flat_map(|(n, m, zero_obj)| {
        (
            proptest::collection::vec((-3.0f64..3.0, 0.0f64..2.0), n),
            proptest::collection::vec(0.0f64..1.0, n),
            proptest::collection::vec(
                (proptest::collection::vec(-2.0f64..2.0, n), -0.3f64..1.0),
                m,
            ),
            proptest::collection::vec(-1.0f64..1.0, n),
        )
            .prop_map(move |(boxes, t, rows, obj)| {
                let lo: Vec<f64> = boxes.iter().map(|b| b.0).collect();
                let hi: Vec<f64> = boxes.iter().map(|b| b.0 + b.1).collect();
                let x0: Vec<f64> = (0..n).map(|j| lo[j] + t[j] * (hi[j] - lo[j])).collect();
                let rows = rows
                    .into_iter()
                    .map(|(a, s)| {
                        let b = a.iter().zip(&x0).map(|(p, q)| p * q).sum::<f64>() + s;
                        Row { a, b }
                    })
                    .collect();
                let objective = if zero_obj { vec![0.0; n] } else { obj };
                RandomLp {
                    lo,
                    hi,
                    rows,
                    objective,
                }
            })
    })
}

fn as_lp(p: &RandomLp) -> Lp<'_> {
    Lp {
        lo: &p.lo,
        hi: &p.hi,
        rows: &p.rows,
        objective: &p.objective,
    }
}

/// `min over the box of v · x`.
fn box_min(v: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    v.iter()
        .zip(lo.iter().zip(hi))
        .map(|(a, (l, h))| (a * l).min(a * h))
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(600))]
    #[test]
    fn dense_simplex_agrees_with_microlp(p in random_lp()) {
        let lp = as_lp(&p);
        let (ours, duals) = DenseSimplex.minimise_with_duals(&lp);
        let reference = MicroLp.minimise(&lp);
        let y = duals.expect("the dense simplex returns multipliers");
        prop_assert_eq!(y.len(), p.rows.len());
        prop_assert!(y.iter().all(|v| *v >= 0.0));
        // y^T A and y^T b.
        let n = p.lo.len();
        let mut ya = vec![0.0; n];
        let mut yb = 0.0;
        for (r, yi) in p.rows.iter().zip(&y) {
            for j in 0..n {
                ya[j] += yi * r.a[j];
            }
            yb += yi * r.b;
        }
        match (&ours, &reference) {
            (LpOutcome::Infeasible, LpOutcome::Infeasible) => {
                // Farkas: on the box, y^T A x >= box_min > y^T b, so no x satisfies the rows.
                prop_assert!(box_min(&ya, &p.lo, &p.hi) > yb, "ray does not certify");
                prop_assert!(
                    nnv::certify::certifies_infeasible(&p.lo, &p.hi, &p.rows, &y),
                    "ray fails the exact check"
                );
            }
            (LpOutcome::Optimal { x, value }, LpOutcome::Optimal { value: v2, .. }) => {
                prop_assert!((value - v2).abs() <= 1e-7 * (1.0 + v2.abs()), "{value} vs {v2}");
                for j in 0..n {
                    prop_assert!(x[j] >= p.lo[j] - 1e-9 && x[j] <= p.hi[j] + 1e-9);
                }
                for r in &p.rows {
                    let v: f64 = r.a.iter().zip(x).map(|(a, b)| a * b).sum();
                    prop_assert!(v <= r.b + 1e-8 * (1.0 + r.b.abs()), "row violated");
                }
                // Weak duality: c·x >= box_min(c + y^T A) - y^T b for feasible x; the bound
                // from the multipliers is (nearly) the optimum.
                let cy: Vec<f64> = (0..n).map(|j| p.objective[j] + ya[j]).collect();
                let bound = box_min(&cy, &p.lo, &p.hi) - yb;
                prop_assert!((bound - value).abs() <= 1e-7 * (1.0 + value.abs()), "dual bound {bound} vs {value}");
                // Exactly: c·x - (value - 1e-7 (1 + |value|)) >= 0 on the polytope.
                let below = value - 1e-7 * (1.0 + value.abs());
                prop_assert!(
                    nnv::certify::certifies_lower_bound(&p.lo, &p.hi, &p.rows, &p.objective, &[-below], &y),
                    "dual bound fails the exact check"
                );
                // ... and no bound above the optimum is certified.
                let above = value + 1e-6 * (1.0 + value.abs());
                prop_assert!(
                    !nnv::certify::certifies_lower_bound(&p.lo, &p.hi, &p.rows, &p.objective, &[-above], &y)
                );
            }
            (a, b) => prop_assert!(false, "dense simplex {a:?}, microlp {b:?}"),
        }
    }
}

/// The random LPs exercise both outcomes (so the comparison above is not one-sided).
#[test]
fn random_lps_are_mixed() {
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let strategy = random_lp();
    let (mut feasible, mut infeasible) = (0, 0);
    for _ in 0..400 {
        let p = strategy.new_tree(&mut runner).unwrap().current();
        match DenseSimplex.minimise(&as_lp(&p)) {
            LpOutcome::Optimal { .. } => feasible += 1,
            LpOutcome::Infeasible => infeasible += 1,
            LpOutcome::Failed(e) => panic!("dense simplex failed: {e}"),
        }
    }
    eprintln!("random LPs: {feasible} feasible, {infeasible} infeasible");
    assert!(
        feasible >= 60 && infeasible >= 60,
        "{feasible} / {infeasible}"
    );
}
