//! Step (1), points: the full exact check of a candidate input ([`Decider::check_point`]),
//! and the search for a candidate that passes it, cheapest first: the engine's witnesses, then
//! per output conjunction (piece) of the leaf an LP interior point, the exact simplex's point of
//! a thin piece, points between the centre and a descent vertex, and a local search (SLP). On
//! the way it counts the pieces that are exactly empty and measures how thick they are, which
//! the later steps use.
//!
//! Not for: refuting a region (`refute`, `oracle`); here only a point that passes the exact
//! check decides anything.
//!
//! Where floating point enters, and why it is safe: every LP and search is `f64` and only
//! proposes points (rounded to rationals) for the exact check (rational network pass, every
//! exact atom); a piece counts as empty only by an exact Farkas check ([`exact_lp`]), the exact
//! simplex, or an exact constant row.

use super::rows::substitute_outputs;
use super::{to_f, Decider, Leaf};
use crate::exact::same_pattern;
use crate::exact::{ExactRegion, PatternError};
use crate::lp::{Lp, LpOutcome, Row};
use crate::poly::relax::RInterval;
use crate::poly::skeleton::Cube;
use crate::poly::{exact_lp, exact_simplex, search};
use crate::spec::{round_down, round_up, LinearAtom, LinearExpr, Rel, Var};
use crate::Rational;
use num_traits::{Signed, Zero};

