//! The over-approximation step: which of a star's live disjuncts the float bounds of `bounds`
//! exclude on the whole star (an output row whose back-substituted lower bound clears its
//! right-hand side, or an infeasible LP over the back-substituted rows), each exclusion taken
//! only after its rigorous re-check; and, as a by-product, the order in which the star's layer's
//! neurons are split (BaBSR-like scores of the bounds' sensitivities).
//!
//! Not for: computing the float bounds (`bounds`), nor the exact arithmetic of the re-checks
//! ([`crate::certify`]).
//!
//! Where floating point enters, and why it is safe:
//! * The over-approximation (`overapprox_keep`: symbolic-interval / back-substitution bounds
//!   of the remaining layers, `overapprox`, `backsub_bounds`, `overapprox_every_split`) is
//!   computed in `f64` with round-to-nearest and only *proposes* prunes (a disjunct's row whose
//!   float lower bound clears the relative margin `tolerance`, or an infeasible LP over the float
//!   relaxed rows). With `certify` a proposal is taken only after a rigorous re-check
//!   (`certify::rigorous_bounds`, `certify::rigorous_row_lower`): the same back-substitution
//!   redone from the star's map (with its `err`) where every rounding is bounded a priori and
//!   subtracted from the constant term, so the result `f·x + k` is a true lower bound of the
//!   exact row on the star. Intermediate pre-activation bounds are widened the same way, so the
//!   ReLU relaxations chosen from them are valid for the exact network (`c relu(z) >= c z` and
//!   `>= 0` hold everywhere; `c relu(z) >= c k (z - l)` for `c < 0` with the slope rounded up,
//!   `k >= u / (u - l)`); a layer step's rounding is `γ Σ_o |a_o| (Σ_j |W_oj| |h_j|max +
//!   |b_o|)`, the bottom's `Σ |a_j| err_j + γ Σ_j |a_j| (Σ_t |M_jt| |x_t|max + |c_j|)`; inexact
//!   weights add their enclosure widths, inexact spec coefficients `coeff_err` times the input
//!   and output magnitudes; the box minimum is rounded down. A row prunes if that minimum
//!   exceeds `rhs`; an LP prune is redone with the rigorous rows `f·x <= rhs - k` (rounded up),
//!   certified by the LP's multipliers or a re-solve (exact Farkas check). A failed re-check is
//!   counted (`certificate_failures`) and the branch is kept. A row re-check first tries
//!   interval bounds (same error terms) for the layer after the star's, which are cheaper
//!   (the LP re-check too, with the LP's multipliers). The split order from the float scores
//!   only steers the search. So with `certify` every pruning step is certified; with
//!   `certify=false` the over-approximation is trusted up to the margin `tolerance`.

use super::certified::slack;
use super::star::{box_range, Star};
use super::{LpKind, Search};
use crate::cert;
use crate::certify;
use crate::lp::{LpOutcome, Row};
use crate::query::GroupDisjunct;

/// Rigorous bounds of a star for re-checking the over-approximation's prunes, built on first
/// use: `slots[0]` the cheap ones (from `next`, the rigorous bounds of the next layer that the
/// incremental cache gave, or else with interval bounds for it), `slots[1]` the full ones (see
/// [`certify::rigorous_bounds`]).
#[derive(Default)]
struct Rigorous {
    next: Option<(Vec<f64>, Vec<f64>)>,
    /// While recording: the cache the `next` bounds came from, whose relaxation of the star's
    /// layer an exclusion by them records (the checker rebuilds the bounds from it; its own
    /// bounds of the star's layer can relax differently, and then its back-substitution is
    /// sometimes looser than the cache: without it, 2 of the 193 `rl_benchmarks` certificates
    /// did not check). Written out on first use.
    cached: Option<std::sync::Arc<crate::next_bounds::NextLayerBounds>>,
    next_relax: Option<cert::NextRelax>,
    slots: [Option<certify::RigorousBounds>; 2],
}

impl Rigorous {
    /// The certificate's name for the bounds a re-check used: with `coarse`, the cached next
    /// layer's or else intervals for the layer after the star's; else back-substitution.
    fn method(&self, coarse: bool) -> cert::BoundsMethod {
        match (coarse, self.next.is_some()) {
            (true, true) => cert::BoundsMethod::Cached,
            (true, false) => cert::BoundsMethod::IntervalNext,
            (false, _) => cert::BoundsMethod::Backsub,
        }
    }

