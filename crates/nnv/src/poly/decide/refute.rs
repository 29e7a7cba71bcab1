//! Step (2), refutation by relaxations recomputed on the region's own box: the square forms'
//! ranges tightened by exact LP bounds, interval decisions of the nonlinear literals, then per
//! output conjunction a branch and bound of relaxation LPs bisected along the forms up to
//! `refine_depth`, whose LP points and inner-approximation centres are exact candidates.
//!
//! Not for: Z3 (`oracle` takes the pieces left open), nor the cheap point search of step (1)
//! (`points`).
//!
//! Where floating point enters, and why it is safe: a piece is refuted only by an exact Farkas
//! check of the LP's rows ([`exact_lp`]) or by exact interval decisions, and the form ranges
//! come from the LP's multipliers checked exactly; float LP points are only candidates for the
//! exact check.

use super::Decider;
use super::Leaf;
use crate::exact::ExactRegion;
use crate::lp::LpSolver;
use crate::poly::exact_lp;
use crate::poly::formula::Lit;
use crate::poly::relax::RInterval;
use crate::poly::skeleton::Cube;
use crate::poly::tile::{bisect, worst_term, SplitOn, Tile};
use crate::spec::LinearAtom;
use crate::Rational;
use num_traits::Zero;

pub(super) enum Refutation {
    Refuted(String),
    Certain(Vec<Rational>, Vec<Rational>),
    /// Undecided; the open branch-and-bound pieces per output conjunction `(k, piece)` when
    /// the search ran (their union covers the region's part that may be unsafe), else empty.
    Open(Vec<(usize, Tile)>),
}

enum Bb {
    Refuted,
    Found(Vec<Rational>, Vec<Rational>),
    /// The pieces whose relaxation stayed feasible at the depth limit.
    Open(Vec<Tile>),
}

/// A float point of the rows, or `None` when they are proved infeasible (exact Farkas check,
/// [`exact_lp`]); NaNs when the LP could not tell.
fn lp_point(
    lp: &dyn LpSolver,
    x: &[RInterval],
    rows: &[LinearAtom],
    n_in: usize,
) -> Option<Vec<f64>> {
    match exact_lp::check_infeasible(lp, x, rows, n_in) {
        exact_lp::Feasibility::Infeasible => None,
        exact_lp::Feasibility::Point(p) => Some(p),
        exact_lp::Feasibility::Unknown => Some(vec![f64::NAN; n_in]),
    }
}

