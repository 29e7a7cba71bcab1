//! Leaves: stars with every neuron decided, on which the network is affine. Per live
//! disjunct one LP says whether the leaf meets the unsafe set; a witness (the LP's point, else a
//! maximally interior point) is checked exactly; the region is reported as certain or
//! uncertain, with its polytope (the leaf's own, or with input splitting the whole activation
//! region of its pattern).
//!
//! Not for: reaching the leaf (`worker`), nor the falsification before the search (`falsify`).
//!
//! Where floating point enters, and why it is safe:
//! * Every counterexample is re-checked exactly: the witness is converted to rationals, run
//!   through the exact rational network and the exact unsafe formula. Only a witness that passes
//!   is `certain` (and only certain witnesses give `sat`); a feasible leaf whose witnesses fail
//!   is reported `uncertain` and makes an otherwise clean search answer `unknown`.
//! * The leaf LP's output rows are relaxed by the rounding of the star's output map and its
//!   `err` (`output_rows`), and its "infeasible" is certified (see `certified`); a reported
//!   polytope contains the exact region (`pattern_polytope`, `drop_rows_implied_by_box`).

use super::certified::slack;
use super::star::{box_abs_max, dot_abs, safe_up, Star};
use super::{LpKind, Mode, Search};
use crate::cert;
use crate::lp::{LpOutcome, Row};
use crate::query::{exact_check, ExactPoint, GroupDisjunct};
use crate::region::{Region, RegionStatus};
use std::sync::atomic::Ordering::Relaxed;

/// Removes the rows after the first `keep` (the box rows) that hold on the whole box
/// `[lo, hi]`: the polytope's intersection with the box is unchanged, and a wide network's
/// pattern polytope is mostly such rows (neurons stable on the box). A row is dropped only when
/// an upper bound of its maximum over the box, with the float sum's rounding error bounded,
/// is at most its right-hand side.
fn drop_rows_implied_by_box(
    a: &mut Vec<Vec<f64>>,
    b: &mut Vec<f64>,
    keep: usize,
    lo: &[f64],
    hi: &[f64],
) {
    let mut k = 0;
    let implied = |row: &[f64], rhs: f64| {
        let (mut s, mut mag) = (0.0f64, 0.0f64);
        for j in 0..row.len() {
            let t = (row[j] * lo[j]).max(row[j] * hi[j]);
            s += t;
            mag += t.abs();
        }
        // Each product and partial sum errs by at most half an ulp of the running magnitude
        // (bounded by twice that here), plus half the smallest subnormal per product should it
        // underflow.
        let n = row.len() as f64;
        let err = (n + 2.0) * f64::EPSILON * mag + (n + 1.0) * f64::from_bits(1);
        s.is_finite() && err.is_finite() && s + err <= rhs
    };
    let rows = std::mem::take(a);
    let rhs = std::mem::take(b);
    for (row, r) in rows.into_iter().zip(rhs) {
        if k < keep || !implied(&row, r) {
            a.push(row);
            b.push(r);
        }
        k += 1;
    }
}

