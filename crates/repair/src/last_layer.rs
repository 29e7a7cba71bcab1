//! Method `last-layer-lp`: keep the hidden layers, change only the last one, by a linear
//! program over the unsafe points.
//!
//! With the hidden layers fixed, the penultimate activations `h(x)` of every point are
//! constants and each Q-value is linear in the last layer's weights `(W, b)`. The LP finds
//! the change `(dW, db)` of least total absolute size such that at every point, every unsafe
//! action `a` is `q_margin` below the reference safe action `r` (the best safe one now):
//! `(W_a + dW_a - W_r - dW_r) h(x) + (b_a + db_a - b_r - db_r) <= -q_margin`, each constraint
//! softened by a slack that the objective charges heavily (a point set may be infeasible
//! for fixed features; the slackest points are then left to the next round). Without more, the
//! cheapest change is often a bias shift that makes braking win everywhere; so the LP also
//! asks, more softly, that at states the starting network visits its action stays the argmax
//! (by `KEEP_MARGIN`), wherever that action is safe.
//!
//! Floats: the LP is solved in `f64` by `microlp` (through `good_lp`): it only proposes
//! weights; the verifier decides whether they are safe.

use crate::points::Point;
use good_lp::{microlp, variable, variables, Expression, Solution, SolverModel, Variable};

pub struct LpReport {
    pub constraints: usize,
    /// Constraints whose slack is positive at the optimum.
    pub violated: usize,
    pub change_l1: f64,
}

/// Charge per unit of slack, against 1 per unit of weight change.
const SLACK_COST: f64 = 100.0;
/// Charge per unit of slack of a keep constraint (a visited state's action).
const KEEP_COST: f64 = 1.0;
const KEEP_MARGIN: f64 = 0.05;
/// At most this many constraints, the most violated first (microlp's dense tableau grows with
/// their number).
const MAX_CONSTRAINTS: usize = 2500;

/// Repairs `net`'s last layer in place; `Err` when the LP solver fails. `keep`: states and the
/// action to keep there.
pub fn repair(
    net: &mut nn::Network,
    points: &[Point],
    keep: &[(Vec<f64>, usize)],
    q_margin: f64,
) -> Result<LpReport, String> {
    let k = net.layers.len() - 1;
    let (n_out, n_h) = (net.layers[k].outputs, net.layers[k].inputs);
    let hidden = nn::Network::new(net.layers[..k].to_vec()).map_err(|e| e.to_string())?;
    // (features, unsafe action, reference action, current gap Q_a - Q_r + margin).
    let mut rows: Vec<(Vec<f64>, usize, usize, f64)> = Vec::new();
    for p in points {
        let h = hidden.forward_f64(&p.x);
        let q = net.layers[k].affine_f64(&h);
        let Some(r) = (0..n_out)
            .filter(|a| !p.unsafe_actions[*a])
            .max_by(|a, b| q[*a].total_cmp(&q[*b]).then(b.cmp(a)))
        else {
            continue;
        };
        for a in (0..n_out).filter(|a| p.unsafe_actions[*a]) {
            let gap = q[a] - q[r] + q_margin;
            // Constraints far from binding are left out (they are rechecked next round).
            if gap > -q_margin {
                rows.push((h.clone(), a, r, gap));
            }
        }
    }
    rows.sort_by(|x, y| y.3.total_cmp(&x.3));
    rows.truncate(MAX_CONSTRAINTS);
    // Keep rows: (features, kept action, other action, -(Q_kept - Q_other - KEEP_MARGIN)).
    let mut keeps: Vec<(Vec<f64>, usize, usize, f64)> = Vec::new();
    for (x, a) in keep {
        let h = hidden.forward_f64(x);
        let q = net.layers[k].affine_f64(&h);
        for b in (0..n_out).filter(|b| b != a) {
            keeps.push((h.clone(), *a, b, q[b] - q[*a] + KEEP_MARGIN));
        }
    }
    if rows.is_empty() {
        return Ok(LpReport {
            constraints: 0,
            violated: 0,
            change_l1: 0.0,
        });
    }
    let mut vars = variables!();
    let dw: Vec<Vec<Variable>> = (0..n_out)
        .map(|_| (0..=n_h).map(|_| vars.add(variable())).collect())
        .collect();
    let abs: Vec<Vec<Variable>> = (0..n_out)
        .map(|_| (0..=n_h).map(|_| vars.add(variable().min(0.0))).collect())
        .collect();
    let slack: Vec<Variable> = rows.iter().map(|_| vars.add(variable().min(0.0))).collect();
    let keep_slack: Vec<Variable> = keeps
        .iter()
        .map(|_| vars.add(variable().min(0.0)))
        .collect();
    let objective: Expression = abs.iter().flatten().copied().sum::<Expression>()
        + SLACK_COST * slack.iter().copied().sum::<Expression>()
        + KEEP_COST * keep_slack.iter().copied().sum::<Expression>();
    let mut model = vars.minimise(objective).using(microlp);
    for a in 0..n_out {
        for j in 0..=n_h {
            model = model
                .with((abs[a][j] - dw[a][j]).geq(0.0))
                .with((abs[a][j] + dw[a][j]).geq(0.0));
        }
    }
    // Change of Q_a - Q_r; the bias is the feature index n_h.
    let change = |h: &[f64], a: usize, r: usize| {
        let mut e = Expression::from(dw[a][n_h]) - dw[r][n_h];
        for (j, v) in h.iter().enumerate() {
            if *v != 0.0 {
                e += *v * dw[a][j] - *v * dw[r][j];
            }
        }
        e
    };
    for ((h, a, r, gap), s) in rows.iter().zip(&slack) {
        model = model.with((change(h, *a, *r) - *s).leq(-gap));
    }
    // Q_b - Q_kept + KEEP_MARGIN <= 0 after the change, softly.
    for ((h, a, b, gap), s) in keeps.iter().zip(&keep_slack) {
        model = model.with((change(h, *b, *a) - *s).leq(-gap));
    }
    let sol = model.solve().map_err(|e| e.to_string())?;
    let layer = &net.layers[k];
    let mut w = layer.w.clone();
    let mut b = layer.b.clone();
    let mut change_l1 = 0.0;
    for a in 0..n_out {
        for j in 0..n_h {
            let d = sol.value(dw[a][j]);
            change_l1 += d.abs();
            w[a * n_h + j] = f64::from((w[a * n_h + j] + d) as f32);
        }
        let d = sol.value(dw[a][n_h]);
        change_l1 += d.abs();
        b[a] = f64::from((b[a] + d) as f32);
    }
    let violated = slack.iter().filter(|s| sol.value(**s) > 1e-9).count();
    // The weights are rounded to f32 (the exported network's precision); the verifier sees
    // exactly these values.
    net.layers[k] = nn::Layer::from_f64(n_h, n_out, w, b, false).map_err(|e| e.to_string())?;
    Ok(LpReport {
        constraints: rows.len(),
        violated,
        change_l1,
    })
}