/// A point that passed the exact check: how it was found, the input and the exact output.
pub(super) type Found = (&'static str, Vec<Rational>, Vec<Rational>);

/// What step (1) found.
pub(super) enum Points {
    Found(Found),
    /// The leaf's activation pattern has no exact region.
    BadPattern(PatternError),
    /// No point passed: the leaf's exact region and rows, and what the pieces told.
    Scanned {
        er: ExactRegion,
        rows: Vec<LinearAtom>,
        scan: PieceScan,
    },
}

/// What the point search learnt about the leaf's pieces (one per output conjunction).
#[derive(Default)]
pub(super) struct PieceScan {
    /// The largest radius of a ball inside a piece's linear rows.
    pub(super) thickest: f64,
    /// Pieces whose linear rows are exactly empty.
    pub(super) empty: usize,
    /// Some piece's linear rows have an exact point (the thin-leaf Z3 check would be `sat`).
    pub(super) linear_nonempty: bool,
}

impl Decider<'_> {
    /// The full exact check of a candidate point; the exact output when it passes.
    pub fn check_point(
        &self,
        cube: &Cube,
        er: &ExactRegion,
        x: &[Rational],
    ) -> Option<Vec<Rational>> {
        if x.len() != self.prep.spec.n_inputs() {
            return None;
        }
        if cube
            .region
            .x
            .iter()
            .zip(x)
            .any(|(r, v)| *v < r.lo || *v > r.hi)
        {
            return None;
        }
        if !cube.input_rows.iter().all(|a| a.eval(x, &[])) {
            return None;
        }
        // Membership: the exact pattern at `x` equal to the leaf's puts `x` on the right side
        // of every phase row; otherwise (a tie `z = 0` read the other way) the rows decide.
        let (y, at) = nn::exact::forward_with_pattern(self.net, x);
        if !same_pattern(&at, &er.pattern) && !er.contains(x) {
            return None;
        }
        let z: Vec<Rational> = x.iter().chain(&y).cloned().collect();
        if !cube.lits.iter().all(|l| self.prep.spec.lit_holds(*l, &z)) {
            return None;
        }
        self.prep.spec.is_unsafe(x, &y).then_some(y)
    }

    /// [`Decider::check_point`] with membership in the leaf tested by the exact activation
    /// pattern at `x`: equal patterns put `x` in the leaf's region (a different pattern at a tie
    /// may too; then this says no and the caller uses the region's rows).
    fn check_point_by_pattern(
        &self,
        cube: &Cube,
        pattern: &[Vec<i8>],
        x: &[Rational],
    ) -> Option<Vec<Rational>> {
        if x.len() != self.prep.spec.n_inputs()
            || cube
                .region
                .x
                .iter()
                .zip(x)
                .any(|(r, v)| *v < r.lo || *v > r.hi)
            || !cube.input_rows.iter().all(|a| a.eval(x, &[]))
        {
            return None;
        }
        let (y, at) = nn::exact::forward_with_pattern(self.net, x);
        if !same_pattern(&at, pattern) {
            return None;
        }
        let z: Vec<Rational> = x.iter().chain(&y).cloned().collect();
        if !cube.lits.iter().all(|l| self.prep.spec.lit_holds(*l, &z)) {
            return None;
        }
        self.prep.spec.is_unsafe(x, &y).then_some(y)
    }

    /// Step (1) on a leaf: the engine's witnesses, then each piece (see the module comment).
    pub(super) fn find_point(&self, cube: &Cube, leaf: &Leaf) -> Points {
        // The engine's witnesses first, checked by their exact activation pattern (two exact
        // forward passes: much cheaper than the leaf's exact phase rows and output map, which
        // only the later steps need).
        let mut tried: Vec<Vec<Rational>> = Vec::new();
        for w in &leaf.witnesses {
            if tried.contains(w) {
                continue;
            }
            tried.push(w.clone());
            if let Some(y) = self.check_point_by_pattern(cube, &leaf.region.pattern, w) {
                return Points::Found(("witness", w.clone(), y));
            }
        }
        let er = match self.exact.region(&leaf.region.pattern) {
            Ok(er) => er,
            Err(e) => return Points::BadPattern(e),
        };
        for w in &tried {
            // A witness on a phase boundary (tie `z = 0`) can be in the leaf with a different
            // pattern at the point itself.
            if let Some(y) = self.check_point(cube, &er, w) {
                return Points::Found(("witness", w.clone(), y));
            }
        }
        let rows = self.region_rows(cube, &er);
        // The float searches' rows with the flat inputs substituted, once per leaf (its
        // pieces share the region's rows).
        let flat_rows = without_flat(&rows, &cube.region.x);
        let mut scan = PieceScan::default();
        for &k in &leaf.disjuncts {
            if let Some(found) = self.scan_piece(cube, &er, &rows, &flat_rows, k, &mut scan) {
                return Points::Found(found);
            }
        }
        Points::Scanned { er, rows, scan }
    }

    /// The points of piece `k` (the region's rows `rows`, `flat_rows` with the flat inputs
    /// substituted, with output conjunction `k`'s linear rows): a point that passes the exact
    /// check, else `None` with what was learnt in `scan`.
    fn scan_piece(
        &self,
        cube: &Cube,
        er: &ExactRegion,
        rows: &[LinearAtom],
        flat_rows: &[LinearAtom],
        k: usize,
        scan: &mut PieceScan,
    ) -> Option<Found> {
        let n = self.prep.spec.n_inputs();
        let mixed = self.mixed_rows_x(&cube.mixed_rows[k], er);
        let mut all = rows.to_vec();
        all.extend(mixed.iter().cloned());
        let mut all_flat = flat_rows.to_vec();
        all_flat.extend(without_flat(&mixed, &cube.region.x));
        // Rows that are constant on the box (e.g. `y_1 < y_2` where the leaf's exact output
        // map makes the two outputs identical) are decided exactly.
        if constant_violation(&all, &cube.region.x) {
            scan.empty += 1;
            return None;
        }
        let centre = self.centre_of_flat(&cube.region.x, &all_flat);
        // A thin piece is often exactly empty: the engine's float LPs kept it because its
        // rows (differences of nearly tied outputs) were below their tolerance. With the
        // rows rescaled exactly, a float Farkas ray that checks exactly proves it.
        if centre.as_ref().is_none_or(|c| c.1 < 1e-9) {
            let (feasibility, hint) =
                exact_lp::check_infeasible_with_hint(self.lp, &cube.region.x, &all, n);
            if feasibility == exact_lp::Feasibility::Infeasible {
                scan.empty += 1;
                return None;
            }
            // No float certificate: the exact simplex settles the piece's linear rows
            // before any point search is spent on it, starting from the rows the float LP
            // found decisive.
            match exact_simplex::feasible_seeded(&cube.region.x, &all, &hint) {
                exact_simplex::Exact::Empty => {
                    scan.empty += 1;
                    return None;
                }
                exact_simplex::Exact::Point(p) => {
                    scan.linear_nonempty = true;
                    if let Some(y) = self.check_point(cube, er, &p) {
                        return Some(("exact simplex point", p, y));
                    }
                }
                exact_simplex::Exact::Unknown => {}
            }
        }
        let (centre, radius) = centre?;
        scan.thickest = scan.thickest.max(radius);
        if let Some(y) = self.check_point(cube, er, &centre) {
            return Some(("interior", centre, y));
        }
        // Move from the centre towards the vertex that minimises the linearisation of the
        // cube's nonlinear literals there (deeper into their exact sets).
        for x in self.descent_points(cube, &centre, &all_flat) {
            if let Some(y) = self.check_point(cube, er, &x) {
                return Some(("descent", x, y));
            }
        }
        self.local_search(cube, er, &all_flat, k, &centre)
            .map(|(x, y)| ("local search", x, y))
    }

    /// A point as far inside the rows as an LP finds (Chebyshev-style centre), as rationals.
    pub(super) fn interior(&self, x: &[RInterval], rows: &[LinearAtom]) -> Option<Vec<Rational>> {
        self.centre_of_flat(x, &without_flat(rows, x))
            .map(|(c, _)| c)
    }

    /// [`Decider::interior`] of rows whose flat inputs are substituted ([`without_flat`]),
    /// with the float radius of the centre's ball.
    fn centre_of_flat(&self, x: &[RInterval], rows: &[LinearAtom]) -> Option<(Vec<Rational>, f64)> {
        let n = x.len();
        let mut lo: Vec<f64> = x.iter().map(|r| round_up(&r.lo)).collect();
        let mut hi: Vec<f64> = x.iter().map(|r| round_down(&r.hi)).collect();
        for j in 0..n {
            if lo[j] > hi[j] {
                lo[j] = round_down(&x[j].lo);
                hi[j] = lo[j];
            }
        }
        lo.push(0.0);
        hi.push(1e3);
        let lp_rows: Vec<Row> = rows
            .iter()
            .map(|a| {
                let r = a.to_f64_row(n, 0);
                let norm = r.a_x.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
                let mut av = r.a_x;
                av.push(norm);
                Row { a: av, b: r.rhs }
            })
            .collect();
        let mut obj = vec![0.0; n];
        obj.push(-1.0);
        match self.lp.minimise(&Lp {
            lo: &lo,
            hi: &hi,
            rows: &lp_rows,
            objective: &obj,
        }) {
            LpOutcome::Optimal { mut x, .. } => {
                let r = x.pop().unwrap_or(0.0);
                let c = x
                    .iter()
                    .map(|&v| Rational::from_float(v))
                    .collect::<Option<_>>()?;
                Some((c, r))
            }
            _ => None,
        }
    }

    /// Points between `centre` and the LP vertex minimising the sum of the normalised gradients
    /// of the cube's nonlinear literals (each literal is `p <= 0` / `p < 0`), inside `rows`
    /// (flat inputs substituted).
    fn descent_points(
        &self,
        cube: &Cube,
        centre: &[Rational],
        rows: &[LinearAtom],
    ) -> Vec<Vec<Rational>> {
        let n = centre.len();
        let c: Vec<f64> = centre.iter().map(to_f).collect();
        let mut obj = vec![0.0; n];
        let mut any = false;
        for l in &cube.lits {
            if self.prep.relaxed[l.atom].is_linear() {
                continue;
            }
            let p = self.prep.spec.literal(*l).poly;
            let mut g = vec![0.0; n];
            for (m, coef) in &p.terms {
                let cf = to_f(coef);
                for (k, &(v, e)) in m.iter().enumerate() {
                    if v >= n {
                        continue;
                    }
                    let mut term = cf * e as f64 * c[v].powi(e as i32 - 1);
                    for (k2, &(w, f)) in m.iter().enumerate() {
                        if k2 != k {
                            term *= if w < n { c[w].powi(f as i32) } else { 0.0 };
                        }
                    }
                    g[v] += term;
                }
            }
            let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm > 0.0 && norm.is_finite() {
                any = true;
                for v in 0..n {
                    obj[v] += g[v] / norm;
                }
            }
        }
        if !any {
            return Vec::new();
        }
        let (lo, hi) = inner_float_box(&cube.region.x);
        let lp_rows: Vec<Row> = rows
            .iter()
            .map(|a| {
                let r = a.to_f64_row(n, 0);
                Row { a: r.a_x, b: r.rhs }
            })
            .collect();
        let LpOutcome::Optimal { x: v, .. } = self.lp.minimise(&Lp {
            lo: &lo,
            hi: &hi,
            rows: &lp_rows,
            objective: &obj,
        }) else {
            return Vec::new();
        };
        [0.25, 0.5, 0.75, 0.95]
            .iter()
            .filter_map(|t| {
                c.iter()
                    .zip(&v)
                    .map(|(a, b)| Rational::from_float(a + t * (b - a)))
                    .collect::<Option<Vec<Rational>>>()
            })
            .collect()
    }

    /// Trust-region SLP ([`search::slp`]) from `start` towards the deepest point of the
    /// leaf's rows `rows` (flat inputs substituted) and the exact nonlinear literals of the cube and of output
    /// conjunction `k` (outputs substituted by the leaf's exact affine map). Every iterate is a
    /// candidate for the exact check.
    fn local_search(
        &self,
        cube: &Cube,
        er: &ExactRegion,
        rows: &[LinearAtom],
        k: usize,
        start: &[Rational],
    ) -> Option<(Vec<Rational>, Vec<Rational>)> {
        let n = self.prep.spec.n_inputs();
        let mut nl = Vec::new();
        for l in cube.lits.iter().chain(&cube.mixed[k]) {
            let a = self.prep.spec.literal(*l);
            let p = substitute_outputs(&a.poly, er, n);
            if p.degree() >= 2 {
                nl.push(search::Nonlinear { poly: p });
            }
        }
        if nl.is_empty() {
            return None;
        }
        let lp_rows: Vec<Row> = rows
            .iter()
            .filter(|a| !a.expr.mentions_outputs())
            .map(|a| {
                let r = a.to_f64_row(n, 0);
                Row { a: r.a_x, b: r.rhs }
            })
            .collect();
        let (lo, hi) = inner_float_box(&cube.region.x);
        let start: Vec<f64> = start.iter().map(to_f).collect();
        let mut found = None;
        search::slp(self.lp, &lo, &hi, &lp_rows, &nl, &start, 8, &mut |p| {
            // Iterates clearly outside (in floats) are not worth an exact network pass; this
            // only skips candidates, it never accepts one.
            if search::merit(&lp_rows, &nl, p) < -1e-7 {
                return false;
            }
            let Some(x) = p
                .iter()
                .map(|&v| Rational::from_float(v))
                .collect::<Option<Vec<_>>>()
            else {
                return false;
            };
            if let Some(y) = self.check_point(cube, er, &x) {
                found = Some((x, y));
                return true;
            }
            let Some(x) = search::snap(rows, &cube.region.x, p, 1e-9) else {
                return false;
            };
            match self.check_point(cube, er, &x) {
                Some(y) => {
                    found = Some((x, y));
                    true
                }
                None => false,
            }
        });
        found
    }
}