impl Decider<'_> {
    /// Refutation with relaxations recomputed on the region's own (LP) box.
    pub(super) fn refute(
        &self,
        cube: &Cube,
        leaf: &Leaf,
        er: &ExactRegion,
        rows: &[LinearAtom],
    ) -> Refutation {
        let n = self.prep.spec.n_inputs();
        let mut tile: Tile = cube.region.clone();
        let nonlinear: Vec<Lit> = cube
            .lits
            .iter()
            .filter(|l| !self.prep.relaxed[l.atom].is_linear())
            .copied()
            .collect();
        let mixed_nonlinear = leaf.disjuncts.iter().any(|&k| {
            cube.mixed[k]
                .iter()
                .any(|l| !self.prep.relaxed[l.atom].is_linear())
        });
        if nonlinear.is_empty() && !mixed_nonlinear {
            return Refutation::Open(Vec::new());
        }
        // Tighten the forms' ranges on the region.
        for (k, f) in self.prep.forms.forms.iter().enumerate() {
            let mut obj = vec![Rational::zero(); n];
            for (v, c) in f {
                obj[*v] = c.clone();
            }
            // Exact bounds from the LP's multipliers (valid whatever the float LP did).
            let Some(range) = exact_lp::form_bounds(self.lp, &cube.region.x, rows, &obj) else {
                return Refutation::Refuted("relaxation (form range)".into());
            };
            let (a, b) = (range.lo, range.hi);
            let s = &mut tile.s[k];
            if a > s.lo {
                s.lo = a.min(s.hi.clone());
            }
            if b < s.hi {
                s.hi = b.max(s.lo.clone());
            }
            if f.len() == 1 {
                let v = f[0].0;
                tile.x[v].lo = tile.x[v].lo.clone().max(tile.s[k].lo.clone());
                tile.x[v].hi = tile.x[v].hi.clone().min(tile.s[k].hi.clone());
            }
        }
        for l in &nonlinear {
            if self.prep.relaxed[l.atom].decide(&tile.ranges()) == Some(!l.positive) {
                return Refutation::Refuted("interval".into());
            }
        }
        let mut open = Vec::new();
        for &k in &leaf.disjuncts {
            match self.branch_and_bound(cube, er, rows, &nonlinear, k, tile.clone(), 0) {
                Bb::Refuted => {}
                Bb::Found(x, y) => return Refutation::Certain(x, y),
                Bb::Open(pieces) => open.extend(pieces.into_iter().map(|p| (k, p))),
            }
        }
        if open.is_empty() {
            Refutation::Refuted("relaxation".into())
        } else {
            Refutation::Open(open)
        }
    }

    /// Relaxation LPs on `tile`, bisected along the form with the largest gap up to a depth:
    /// refuted when every piece is infeasible; the LP points of feasible pieces are exact
    /// candidates.
    #[allow(clippy::too_many_arguments)]
    fn branch_and_bound(
        &self,
        cube: &Cube,
        er: &ExactRegion,
        rows: &[LinearAtom],
        nonlinear: &[Lit],
        k: usize,
        tile: Tile,
        depth: usize,
    ) -> Bb {
        let n = self.prep.spec.n_inputs();
        let mut all: Vec<LinearAtom> = rows.to_vec();
        all.extend(tile.form_rows(&self.prep.forms));
        let tangents = self.prep.tangents + 2;
        let relax = |l: &Lit| {
            let r = self.prep.relaxed_lit(*l);
            if r.is_linear() {
                self.prep.relax_lit(*l, &tile)
            } else {
                r.dec.relax(
                    &self.prep.forms,
                    &tile.ranges(),
                    r.atom.strict,
                    tangents,
                    125,
                )
            }
        };
        for l in nonlinear {
            all.extend(relax(l));
        }
        let mixed: Vec<LinearAtom> = cube.mixed[k].iter().flat_map(relax).collect();
        all.extend(self.mixed_rows_x(&mixed, er));
        let Some(point) = lp_point(self.lp, &tile.x, &all, n) else {
            return Bb::Refuted;
        };
        if let Some(x) = point
            .iter()
            .map(|&v| Rational::from_float(v))
            .collect::<Option<Vec<_>>>()
        {
            if let Some(y) = self.check_point(cube, er, &x) {
                return Bb::Found(x, y);
            }
        }
        // Inner approximation: rows that imply the nonlinear literals on this piece; a deep
        // point of them (Chebyshev centre) is an exact witness candidate.
        if let Some(x) = self.inner_point(cube, er, rows, nonlinear, k, &tile) {
            if let Some(y) = self.check_point(cube, er, &x) {
                return Bb::Found(x, y);
            }
        }
        if depth >= self.opts.refine_depth {
            return Bb::Open(vec![tile]);
        }
        // Bisect along the form with the largest gap among the involved literals.
        let mut best: Option<(SplitOn, Rational)> = None;
        for l in nonlinear.iter().chain(&cube.mixed[k]) {
            let r = self.prep.relaxed_lit(*l);
            if r.is_linear() {
                continue;
            }
            let one = Rational::from_integer(1.into());
            if let Some((on, g)) = worst_term(r, &tile, tangents, &one) {
                if best.as_ref().is_none_or(|b| g > b.1) {
                    best = Some((on, g));
                }
            }
        }
        let Some((on, _)) = best else {
            return Bb::Open(vec![tile]);
        };
        let mut open = Vec::new();
        for half in bisect(&tile, on, &self.prep.forms) {
            match self.branch_and_bound(cube, er, rows, nonlinear, k, half, depth + 1) {
                Bb::Refuted => {}
                Bb::Open(p) => open.extend(p),
                found => return found,
            }
        }
        if open.is_empty() {
            Bb::Refuted
        } else {
            Bb::Open(open)
        }
    }

    /// The Chebyshev centre of the inner approximation of the leaf on `tile`: the region's exact
    /// rows, the tile's form bounds (where the inner rows are valid) and, for every nonlinear
    /// literal of the cube and of output conjunction `k`, one row implying it on the tile (see
    /// [`crate::poly::relax::Decomposed::inner`]). Any exact point of these rows is unsafe; the
    /// float centre is only a candidate for [`Decider::check_point`].
    fn inner_point(
        &self,
        cube: &Cube,
        er: &ExactRegion,
        rows: &[LinearAtom],
        nonlinear: &[Lit],
        k: usize,
        tile: &Tile,
    ) -> Option<Vec<Rational>> {
        let mut all: Vec<LinearAtom> = rows.to_vec();
        all.extend(tile.form_rows(&self.prep.forms));
        let inner = |l: &Lit| {
            let r = self.prep.relaxed_lit(*l);
            if r.is_linear() {
                self.prep.relax_lit(*l, tile)
            } else {
                vec![r.dec.inner(&self.prep.forms, &tile.ranges(), r.atom.strict)]
            }
        };
        for l in nonlinear {
            all.extend(inner(l));
        }
        let mixed: Vec<LinearAtom> = cube.mixed[k].iter().flat_map(inner).collect();
        all.extend(self.mixed_rows_x(&mixed, er));
        self.interior(&tile.x, &all)
    }
}