impl Search<'_> {
    /// Output constraints of a disjunct as rows over `x` on the star's output map.
    fn output_rows(&self, star: &Star, d: &GroupDisjunct, relax: bool) -> Vec<Row> {
        let n = self.n_in();
        let tol = self.settings.tolerance;
        let xmax = box_abs_max(&star.lo, &star.hi);
        let gamma = (self.net.output_dim() as f64 + n as f64 + 4.0) * f64::EPSILON;
        d.rows
            .iter()
            .map(|r| {
                let mut a = r.a_x.clone();
                let mut b = r.rhs;
                // Rigorous bound of the rounding in `a`, `b` over the box plus the map errors.
                let mut mag = dot_abs(&r.a_x, &xmax) + r.rhs.abs();
                let mut map_err = 0.0;
                for (j, &ay) in r.a_y.iter().enumerate() {
                    if ay == 0.0 {
                        continue;
                    }
                    let mj = &star.m[j * n..(j + 1) * n];
                    for t in 0..n {
                        a[t] += ay * mj[t];
                    }
                    b -= ay * star.c[j];
                    mag += ay.abs() * (dot_abs(mj, &xmax) + star.c[j].abs());
                    map_err += ay.abs() * star.err[j];
                }
                if relax {
                    b += slack(tol, &a, b) + r.coeff_err + safe_up(map_err + gamma * mag);
                }
                Row { a, b }
            })
            .collect()
    }

    /// The whole activation region of `pattern` in the group's input region, as `A x <= b`:
    /// the box, the group's rows, and one phase row per ReLU neuron (`-(m_j x) <= c_j + err_j`
    /// for an active one, `m_j x <= -c_j + err_j` for an inactive one, rounded up; `err`
    /// bounds the float maps over the group's box as in the search), so it contains the exact
    /// region. With input splitting, the leaves of one pattern in different boxes all report
    /// this same polytope, which covers every piece (merging leaves by pattern loses nothing).
    fn pattern_polytope(&self, pattern: &[Vec<i8>]) -> (Vec<Vec<f64>>, Vec<f64>) {
        let n = self.n_in();
        let g = self.group;
        let mut root = self.root();
        root.rows.clear();
        let (mut a, mut b) = root.polytope(n);
        for r in &g.rows {
            a.push(r.a.clone());
            b.push(r.b);
        }
        let l0 = &self.net.layers[0];
        let (mut m, mut c, mut err) = (l0.w.clone(), l0.b.clone(), self.first_layer_error());
        for (t, layer) in self.net.layers.iter().enumerate() {
            if layer.relu {
                for j in 0..layer.outputs {
                    let row = &m[j * n..(j + 1) * n];
                    if pattern[t][j] == 1 {
                        a.push(row.iter().map(|v| -v).collect());
                        b.push((c[j] + err[j]).next_up());
                    } else {
                        a.push(row.to_vec());
                        b.push((-c[j] + err[j]).next_up());
                        m[j * n..(j + 1) * n].iter_mut().for_each(|v| *v = 0.0);
                        c[j] = 0.0;
                        err[j] = 0.0;
                    }
                }
            }
            if t + 1 == self.net.layers.len() {
                break;
            }
            let e = self.compose_error_parts(t + 1, &m, &c, &err, &g.lo, &g.hi);
            let (m2, c2) = self.compose(t + 1, &m, &c);
            (m, c, err) = (m2, c2, e);
        }
        drop_rows_implied_by_box(&mut a, &mut b, 2 * n, &g.lo, &g.hi);
        (a, b)
    }

    /// A leaf: the network is affine on the star; check every live disjunct.
    pub(super) fn leaf(&self, star: &mut Star) {
        let (mut refuted, mut open) = (Vec::new(), Vec::new());
        let complete = self.leaf_disjuncts(star, &mut refuted, &mut open);
        // All regions: a leaf whose every live disjunct was refuted or reported is closed, its
        // reported regions listed as open (the claim is then "no counterexample outside them").
        let listed = refuted.len() + open.len() == star.live.len();
        let regions = self.mode == Mode::AllRegions && listed && !self.should_stop();
        self.note_end(star, || match (complete, regions) {
            (true, _) => cert::End::Leaf(refuted),
            (false, true) => cert::End::Regions { refuted, open },
            (false, false) => cert::End::Open,
        });
    }

    /// The leaf's disjuncts one by one: refuted by a certified LP (the multipliers go to
    /// `refuted`, for the certificate) or reported as a region. True if every one was refuted.
    fn leaf_disjuncts(
        &self,
        star: &Star,
        refuted: &mut Vec<(usize, cert::Sparse)>,
        open: &mut Vec<usize>,
    ) -> bool {
        let n = self.n_in();
        let mut complete = true;
        for &di in &star.live {
            if self.should_stop() {
                return false;
            }
            let d = &self.group.disjuncts[di];
            let (rlo, rhi) = self.relaxed_box(&star.lo, &star.hi);
            let mut rows = self.relaxed(&star.rows);
            rows.extend(self.output_rows(star, d, true));
            let (out, y) = self.solve_duals(LpKind::Leaf, &rlo, &rhi, &rows, &vec![0.0; n]);
            let x = match out {
                LpOutcome::Infeasible => match self.infeasible_proof(&rlo, &rhi, &rows, &y) {
                    Some(y) => {
                        refuted.push((di, cert::sparse(&y)));
                        continue;
                    }
                    None => None,
                },
                LpOutcome::Optimal { x, .. } => Some(x),
                _ => None,
            };
            let (status, (xr, yr)) = self.leaf_witness(star, d, x.as_deref());
            // A disjunct the float LP keeps without an exact witness may still be exactly empty
            // (nearly tied outputs): an exact Farkas vector refutes it (and goes to the
            // certificate). Not in all-regions mode, whose uncertain regions are decided later
            // (the polynomial pipeline), unless recording.
            let exact_try = self.settings.exact_leaves
                && (self.record || self.mode == Mode::FirstCounterexample);
            if exact_try && self.settings.certify && status == RegionStatus::Uncertain {
                if let Some(y) = self.exact_leaf_proof(star, d) {
                    refuted.push((di, y));
                    continue;
                }
            }
            complete = false;
            open.push(di);
            match status {
                RegionStatus::Certain => {
                    self.progress.regions_certain.fetch_add(1, Relaxed);
                }
                RegionStatus::Uncertain => {
                    self.progress.regions_uncertain.fetch_add(1, Relaxed);
                }
            }
            let polytope = if self.mode == Mode::AllRegions && self.all_regions_split_depth() > 0 {
                self.pattern_polytope(&star.pattern)
            } else {
                star.polytope(n)
            };
            let region = Region::new(
                polytope,
                &star.m,
                &star.c,
                n,
                star.pattern.clone(),
                &xr,
                &yr,
                d.index,
                status,
            );
            (self.on_region)(region);
            if status == RegionStatus::Certain {
                self.record_found(xr, yr);
                if self.mode == Mode::FirstCounterexample {
                    return false;
                }
            }
        }
        complete
    }

    /// The witness of the leaf's region for disjunct `d`: the leaf LP's point `x` or, failing
    /// it (with `interior_witness`), a maximally interior point, whichever passes the exact check
    /// (`Certain`); else `Uncertain` with the last point that failed, or the box centre.
    fn leaf_witness(
        &self,
        star: &Star,
        d: &GroupDisjunct,
        x: Option<&[f64]>,
    ) -> (RegionStatus, ExactPoint) {
        let n = self.n_in();
        // The last exactly evaluated point that failed (reported when none passes, without
        // a second exact pass).
        let mut certain = None;
        let mut last_failed = None;
        if let Some(x) = x {
            match exact_check(self.net, self.group, d, x) {
                Ok(p) => certain = Some(p),
                Err(p) => last_failed = Some(p),
            }
        }
        if certain.is_none() && self.settings.interior_witness {
            if let Some(xi) = self.interior_point(star, d) {
                match exact_check(self.net, self.group, d, &xi) {
                    Ok(p) => certain = Some(p),
                    Err(p) => last_failed = Some(p),
                }
            }
        }
        let status = if certain.is_some() {
            RegionStatus::Certain
        } else {
            RegionStatus::Uncertain
        };
        let witness = match certain.or(last_failed) {
            Some(pair) => pair,
            None => {
                let x: Vec<f64> = (0..n).map(|j| 0.5 * (star.lo[j] + star.hi[j])).collect();
                match exact_check(self.net, self.group, d, &x) {
                    Ok(p) | Err(p) => p,
                }
            }
        };
        (status, witness)
    }

    /// A point of the star's unsafe part as far from its boundary rows as possible (the box is
    /// handled by clamping, so flat input dimensions do not force the margin to 0).
    fn interior_point(&self, star: &Star, d: &GroupDisjunct) -> Option<Vec<f64>> {
        let n = self.n_in();
        let g = self.group;
        let mut rows: Vec<Row> = star.rows.clone();
        rows.extend(self.output_rows(star, d, false));
        let mut lo: Vec<f64> = (0..n).map(|j| g.inner_lo[j].max(star.lo[j])).collect();
        let mut hi: Vec<f64> = (0..n).map(|j| g.inner_hi[j].min(star.hi[j])).collect();
        for j in 0..n {
            if lo[j] > hi[j] {
                lo[j] = star.lo[j];
                hi[j] = star.hi[j];
            }
        }
        lo.push(0.0);
        hi.push(1e3);
        let lp_rows: Vec<Row> = rows
            .iter()
            .map(|r| {
                let norm = r.a.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
                let mut a = r.a.clone();
                a.push(norm);
                Row { a, b: r.b }
            })
            .collect();
        let mut obj = vec![0.0; n];
        obj.push(-1.0);
        match self.solve(LpKind::Interior, &lo, &hi, &lp_rows, &obj) {
            LpOutcome::Optimal { mut x, .. } => {
                x.pop();
                Some(x)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::drop_rows_implied_by_box;
    use crate::Rational;
    use proptest::prelude::*;

    proptest! {
        /// A dropped row holds (in exact rationals) at every box corner, hence on the whole box;
        /// the box rows are always kept.
        #[test]
        fn dropped_rows_hold_on_the_box(
            rows in proptest::collection::vec(
                (proptest::collection::vec(-1e3f64..1e3, 3), -3e3f64..3e3), 1..12),
            lo in proptest::collection::vec(-2.0f64..0.0, 3),
            width in proptest::collection::vec(0.0f64..2.0, 3),
        ) {
            let hi: Vec<f64> = lo.iter().zip(&width).map(|(l, w)| l + w).collect();
            let keep = 2;
            let mut a: Vec<Vec<f64>> = rows.iter().map(|r| r.0.clone()).collect();
            let mut b: Vec<f64> = rows.iter().map(|r| r.1).collect();
            let (a0, b0) = (a.clone(), b.clone());
            drop_rows_implied_by_box(&mut a, &mut b, keep, &lo, &hi);
            let q = |v: f64| Rational::from_float(v).unwrap();
            let mut kept = 0;
            for (i, (row, rhs)) in a0.iter().zip(&b0).enumerate() {
                let present = kept < a.len() && a[kept] == *row && b[kept] == *rhs;
                if present {
                    kept += 1;
                    continue;
                }
                prop_assert!(i >= keep, "box row {i} dropped");
                for mask in 0..8u32 {
                    let s: Rational = (0..3)
                        .map(|j| q(row[j]) * q(if mask >> j & 1 == 1 { hi[j] } else { lo[j] }))
                        .sum();
                    prop_assert!(s <= q(*rhs), "dropped row {i} fails at corner {mask}");
                }
            }
            prop_assert_eq!(kept, a.len());
        }
    }
}
