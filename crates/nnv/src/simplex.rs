//! A dense dual simplex for the search's small LPs (few variables, tens of rows).
//!
//! The LPs of the star-set search have as many variables as the network has inputs (4 to 8 in
//! the benchmarks) and one row per ReLU split, with every variable boxed. General LP libraries
//! spend most of their time building the problem; this solver works directly on the inequality
//! form `minimise c·x s.t. g_i·x <= h_i` where the constraints `i` are the rows followed by the
//! `2n` box bounds (`x_j <= hi_j`, then `-x_j <= -lo_j`).
//!
//! A basis is a set of `n` constraints held tight; its vertex is `x = G_B^{-1} h_B` and its dual
//! is `y_B = -G_B^{-T} c`. The box vertex that minimises `c` over the box is dual feasible
//! (`y_B >= 0`) for every objective, so the dual simplex starts there with no phase 1: it brings
//! in the most violated constraint, keeps the dual feasible by the ratio test, and stops when the
//! vertex is feasible (optimal) or when no basis constraint can leave (the entering constraint
//! and the basis then give a Farkas certificate of infeasibility). Each pivot costs `O(n (m + n))`
//! with an explicit `n x n` inverse updated by the row-replacement formula and rebuilt by
//! Gaussian elimination every few pivots.
//!
//! Results are floating point like any LP library's; the solver also returns the multipliers
//! of the rows ([`LpSolver::minimise_with_duals`]) so the search can check a certificate
//! rigorously before pruning (see `certify`).

// Index loops over the small dense arrays read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use crate::lp::{Lp, LpOutcome, LpSolver};

/// The dense dual simplex (see the module comment).
#[derive(Clone, Copy, Debug, Default)]
pub struct DenseSimplex;

impl LpSolver for DenseSimplex {
    fn name(&self) -> &'static str {
        "dense-simplex"
    }

    fn minimise(&self, lp: &Lp) -> LpOutcome {
        solve(lp).0
    }

    fn minimise_with_duals(&self, lp: &Lp) -> (LpOutcome, Option<Vec<f64>>) {
        solve(lp)
    }
}

/// Pivots between rebuilding the inverse from scratch.
const REFACTOR_EVERY: usize = 24;
/// Smallest `|d_k|` accepted as a pivot.
const PIVOT_TOL: f64 = 1e-9;
/// Relative primal feasibility tolerance.
const FEAS_TOL: f64 = 1e-10;
/// Consecutive degenerate pivots after which Bland's rule takes over (prevents cycling).
const DEGENERATE_LIMIT: usize = 40;

struct Problem<'a> {
    lp: &'a Lp<'a>,
    n: usize,
    m: usize,
}

impl Problem<'_> {
    /// `g_i · x`.
    fn lhs(&self, i: usize, x: &[f64]) -> f64 {
        if i < self.m {
            dot(&self.lp.rows[i].a, x)
        } else if i < self.m + self.n {
            x[i - self.m]
        } else {
            -x[i - self.m - self.n]
        }
    }

    fn rhs(&self, i: usize) -> f64 {
        if i < self.m {
            self.lp.rows[i].b
        } else if i < self.m + self.n {
            self.lp.hi[i - self.m]
        } else {
            -self.lp.lo[i - self.m - self.n]
        }
    }

    /// Scale of constraint `i` at `x` (for the relative feasibility test).
    fn scale(&self, i: usize, x: &[f64]) -> f64 {
        let s = if i < self.m {
            self.lp.rows[i]
                .a
                .iter()
                .zip(x)
                .map(|(a, v)| (a * v).abs())
                .sum::<f64>()
        } else {
            x[(i - self.m) % self.n].abs()
        };
        1.0 + s + self.rhs(i).abs()
    }

    /// `d = binv^T g_i`, i.e. `d_k = sum_j binv[j][k] g_i[j]` (`binv` row-major `n x n`).
    fn coords(&self, i: usize, binv: &[f64], d: &mut [f64]) {
        let n = self.n;
        if i < self.m {
            let g = &self.lp.rows[i].a;
            d.iter_mut().for_each(|v| *v = 0.0);
            for j in 0..n {
                let gj = g[j];
                if gj != 0.0 {
                    let row = &binv[j * n..(j + 1) * n];
                    for k in 0..n {
                        d[k] += row[k] * gj;
                    }
                }
            }
        } else {
            let j = (i - self.m) % n;
            let s = if i < self.m + n { 1.0 } else { -1.0 };
            for k in 0..n {
                d[k] = s * binv[j * n + k];
            }
        }
    }

    /// Constraint `i` as a dense vector.
    fn dense(&self, i: usize) -> Vec<f64> {
        if i < self.m {
            return self.lp.rows[i].a.clone();
        }
        let mut g = vec![0.0; self.n];
        let j = (i - self.m) % self.n;
        g[j] = if i < self.m + self.n { 1.0 } else { -1.0 };
        g
    }
}