/// The box rounded inward to `f64` (a point search's bounds: its points are candidates for the
/// exact check, so inward is the side that wastes none; a box thinner than one `f64` step
/// collapses onto one of its ends).
fn inner_float_box(x: &[RInterval]) -> (Vec<f64>, Vec<f64>) {
    let lo = x
        .iter()
        .map(|r| round_up(&r.lo).min(round_down(&r.hi)))
        .collect();
    let hi = x
        .iter()
        .map(|r| round_down(&r.hi).max(round_up(&r.lo)))
        .collect();
    (lo, hi)
}

/// The rows with the box's flat inputs (`lo == hi`, e.g. presence flags and lateral
/// positions) substituted exactly. A margin LP would otherwise see the row pair of an equality
/// on a fixed input as zero room and never find an interior point; rows left without inputs
/// are constants and are dropped (the exact check still tests the original rows).
fn without_flat(rows: &[LinearAtom], x: &[RInterval]) -> Vec<LinearAtom> {
    rows.iter()
        .filter_map(|a| {
            let mut e = LinearExpr::constant(a.expr.constant.clone());
            for (v, c) in &a.expr.terms {
                match v {
                    // A flat input at 0 (most of them: absent cars' features) adds nothing.
                    Var::Input(i) if x[*i].lo == x[*i].hi && x[*i].lo.is_zero() => {}
                    Var::Input(i) if x[*i].lo == x[*i].hi => e.constant += c * &x[*i].lo,
                    _ => {
                        e.terms.insert(*v, c.clone());
                    }
                }
            }
            (!e.terms.is_empty()).then_some(LinearAtom {
                expr: e,
                rel: a.rel,
            })
        })
        .collect()
}

/// Whether some row is constant on the box's flat inputs and false there (exact).
fn constant_violation(rows: &[LinearAtom], x: &[RInterval]) -> bool {
    rows.iter().any(|a| {
        let mut c = a.expr.constant.clone();
        for (v, k) in &a.expr.terms {
            match v {
                Var::Input(i) if x[*i].lo == x[*i].hi => c += k * &x[*i].lo,
                _ => return false,
            }
        }
        c.is_positive() || (a.rel == Rel::Lt && c.is_zero())
    })
}