    /// The cache's triangles, each widened by 2^-40 relative: still valid (any wider interval
    /// is), and the checker then finds its own (float) bounds inside without an exact
    /// computation.
    fn next_relax(&mut self) -> Option<cert::NextRelax> {
        if self.next_relax.is_none() {
            let nb = self.cached.as_ref()?;
            let wider = |v: f64, d: f64| v + d * (v.abs() * 2f64.powi(-40) + 2f64.powi(-1000));
            let triangles = nb.states.iter().enumerate().filter_map(|(j, s)| {
                let (l, u) = s.triangle()?;
                let (l, u) = (wider(l, -1.0), wider(u, 1.0));
                Some((j, cert::dyadic_text(l), cert::dyadic_text(u)))
            });
            self.next_relax = Some(std::sync::Arc::new(triangles.collect()));
        }
        self.next_relax.clone()
    }
}

impl Search<'_> {
    /// Over-approximation from the star to the outputs: symbolic intervals (linear lower and
    /// upper functions of the input) give pre-activation bounds of the remaining layers, and each
    /// output row of a live disjunct is bounded below by back-substitution through the ReLU
    /// relaxations (which keeps the correlation between outputs, e.g. for `Y_1 - Y_0`). Drops the
    /// disjuncts it excludes from `star.live`; returns false if none is left.
    pub(super) fn overapprox_keep(&self, star: &mut Star) -> bool {
        if star.live.is_empty() {
            return false;
        }
        let (bounds, cached) = if self.settings.backsub_bounds {
            self.backsub_bounds(star)
        } else {
            (self.forward_bounds(star), None)
        };
        // Rigorous bounds for re-checking a pruning decision, built at the first one.
        let mut rigorous = Rigorous {
            next: (self.settings.backsub_bounds && bounds.len() > 1).then(|| bounds[1].clone()),
            cached: cached.filter(|_| self.record),
            ..Rigorous::default()
        };
        let mut keep = Vec::with_capacity(star.live.len());
        let layer = &self.net.layers[star.layer];
        let score = self.settings.split_by_score && layer.relu;
        let mut scores = vec![0.0; if score { layer.outputs } else { 0 }];
        let live = std::mem::take(&mut star.live);
        for &di in &live {
            let d = &self.group.disjuncts[di];
            let mut found = None;
            let kept = self.disjunct_kept(star, &bounds, &mut rigorous, d, score, &mut found);
            if let Some(x) = found {
                self.add_point(star, x);
            }
            let closest = match kept {
                Ok(closest) => closest,
                Err((bounds, by)) => {
                    let next_relax = match bounds {
                        cert::BoundsMethod::Cached => rigorous.next_relax(),
                        _ => None,
                    };
                    self.note(star, || cert::Step::Exclude {
                        disjunct: di,
                        bounds,
                        by,
                        next_relax,
                    });
                    continue;
                }
            };
            keep.push(di);
            if score && closest.len() == scores.len() {
                self.add_split_scores(star, &bounds[0], &closest, &mut scores);
            }
        }
        if score && !keep.is_empty() {
            let mut order: Vec<usize> = (0..scores.len()).collect();
            order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
            star.order = Some(std::sync::Arc::new(order));
        }
        star.live = keep;
        !star.live.is_empty()
    }

    /// Whether disjunct `d` survives the over-approximation on the star (layer bounds
    /// `bounds`): `Err` with the proof when the lower bound of one of its rows, or the LP over
    /// its back-substituted rows, excludes it (re-checked rigorously); otherwise the
    /// sensitivities to the star layer's neurons of the row closest to excluding it (with
    /// `score`; else empty). A feasible LP's solution goes to `found`, for the star's points.
    fn disjunct_kept(
        &self,
        star: &Star,
        bounds: &[(Vec<f64>, Vec<f64>)],
        rigorous: &mut Rigorous,
        d: &GroupDisjunct,
        score: bool,
        found: &mut Option<Vec<f64>>,
    ) -> Result<Vec<f64>, (cert::BoundsMethod, cert::ExcludedBy)> {
        let n = self.n_in();
        let tol = self.settings.tolerance;
        let (lo, hi) = (&star.lo, &star.hi);
        let mut lp_rows = Vec::with_capacity(d.rows.len());
        // The row whose lower bound is closest to excluding the disjunct, and its
        // sensitivities to the star layer's neurons.
        let mut closest: (f64, Vec<f64>) = (f64::NEG_INFINITY, Vec::new());
        let gs: Vec<&[f64]> = d.rows.iter().map(|r| r.a_y.as_slice()).collect();
        let (fs, mut lambdas) = self.back_substitute_rows(star, bounds, &gs, score);
        for (ri, (r, mut f)) in d.rows.iter().zip(fs).enumerate() {
            for t in 0..n {
                f[t] += r.a_x[t];
            }
            let (fl, _) = box_range(&f[..n], f[n], lo, hi);
            let margin = slack(tol, &f[..n], f[n] - r.rhs) + r.coeff_err;
            if fl - r.rhs > margin {
                if let Some(method) = self.row_excludes_proved(star, rigorous, r) {
                    return Err((method, cert::ExcludedBy::Row(ri)));
                }
            }
            if score && fl - r.rhs > closest.0 {
                closest = (fl - r.rhs, std::mem::take(&mut lambdas[ri]));
            }
            lp_rows.push(Row {
                a: f[..n].to_vec(),
                b: r.rhs - f[n] + margin,
            });
        }
        if self.settings.overapprox_lp
            && !lp_rows.is_empty()
            && !self.known_point_meets(star, &lp_rows)
        {
            let (rlo, rhi) = self.relaxed_box(lo, hi);
            let mut rows = self.relaxed(&star.rows);
            rows.extend(lp_rows);
            let (out, y) = self.solve_duals(LpKind::Overapprox, &rlo, &rhi, &rows, &vec![0.0; n]);
            match out {
                LpOutcome::Infeasible => {
                    if let Some((method, y)) =
                        self.overapprox_lp_proved(star, rigorous, d, &rlo, &rhi, &y)
                    {
                        return Err((method, cert::ExcludedBy::Y(cert::sparse(&y))));
                    }
                }
                // A point of the star meeting this disjunct's rows: it lets later
                // over-approximations of the star and its children skip their LP.
                LpOutcome::Optimal { x, .. } if self.settings.overapprox_point_skip => {
                    *found = Some(x)
                }
                _ => {}
            }
        }
        Ok(closest.1)
    }

    /// Whether a point the star already holds satisfies every one of `rows` (the disjunct's
    /// relaxed output rows): then the over-approximation LP is feasible and cannot exclude the
    /// disjunct, so it is not solved. The points lie in the star's (relaxed) polytope by
    /// construction; if one does not quite, the only effect is a skipped exclusion attempt,
    /// i.e. more work later, never a lost region.
    fn known_point_meets(&self, star: &Star, rows: &[Row]) -> bool {
        if !self.settings.overapprox_point_skip {
            return false;
        }
        let meets = |p: &Vec<f64>| rows.iter().all(|r| super::star::dot(&r.a, p) <= r.b);
        let hit = star
            .points
            .iter()
            .chain(star.box_points.iter().flatten())
            .any(meets);
        if hit {
            self.progress
                .lps_skipped
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        hit
    }

    /// The rigorous linear lower bounds of every row of a disjunct on the star (building the
    /// rigorous layer bounds on first use).
    fn rigorous_rows(
        &self,
        star: &Star,
        rigorous: &mut Rigorous,
        rows: &[&crate::spec::F64Row],
        coarse: bool,
    ) -> Vec<(Vec<f64>, f64)> {
        let decided = star.decided_flags();
        let map = star.map(&decided);
        let next = &rigorous.next;
        let rb = rigorous.slots[usize::from(!coarse)].get_or_insert_with(|| {
            // Output bounds only where a row needs the output magnitudes.
            let outputs = self
                .group
                .disjuncts
                .iter()
                .any(|d| d.rows.iter().any(|r| r.coeff_err > 0.0));
            match next {
                Some(b) if coarse => {
                    certify::rigorous_bounds_given(self.net, &map, outputs, false, Some(b.clone()))
                }
                _ => certify::rigorous_bounds(self.net, &map, outputs, coarse),
            }
        });
        rows.iter()
            .map(|r| certify::rigorous_row_lower(self.net, &map, rb, &r.a_x, &r.a_y, r.coeff_err))
            .collect()
    }

    /// May the float over-approximation's "row `r` exceeds its bound on the whole box" exclude
    /// its disjunct? Yes if certification is off, or if the rigorous lower bound of the row
    /// (exact network, all roundings bounded) exceeds `rhs` too; a failure is counted. Returns
    /// which bounds proved it.
    fn row_excludes_proved(
        &self,
        star: &Star,
        rigorous: &mut Rigorous,
        r: &crate::spec::F64Row,
    ) -> Option<cert::BoundsMethod> {
        if !self.settings.certify {
            return Some(cert::BoundsMethod::Backsub);
        }
        // `low > rhs` exactly (the `f64` comparison of two `f64`s is exact; NaN fails); first
        // with the coarse (cheap) rigorous bounds, then with the full ones.
        let coarse = [true, false].into_iter().find(|&coarse| {
            let (f, k) = self
                .rigorous_rows(star, rigorous, &[r], coarse)
                .pop()
                .expect("one row");
            certify::box_min_down(&f, k, &star.lo, &star.hi) > r.rhs
        });
        self.counted(coarse.is_some());
        coarse.map(|c| rigorous.method(c))
    }

    /// May the over-approximation LP's (certified) infeasibility exclude disjunct `d`? Its
    /// output rows came from the float back-substitution; here they are replaced by the
    /// rigorous ones `f · x <= rhs - k` (implied by the disjunct on the star), and the LP
    /// multipliers `y` (or, failing that, a re-solve) must prove that system empty exactly.
    /// Returns which bounds and which multipliers proved it.
    fn overapprox_lp_proved(
        &self,
        star: &Star,
        rigorous: &mut Rigorous,
        d: &GroupDisjunct,
        rlo: &[f64],
        rhi: &[f64],
        y: &Option<Vec<f64>>,
    ) -> Option<(cert::BoundsMethod, Vec<f64>)> {
        if !self.settings.certify {
            return Some((cert::BoundsMethod::Backsub, Vec::new()));
        }
        let refs: Vec<&crate::spec::F64Row> = d.rows.iter().collect();
        let mut rows = Vec::new();
        // The LP's own multipliers on the coarse, then on the full rigorous rows; then a re-solve.
        for coarse in [true, false] {
            let lows = self.rigorous_rows(star, rigorous, &refs, coarse);
            rows = self.relaxed(&star.rows);
            for (r, (f, k)) in d.rows.iter().zip(lows) {
                rows.push(Row {
                    a: f,
                    b: nn::interval::up(r.rhs - k),
                });
            }
            if let Some(y) = y.as_ref().filter(|y| {
                y.len() == rows.len() && certify::certifies_infeasible(rlo, rhi, &rows, y)
            }) {
                return Some((rigorous.method(coarse), y.clone()));
            }
        }
        let n = self.n_in();
        let (out, y2) = self.solve_duals(LpKind::Overapprox, rlo, rhi, &rows, &vec![0.0; n]);
        if out != LpOutcome::Infeasible {
            return None;
        }
        let y2 = self.infeasible_proof(rlo, rhi, &rows, &y2)?;
        Some((cert::BoundsMethod::Backsub, y2))
    }

    /// Adds to `scores` how much splitting each undecided unstable neuron of the star's layer
    /// could tighten a bound whose sensitivity to the neuron's output is `lambda_j`: the
    /// triangle relaxation's worst gap `u (-l) / (u - l)` times `|lambda_j|` (BaBSR-like).
    fn add_split_scores(
        &self,
        star: &Star,
        bounds: &(Vec<f64>, Vec<f64>),
        lambda: &[f64],
        scores: &mut [f64],
    ) {
        for (j, s) in scores.iter_mut().enumerate() {
            if star.decided(j) {
                continue;
            }
            let (l, u) = (bounds.0[j], bounds.1[j]);
            if l < 0.0 && u > 0.0 {
                *s += lambda[j].abs() * u * (-l) / (u - l);
            }
        }
    }
}