fn dot(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(p, q)| p * q).sum()
}

/// Inverse of the basis matrix (rows `g_{B_k}`) by Gauss-Jordan with partial pivoting, stored
/// so that column `k` of the result pairs with basis position `k`. `None` if singular.
fn invert(p: &Problem, basis: &[usize]) -> Option<Vec<f64>> {
    let n = p.n;
    // a = G_B (row k = g_{B_k}); solve a * binv = I.
    let mut a: Vec<f64> = Vec::with_capacity(n * n);
    for &i in basis {
        a.extend(p.dense(i));
    }
    let mut inv = vec![0.0; n * n];
    for k in 0..n {
        inv[k * n + k] = 1.0;
    }
    // Row-reduce [a | inv]: afterwards inv = a^{-1} (rows of a^{-1} indexed like columns of a).
    for col in 0..n {
        let piv =
            (col..n).max_by(|&r, &s| a[r * n + col].abs().total_cmp(&a[s * n + col].abs()))?;
        if a[piv * n + col].abs() < 1e-12 {
            return None;
        }
        if piv != col {
            for t in 0..n {
                a.swap(piv * n + t, col * n + t);
                inv.swap(piv * n + t, col * n + t);
            }
        }
        let d = a[col * n + col];
        for t in 0..n {
            a[col * n + t] /= d;
            inv[col * n + t] /= d;
        }
        for r in 0..n {
            if r != col {
                let f = a[r * n + col];
                if f != 0.0 {
                    for t in 0..n {
                        a[r * n + t] -= f * a[col * n + t];
                        inv[r * n + t] -= f * inv[col * n + t];
                    }
                }
            }
        }
    }
    // inv = G_B^{-1}: inv[j][k] is entry (j, k), x = inv * h_B.
    Some(inv)
}

