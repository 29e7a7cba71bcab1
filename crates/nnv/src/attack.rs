//! A cheap falsification pass before the search: projected sign-gradient descent on the
//! violation of an unsafe disjunct, using the network's local linear piece at each point.
//!
//! For a disjunct `a_x·x + a_y·y <= rhs` (all rows), the violation at `x` is
//! `v(x) = max over rows of (a_x·x + a_y·y(x) - rhs)`; `v(x) <= 0` means `x` is a counterexample.
//! `v` is piecewise linear; its gradient on the piece of `x` is `a_x + J(x)^T a_y` for the row
//! attaining the maximum, with `J(x)` the network's Jacobian (the ReLU masks at `x`). Steps move
//! each coordinate by a shrinking fraction of the box width against the gradient's sign and
//! clamp into the box. Candidates are only candidates: every one is re-checked exactly by the
//! caller, so this pass cannot make an answer wrong, only find counterexamples sooner.

use crate::query::GroupDisjunct;
use nn::Network;

/// The violation `v(x)` of a disjunct and its gradient on `x`'s linear piece.
pub fn violation_and_gradient(net: &Network, d: &GroupDisjunct, x: &[f64]) -> (f64, Vec<f64>) {
    // Forward pass keeping the pre-activations (for the ReLU masks).
    let mut pre: Vec<Vec<f64>> = Vec::with_capacity(net.layers.len());
    let mut v = x.to_vec();
    for layer in &net.layers {
        let z = layer.affine_f64(&v);
        v = if layer.relu {
            z.iter().map(|&t| t.max(0.0)).collect()
        } else {
            z.clone()
        };
        pre.push(z);
    }
    let y = v;
    let (mut worst, mut arg) = (f64::NEG_INFINITY, 0);
    for (k, r) in d.rows.iter().enumerate() {
        let val = dot(&r.a_x, x) + dot(&r.a_y, &y) - r.rhs;
        if val > worst {
            worst = val;
            arg = k;
        }
    }
    let Some(row) = d.rows.get(arg) else {
        // No output rows: every point of the input region violates the property.
        return (f64::NEG_INFINITY, vec![0.0; x.len()]);
    };
    // Back-propagate a_y through the layers with the masks at x.
    let mut delta = row.a_y.clone();
    for (layer, z) in net.layers.iter().zip(&pre).rev() {
        if layer.relu {
            for (dv, &zv) in delta.iter_mut().zip(z) {
                if zv <= 0.0 {
                    *dv = 0.0;
                }
            }
        }
        let mut back = vec![0.0; layer.inputs];
        for (o, &dv) in delta.iter().enumerate() {
            if dv == 0.0 {
                continue;
            }
            for (b, &w) in back.iter_mut().zip(layer.row(o)) {
                *b += dv * w;
            }
        }
        delta = back;
    }
    let grad = delta.iter().zip(&row.a_x).map(|(p, q)| p + q).collect();
    (worst, grad)
}

/// Descends from `start` for `steps` steps inside `[lo, hi]`; calls `check` on every point
/// whose float violation is `<= 0` and stops when it returns true. Returns whether it did.
pub fn descend(
    net: &Network,
    d: &GroupDisjunct,
    lo: &[f64],
    hi: &[f64],
    start: &[f64],
    steps: usize,
    check: &mut dyn FnMut(&[f64]) -> bool,
) -> bool {
    let mut x = start.to_vec();
    for t in 0..steps {
        let (v, g) = violation_and_gradient(net, d, &x);
        if v <= 0.0 && check(&x) {
            return true;
        }
        let eta = 0.15 * (1.0 - t as f64 / steps as f64) + 0.005;
        for j in 0..x.len() {
            let w = hi[j] - lo[j];
            if g[j] > 0.0 {
                x[j] -= eta * w;
            } else if g[j] < 0.0 {
                x[j] += eta * w;
            }
            x[j] = x[j].clamp(lo[j], hi[j]);
        }
    }
    let (v, _) = violation_and_gradient(net, d, &x);
    v <= 0.0 && check(&x)
}

/// The float violation only (for ranking start points).
pub fn violation(net: &Network, d: &GroupDisjunct, x: &[f64]) -> f64 {
    let y = net.forward_f64(x);
    d.rows
        .iter()
        .map(|r| dot(&r.a_x, x) + dot(&r.a_y, &y) - r.rhs)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn dot(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(p, q)| p * q).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::F64Row;
    use nn::Layer;

    /// The gradient matches finite differences on a piece (away from kinks).
    #[test]
    fn gradient_matches_finite_differences() {
        let l0 = Layer::from_f64(
            2,
            3,
            vec![1.0, -0.5, 0.25, 1.0, -1.0, 0.75],
            vec![0.1, -0.2, 0.3],
            true,
        )
        .unwrap();
        let l1 = Layer::from_f64(
            3,
            2,
            vec![0.5, -1.0, 2.0, 1.0, 0.25, -0.5],
            vec![0.0, 0.1],
            false,
        )
        .unwrap();
        let net = Network::new(vec![l0, l1]).unwrap();
        let d = GroupDisjunct {
            index: 0,
            atoms: Vec::new(),
            rows: vec![
                F64Row {
                    a_x: vec![0.1, 0.0],
                    a_y: vec![1.0, -1.0],
                    rhs: 0.0,
                    coeff_err: 0.0,
                },
                F64Row {
                    a_x: vec![0.0, 0.0],
                    a_y: vec![-1.0, 0.0],
                    rhs: -5.0,
                    coeff_err: 0.0,
                },
            ],
        };
        let x = [0.3, 0.7];
        let (v, g) = violation_and_gradient(&net, &d, &x);
        assert!((v - violation(&net, &d, &x)).abs() < 1e-12);
        for j in 0..2 {
            let mut xp = x;
            xp[j] += 1e-6;
            let fd = (violation(&net, &d, &xp) - v) / 1e-6;
            assert!((fd - g[j]).abs() < 1e-5, "{j}: {fd} vs {}", g[j]);
        }
    }
}