/// Solves the LP; returns the outcome and the row multipliers (`y >= 0` with
/// `c + sum_i y_i g_i + (box multipliers) = 0` at an optimum; a Farkas ray over the rows and
/// box if infeasible).
fn solve(lp: &Lp) -> (LpOutcome, Option<Vec<f64>>) {
    let n = lp.lo.len();
    let m = lp.rows.len();
    if (0..n).any(|j| lp.lo[j] > lp.hi[j] || lp.lo[j].is_nan() || lp.hi[j].is_nan()) {
        // An empty box: the certificate is the pair of crossing bounds (no row multipliers).
        return (LpOutcome::Infeasible, Some(vec![0.0; m]));
    }
    let p = Problem { lp, n, m };
    let c = lp.objective;
    // Start: the box vertex minimising c (dual feasible).
    let mut basis: Vec<usize> = (0..n)
        .map(|j| if c[j] < 0.0 { m + j } else { m + n + j })
        .collect();
    let mut in_basis = vec![false; m + 2 * n];
    for &i in &basis {
        in_basis[i] = true;
    }
    let mut binv = match invert(&p, &basis) {
        Some(b) => b,
        None => return (LpOutcome::Failed("singular start".into()), None),
    };
    let mut y = vec![0.0; n];
    let mut x = vec![0.0; n];
    let mut d = vec![0.0; n];
    let mut since_refactor = 0;
    let mut degenerate = 0;
    let max_iter = 50 * (m + 2 * n) + 200;
    for _ in 0..max_iter {
        // x = G_B^{-1} h_B, y_B = -G_B^{-T} c.
        for j in 0..n {
            x[j] = (0..n).map(|k| binv[j * n + k] * p.rhs(basis[k])).sum();
        }
        for k in 0..n {
            y[k] = -(0..n).map(|j| binv[j * n + k] * c[j]).sum::<f64>();
        }
        // Entering: the most violated constraint (relative), or the first one under Bland.
        let bland = degenerate >= DEGENERATE_LIMIT;
        let mut enter = None;
        let mut worst = 0.0;
        for i in 0..m + 2 * n {
            if in_basis[i] {
                continue;
            }
            let v = p.lhs(i, &x) - p.rhs(i);
            // `scale >= 1 + |rhs|`, so a constraint within that bound is satisfied whatever
            // its scale: the (second) pass over the row is spent only on candidates. The
            // outcome is the one of the full test.
            if v <= FEAS_TOL * (1.0 + p.rhs(i).abs()) {
                continue;
            }
            let s = p.scale(i, &x);
            if v > FEAS_TOL * s {
                let rel = v / s;
                if bland {
                    enter = Some(i);
                    break;
                }
                if rel > worst {
                    worst = rel;
                    enter = Some(i);
                }
            }
        }
        let Some(r) = enter else {
            let value = dot(c, &x);
            if !value.is_finite() || x.iter().any(|v| !v.is_finite()) {
                return (LpOutcome::Failed("non-finite solution".into()), None);
            }
            let mut duals = vec![0.0; m];
            for k in 0..n {
                if basis[k] < m {
                    duals[basis[k]] = y[k].max(0.0);
                }
            }
            return (LpOutcome::Optimal { x, value }, Some(duals));
        };
        p.coords(r, &binv, &mut d);
        // Ratio test: keep y_B - t d >= 0.
        let mut leave: Option<usize> = None;
        let mut best_t = f64::INFINITY;
        for k in 0..n {
            if d[k] > PIVOT_TOL {
                let t = y[k].max(0.0) / d[k];
                let better = match leave {
                    None => true,
                    Some(l) if bland => {
                        t < best_t - 1e-12 || (t <= best_t + 1e-12 && basis[k] < basis[l])
                    }
                    Some(l) => t < best_t - 1e-12 || (t <= best_t + 1e-12 && d[k] > d[l]),
                };
                if better {
                    best_t = t.min(best_t);
                    leave = Some(k);
                }
            }
        }
        let Some(k) = leave else {
            // Farkas: g_r = sum_k d_k g_{B_k} with every d_k <= 0 (up to PIVOT_TOL), so
            // g_r - sum d_k g_{B_k} = 0 with multipliers 1 and -d_k >= 0, while
            // h_r - sum d_k h_{B_k} = h_r - g_r·x < 0.
            let mut ray = vec![0.0; m];
            if r < m {
                ray[r] = 1.0;
            }
            for kk in 0..n {
                if basis[kk] < m {
                    ray[basis[kk]] = (-d[kk]).max(0.0);
                }
            }
            return (LpOutcome::Infeasible, Some(ray));
        };
        degenerate = if best_t <= 1e-14 { degenerate + 1 } else { 0 };
        // Pivot: constraint r replaces basis[k].
        in_basis[basis[k]] = false;
        in_basis[r] = true;
        basis[k] = r;
        since_refactor += 1;
        if since_refactor >= REFACTOR_EVERY {
            match invert(&p, &basis) {
                Some(b) => binv = b,
                None => return (LpOutcome::Failed("singular basis".into()), None),
            }
            since_refactor = 0;
        } else {
            // binv' = binv - b_k (d - e_k)^T / d_k, b_k = column k of binv.
            let dk = d[k];
            for j in 0..n {
                let bjk = binv[j * n + k];
                if bjk == 0.0 {
                    continue;
                }
                let f = bjk / dk;
                for l in 0..n {
                    if l == k {
                        binv[j * n + l] = f;
                    } else {
                        binv[j * n + l] -= f * d[l];
                    }
                }
            }
        }
    }
    (LpOutcome::Failed("iteration limit".into()), None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lp::{MicroLp, Row};

    #[test]
    fn simple_lps() {
        // min -x - y s.t. x + y <= 1, box [0, 2]^2: value -1.
        let rows = [Row {
            a: vec![1.0, 1.0],
            b: 1.0,
        }];
        let lp = Lp {
            lo: &[0.0, 0.0],
            hi: &[2.0, 2.0],
            rows: &rows,
            objective: &[-1.0, -1.0],
        };
        let (out, duals) = solve(&lp);
        match out {
            LpOutcome::Optimal { value, .. } => assert!((value + 1.0).abs() < 1e-12),
            o => panic!("{o:?}"),
        }
        assert!((duals.unwrap()[0] - 1.0).abs() < 1e-12);
        // Infeasible: x + y <= -1 on the non-negative box.
        let rows = [Row {
            a: vec![1.0, 1.0],
            b: -1.0,
        }];
        let lp = Lp { rows: &rows, ..lp };
        let (out, ray) = solve(&lp);
        assert_eq!(out, LpOutcome::Infeasible);
        assert_eq!(ray.unwrap(), vec![1.0]);
        assert_eq!(MicroLp.minimise(&lp), LpOutcome::Infeasible);
    }
}
