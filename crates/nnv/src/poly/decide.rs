//! Exact decision of a candidate region: is there an input in the leaf region (the cube's
//! polytope with the leaf's exact ReLU phase rows) where the *original* polynomial unsafe set
//! holds at the exact network output?
//!
//! Cheapest first: (1) exact evaluation at the engine's witnesses and at LP interior points;
//! (2) refutation with tighter relaxations on the region's own LP box (intervals, then one LP
//! over re-relaxed rows with the exact output map substituted, bisected along the square forms
//! up to `refine_depth`); (3) Z3 `qfnra-nlsat` with a timeout, first on the pieces the bisection
//! left open (smaller boxes, one output conjunction each, half the budget shared among them),
//! then with the rest of the budget on the whole region's exact formula. A point only makes a region `certain` after the full exact check
//! (rational network pass, every exact atom); a Z3 timeout or an irrational model leaves it
//! `uncertain`. Refutation in (2) is float-guarded like the engine's own pruning (LP results are
//! used only with a relative margin); refutation in (3) is Z3's `unsat` on exact rationals.

use super::formula::{Lit, Nnf, Polynomial};
use super::relax::RInterval;
use super::skeleton::Cube;
use super::tile::Tile;
use super::{PolyOptions, Prepared};
use crate::exact::same_pattern;
use crate::exact::{ExactNetwork, ExactRegion};
use crate::lp::{Lp, LpOutcome, LpSolver, Row};
use crate::spec::{round_down, round_up, LinearAtom, LinearExpr, Rel, Var};
use crate::{Rational, Region};
use logic::ast::{CmpOp, Formula as LFormula, Term};
use num_traits::{Signed, ToPrimitive, Zero};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Most open branch-and-bound pieces sent to Z3 one by one (more: the whole region at once).
const MAX_SMT_PIECES: usize = 16;

/// A leaf candidate: one engine region per (cube, activation pattern).
#[derive(Clone, Debug)]
pub struct Leaf {
    pub cube: usize,
    /// Output conjunctions of the cube that the engine found feasible on the leaf.
    pub disjuncts: Vec<usize>,
    pub witnesses: Vec<Vec<Rational>>,
    pub region: Region,
}

/// The classification of a region.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Certain,
    Uncertain,
    Refuted,
}

/// What [`Decider::decide`] found.
#[derive(Clone, Debug)]
pub struct Decision {
    pub status: Status,
    /// `witness`, `interior`, `interval`, `relaxation`, `smt` or the reason for `uncertain`.
    pub how: String,
    pub witness: Option<(Vec<Rational>, Vec<Rational>)>,
    pub smt_called: bool,
    pub time_points: f64,
    pub time_relax: f64,
    pub time_smt: f64,
}

/// `Decision::how` of a leaf left undecided at the run's deadline.
pub const TIMEOUT: &str = "timeout";

impl Decision {
    /// An `uncertain` leaf the run's deadline left undecided.
    pub fn timed_out() -> Decision {
        Decision {
            status: Status::Uncertain,
            how: TIMEOUT.into(),
            witness: None,
            smt_called: false,
            time_points: 0.0,
            time_relax: 0.0,
            time_smt: 0.0,
        }
    }
}

enum Refutation {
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
/// [`super::exact_lp`]); NaNs when the LP could not tell.
fn lp_point(
    lp: &dyn LpSolver,
    x: &[RInterval],
    rows: &[LinearAtom],
    n_in: usize,
) -> Option<Vec<f64>> {
    match super::exact_lp::check_infeasible(lp, x, rows, n_in) {
        super::exact_lp::Feasibility::Infeasible => None,
        super::exact_lp::Feasibility::Point(p) => Some(p),
        super::exact_lp::Feasibility::Unknown => Some(vec![f64::NAN; n_in]),
    }
}

/// A decided region as written to the regions JSONL.
#[derive(Clone, Debug, Serialize)]
pub struct PolyRegion {
    /// The region `A x <= b` (over the network's inputs). Empty for a leaf the run's limit left
    /// undecided ([`PolyRegion::polytope_omitted`]).
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
    /// `A` and `b` are left out: the leaf was not decided before the limit, and its region is
    /// the input box intersected with the phase constraints of `pattern`
    /// ([`crate::exact::region_constraints`]), so nothing is lost. A cut run on a wide network
    /// leaves tens of thousands of such leaves, each with one polytope row per neuron (the
    /// project's first network: 2.9 GB of rows that the pattern already determines).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub polytope_omitted: bool,
    #[serde(rename = "M")]
    pub m: Vec<Vec<f64>>,
    pub c: Vec<f64>,
    pub pattern: Vec<Vec<i8>>,
    pub status: Status,
    pub decided_by: String,
    pub tile: usize,
    pub cube: usize,
    /// Output conjunctions of the cube the engine found feasible here.
    pub disjuncts: Vec<usize>,
    /// Certain regions: the exactly checked witness (network coordinates).
    pub witness_input: Option<Vec<f64>>,
    pub witness_input_exact: Option<Vec<String>>,
    pub witness_output: Option<Vec<f64>>,
    /// The named physical variables (`fixed` definitions) at the witness.
    pub witness_physical: Option<BTreeMap<String, f64>>,
    /// Seconds spent deciding: points, relaxations, Z3.
    pub decide_s: [f64; 3],
}

pub struct Decider<'a> {
    prep: &'a Prepared,
    net: &'a nn::Network,
    exact: ExactNetwork,
    cubes: &'a [Cube],
    lp: &'a dyn LpSolver,
    opts: &'a PolyOptions,
}

fn to_f(r: &Rational) -> f64 {
    r.to_f64().unwrap_or(f64::NAN)
}

impl<'a> Decider<'a> {
    pub fn new(
        prep: &'a Prepared,
        net: &'a nn::Network,
        cubes: &'a [Cube],
        lp: &'a dyn LpSolver,
        opts: &'a PolyOptions,
    ) -> Decider<'a> {
        Decider {
            prep,
            net,
            exact: ExactNetwork::new(net),
            cubes,
            lp,
            opts,
        }
    }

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

    pub fn decide(&self, leaf: &Leaf) -> Decision {
        let cube = &self.cubes[leaf.cube];
        let mut d = Decision {
            status: Status::Uncertain,
            how: String::new(),
            witness: None,
            smt_called: false,
            time_points: 0.0,
            time_relax: 0.0,
            time_smt: 0.0,
        };
        // (1) Points. The engine's witnesses first, checked by their exact activation pattern
        // (two exact forward passes: much cheaper than the leaf's exact phase rows and output
        // map, which only the later steps need).
        let t = Instant::now();
        let mut tried: Vec<Vec<Rational>> = Vec::new();
        for w in &leaf.witnesses {
            if tried.contains(w) {
                continue;
            }
            tried.push(w.clone());
            if let Some(y) = self.check_point_by_pattern(cube, &leaf.region.pattern, w) {
                d.time_points = t.elapsed().as_secs_f64();
                d.status = Status::Certain;
                d.how = "witness".into();
                d.witness = Some((w.clone(), y));
                return d;
            }
        }
        let er = match self.exact.region(&leaf.region.pattern) {
            Ok(er) => er,
            Err(e) => {
                d.how = format!("bad pattern: {e}");
                return d;
            }
        };
        for w in &tried {
            // A witness on a phase boundary (tie `z = 0`) can be in the leaf with a different
            // pattern at the point itself.
            if let Some(y) = self.check_point(cube, &er, w) {
                d.time_points = t.elapsed().as_secs_f64();
                d.status = Status::Certain;
                d.how = "witness".into();
                d.witness = Some((w.clone(), y));
                return d;
            }
        }
        let rows = self.region_rows(cube, &er);
        let mut thickest = 0.0f64;
        let mut empty = 0;
        // Some piece's linear rows have an exact point (the thin-leaf Z3 check would be `sat`).
        let mut linear_nonempty = false;
        let n = self.prep.spec.n_inputs();
        for &k in &leaf.disjuncts {
            let mut all = rows.clone();
            all.extend(self.mixed_rows_x(&cube.mixed_rows[k], &er));
            // Rows that are constant on the box (e.g. `y_1 < y_2` where the leaf's exact output
            // map makes the two outputs identical) are decided exactly.
            if constant_violation(&all, &cube.region.x) {
                empty += 1;
                continue;
            }
            let centre = self.interior_radius(&cube.region.x, &all);
            // A thin piece is often exactly empty: the engine's float LPs kept it because its
            // rows (differences of nearly tied outputs) were below their tolerance. With the
            // rows rescaled exactly, a float Farkas ray that checks exactly proves it.
            if centre.as_ref().is_none_or(|c| c.1 < 1e-9) {
                let (feasibility, hint) =
                    super::exact_lp::check_infeasible_with_hint(self.lp, &cube.region.x, &all, n);
                if feasibility == super::exact_lp::Feasibility::Infeasible {
                    empty += 1;
                    continue;
                }
                // No float certificate: the exact simplex settles the piece's linear rows
                // before any point search is spent on it, starting from the rows the float LP
                // found decisive.
                match super::exact_simplex::feasible_seeded(&cube.region.x, &all, &hint) {
                    super::exact_simplex::Exact::Empty => {
                        empty += 1;
                        continue;
                    }
                    super::exact_simplex::Exact::Point(p) => {
                        linear_nonempty = true;
                        if let Some(y) = self.check_point(cube, &er, &p) {
                            d.time_points = t.elapsed().as_secs_f64();
                            d.status = Status::Certain;
                            d.how = "exact simplex point".into();
                            d.witness = Some((p, y));
                            return d;
                        }
                    }
                    super::exact_simplex::Exact::Unknown => {}
                }
            }
            let Some((centre, radius)) = centre else {
                continue;
            };
            thickest = thickest.max(radius);
            if let Some(y) = self.check_point(cube, &er, &centre) {
                d.time_points = t.elapsed().as_secs_f64();
                d.status = Status::Certain;
                d.how = "interior".into();
                d.witness = Some((centre, y));
                return d;
            }
            // Move from the centre towards the vertex that minimises the linearisation of the
            // cube's nonlinear literals there (deeper into their exact sets).
            for x in self.descent_points(cube, &centre, &all) {
                if let Some(y) = self.check_point(cube, &er, &x) {
                    d.time_points = t.elapsed().as_secs_f64();
                    d.status = Status::Certain;
                    d.how = "descent".into();
                    d.witness = Some((x, y));
                    return d;
                }
            }
            if let Some((x, y)) = self.local_search(cube, &er, &all, k, &centre) {
                d.time_points = t.elapsed().as_secs_f64();
                d.status = Status::Certain;
                d.how = "local search".into();
                d.witness = Some((x, y));
                return d;
            }
        }
        d.time_points = t.elapsed().as_secs_f64();
        if empty == leaf.disjuncts.len() {
            d.status = Status::Refuted;
            d.how = "farkas".into();
            return d;
        }
        // A leaf thinner than f64 resolves (no ball of radius 1e-9 fits in its linear rows):
        // typically the float engine kept an exactly empty region of nearly tied outputs. The
        // exact linear question (Z3 in rationals) settles those; relaxation LPs cannot.
        let thin = thickest < 1e-9;
        if thin && !linear_nonempty && !self.opts.no_smt {
            let t = Instant::now();
            d.smt_called = true;
            // A short first try: on a non-empty thin leaf nlsat may spend the whole budget on
            // this linear question (measured: 10 s `unknown`), which the later steps need.
            let opts = smt::QueryOptions {
                timeout: Some(self.opts.smt_timeout / 10),
            };
            let (linear, _) = self.linear_formula(cube, leaf, &er);
            let empty = matches!(smt::Z3Oracle::new().satisfiable(&linear, &opts), Ok(None));
            d.time_smt = t.elapsed().as_secs_f64();
            if empty {
                d.status = Status::Refuted;
                d.how = "linear".into();
                return d;
            }
        }
        // (2) Refutation by tighter relaxations on the region's box.
        let t = Instant::now();
        let refuted = self.refute(cube, leaf, &er, &rows);
        d.time_relax = t.elapsed().as_secs_f64();
        let pieces = match refuted {
            Refutation::Refuted(how) => {
                d.status = Status::Refuted;
                d.how = how;
                return d;
            }
            Refutation::Certain(x, y) => {
                d.status = Status::Certain;
                d.how = "relaxation point".into();
                d.witness = Some((x, y));
                return d;
            }
            Refutation::Open(p) => p,
        };
        if self.opts.no_smt {
            d.how = "undecided (smt disabled)".into();
            return d;
        }
        // (3) Z3: first the exact *linear* question (relaxed rows, exact phase rows and output
        // map): leaves that the engine kept only because of its float tolerance are refuted
        // here cheaply; then the exact nonlinear formula.
        // The clock includes the thin-leaf linear check above (one budget, one time).
        let t = Instant::now()
            .checked_sub(std::time::Duration::from_secs_f64(d.time_smt))
            .unwrap_or_else(Instant::now);
        d.smt_called = true;
        let opts = smt::QueryOptions {
            timeout: Some(self.opts.smt_timeout),
        };
        let (linear, _) = self.linear_formula(cube, leaf, &er);
        if !thin {
            if let Ok(None) = smt::Z3Oracle::new().satisfiable(&linear, &opts) {
                d.status = Status::Refuted;
                d.how = "linear".into();
                d.time_smt = t.elapsed().as_secs_f64();
                return d;
            }
        }
        // Z3 on the open branch-and-bound pieces first (smaller boxes, one output conjunction
        // each), sharing the region's budget; what they leave open gets the rest of it on the
        // whole region's formula.
        if !pieces.is_empty() && pieces.len() <= MAX_SMT_PIECES {
            match self.smt_pieces(cube, &er, &pieces) {
                Refutation::Refuted(how) => {
                    d.status = Status::Refuted;
                    d.how = how;
                    d.time_smt = t.elapsed().as_secs_f64();
                    return d;
                }
                Refutation::Certain(x, y) => {
                    d.status = Status::Certain;
                    d.how = "smt piece".into();
                    d.witness = Some((x, y));
                    d.time_smt = t.elapsed().as_secs_f64();
                    return d;
                }
                Refutation::Open(_) => {}
            }
        }
        let left = self.opts.smt_timeout.saturating_sub(t.elapsed());
        if left < std::time::Duration::from_millis(100) {
            d.how = "smt unknown: budget spent on the pieces".into();
            d.time_smt = t.elapsed().as_secs_f64();
            return d;
        }
        let opts = smt::QueryOptions {
            timeout: Some(left),
        };
        let (formula, names) = self.smt_formula(cube, &er);
        match smt::Z3Oracle::new().satisfiable(&formula, &opts) {
            Ok(None) => {
                d.status = Status::Refuted;
                d.how = "smt".into();
            }
            Ok(Some(Ok(model))) => match model.rational_valuation() {
                Some(vals) => {
                    let x: Vec<Rational> = (0..self.prep.spec.n_inputs())
                        .map(|i| match names.get(&i) {
                            Some(n) => vals
                                .get(n)
                                .cloned()
                                .unwrap_or_else(|| cube.region.x[i].lo.clone()),
                            None => cube.region.x[i].lo.clone(),
                        })
                        .collect();
                    match self.check_point(cube, &er, &x) {
                        Some(y) => {
                            d.status = Status::Certain;
                            d.how = "smt".into();
                            d.witness = Some((x, y));
                        }
                        None => d.how = "smt model failed the exact re-check".into(),
                    }
                }
                None => d.how = "smt model is irrational".into(),
            },
            Ok(Some(Err(reason))) => d.how = format!("smt unknown: {reason}"),
            Err(e) => d.how = format!("smt error: {e}"),
        }
        d.time_smt = t.elapsed().as_secs_f64();
        d
    }

    /// Z3 on each open piece `(k, tile)`: the region's exact formula restricted to the piece's
    /// box and form bounds, with the cube's literals and output conjunction `k` only (the
    /// engine found the leaf's other conjunctions infeasible). Refuted when every piece is
    /// `unsat`; certain at the first model that passes the exact re-check; otherwise open.
    /// Each piece gets an equal share of half the region's Z3 budget.
    fn smt_pieces(&self, cube: &Cube, er: &ExactRegion, pieces: &[(usize, Tile)]) -> Refutation {
        let n = self.prep.spec.n_inputs();
        let share = self.opts.smt_timeout / (2 * pieces.len() as u32);
        let opts = smt::QueryOptions {
            timeout: Some(share.max(std::time::Duration::from_millis(50))),
        };
        let (base, fixed, names) = self.region_formula(cube, er);
        let sub = |l: &Lit| -> LFormula {
            let a = self.prep.spec.literal(*l);
            let p = substitute_outputs(&a.poly, er, n);
            atom_formula(&p, a.strict, &fixed, &names)
        };
        let mut open = false;
        for (k, piece) in pieces {
            let mut conj = base.clone();
            for (&i, name) in &names {
                let r = &piece.x[i];
                conj.push(LFormula::Cmp(
                    CmpOp::Le,
                    num(&r.lo),
                    Term::Var(name.clone()),
                ));
                conj.push(LFormula::Cmp(
                    CmpOp::Le,
                    Term::Var(name.clone()),
                    num(&r.hi),
                ));
            }
            for a in piece.form_rows(&self.prep.forms) {
                let p = linear_to_poly(&a.expr);
                conj.push(atom_formula(&p, a.rel == Rel::Lt, &fixed, &names));
            }
            conj.extend(cube.lits.iter().map(sub));
            conj.extend(cube.mixed[*k].iter().map(sub));
            match smt::Z3Oracle::new().satisfiable(&and_all(conj), &opts) {
                Ok(None) => {}
                Ok(Some(Ok(model))) => {
                    let x = model.rational_valuation().map(|vals| {
                        (0..n)
                            .map(|i| match (names.get(&i), &fixed[i]) {
                                (_, Some(v)) => v.clone(),
                                (Some(nm), None) => vals
                                    .get(nm)
                                    .cloned()
                                    .unwrap_or_else(|| piece.x[i].lo.clone()),
                                (None, None) => piece.x[i].lo.clone(),
                            })
                            .collect::<Vec<Rational>>()
                    });
                    match x.and_then(|x| self.check_point(cube, er, &x).map(|y| (x, y))) {
                        Some((x, y)) => return Refutation::Certain(x, y),
                        None => open = true,
                    }
                }
                _ => open = true,
            }
        }
        if open {
            Refutation::Open(Vec::new())
        } else {
            Refutation::Refuted("smt pieces".into())
        }
    }

    /// The region's exact input rows: the cube's rows and the leaf's phase rows.
    fn region_rows(&self, cube: &Cube, er: &ExactRegion) -> Vec<LinearAtom> {
        let mut rows: Vec<LinearAtom> = cube.input_rows.clone();
        for (a, b) in &er.rows {
            let mut e = LinearExpr::default();
            for (i, c) in a.iter().enumerate() {
                if !c.is_zero() {
                    e.terms.insert(Var::Input(i), c.clone());
                }
            }
            if e.terms.is_empty() {
                continue;
            }
            e.constant = -b.clone();
            rows.push(LinearAtom {
                expr: e,
                rel: Rel::Le,
            });
        }
        rows.iter().map(super::exact_lp::normalised).collect()
    }

    /// Mixed rows with the exact output map substituted (rows over the inputs only).
    fn mixed_rows_x(&self, rows: &[LinearAtom], er: &ExactRegion) -> Vec<LinearAtom> {
        rows.iter()
            .map(|a| {
                let mut e = LinearExpr::constant(a.expr.constant.clone());
                for (v, c) in &a.expr.terms {
                    match v {
                        Var::Input(_) => {
                            e = e.plus(&LinearExpr {
                                terms: [(*v, c.clone())].into_iter().collect(),
                                constant: Rational::zero(),
                            })
                        }
                        Var::Output(j) => {
                            let mut o = LinearExpr::constant(er.c[*j].clone() * c);
                            for (i, m) in er.m[*j].iter().enumerate() {
                                if !m.is_zero() {
                                    o.terms.insert(Var::Input(i), m * c);
                                }
                            }
                            e = e.plus(&o);
                        }
                    }
                }
                super::exact_lp::normalised(&LinearAtom {
                    expr: e,
                    rel: a.rel,
                })
            })
            .collect()
    }

    /// A point as far inside the rows as an LP finds (Chebyshev-style centre), as rationals.
    fn interior(&self, x: &[RInterval], rows: &[LinearAtom]) -> Option<Vec<Rational>> {
        self.interior_radius(x, rows).map(|(c, _)| c)
    }

    /// [`Decider::interior`] with the float radius of the centre's ball.
    fn interior_radius(
        &self,
        x: &[RInterval],
        rows: &[LinearAtom],
    ) -> Option<(Vec<Rational>, f64)> {
        let n = x.len();
        let rows = &without_flat(rows, x)[..];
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
    /// of the cube's nonlinear literals (each literal is `p <= 0` / `p < 0`).
    fn descent_points(
        &self,
        cube: &Cube,
        centre: &[Rational],
        rows: &[LinearAtom],
    ) -> Vec<Vec<Rational>> {
        let n = centre.len();
        let rows = &without_flat(rows, &cube.region.x)[..];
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

    /// Refutation with relaxations recomputed on the region's own (LP) box.
    fn refute(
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
            let Some(range) = super::exact_lp::form_bounds(self.lp, &cube.region.x, rows, &obj)
            else {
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
        let mut best: Option<(super::tile::SplitOn, Rational)> = None;
        for l in nonlinear.iter().chain(&cube.mixed[k]) {
            let r = self.prep.relaxed_lit(*l);
            if r.is_linear() {
                continue;
            }
            let one = Rational::from_integer(1.into());
            if let Some((on, g)) = super::tile::worst_term(r, &tile, tangents, &one) {
                if best.as_ref().is_none_or(|b| g > b.1) {
                    best = Some((on, g));
                }
            }
        }
        let Some((on, _)) = best else {
            return Bb::Open(vec![tile]);
        };
        let mut open = Vec::new();
        for half in super::tile::bisect(&tile, on, &self.prep.forms) {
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

    /// Trust-region SLP ([`super::search::slp`]) from `start` towards the deepest point of the
    /// leaf's rows `rows` and the exact nonlinear literals of the cube and of output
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
        let rows = &without_flat(rows, &cube.region.x)[..];
        let mut nl = Vec::new();
        for l in cube.lits.iter().chain(&cube.mixed[k]) {
            let a = self.prep.spec.literal(*l);
            let p = substitute_outputs(&a.poly, er, n);
            if p.degree() >= 2 {
                nl.push(super::search::Nonlinear { poly: p });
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
        super::search::slp(self.lp, &lo, &hi, &lp_rows, &nl, &start, 8, &mut |p| {
            // Iterates clearly outside (in floats) are not worth an exact network pass; this
            // only skips candidates, it never accepts one.
            if super::search::merit(&lp_rows, &nl, p) < -1e-7 {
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
            let Some(x) = super::search::snap(rows, &cube.region.x, p, 1e-9) else {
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

    /// The Chebyshev centre of the inner approximation of the leaf on `tile`: the region's exact
    /// rows, the tile's form bounds (where the inner rows are valid) and, for every nonlinear
    /// literal of the cube and of output conjunction `k`, one row implying it on the tile (see
    /// [`super::relax::Decomposed::inner`]). Any exact point of these rows is unsafe; the float
    /// centre is only a candidate for [`Decider::check_point`].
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

    /// The relaxed linear question in exact rationals: the region's rows and, for one of the
    /// output conjunctions the engine found feasible, its relaxed rows with `y = M x + c`.
    fn linear_formula(
        &self,
        cube: &Cube,
        leaf: &Leaf,
        er: &ExactRegion,
    ) -> (LFormula, BTreeMap<usize, String>) {
        let (mut conj, fixed, names) = self.region_formula(cube, er);
        let mut disj = Vec::new();
        for &k in &leaf.disjuncts {
            let rows = self.mixed_rows_x(&cube.mixed_rows[k], er);
            disj.push(and_all(
                rows.iter()
                    .map(|a| {
                        atom_formula(&linear_to_poly(&a.expr), a.rel == Rel::Lt, &fixed, &names)
                    })
                    .collect(),
            ));
        }
        conj.push(or_all(disj));
        (and_all(conj), names)
    }

    /// Box and rows of the region as formulas, the fixed inputs and the variable names.
    #[allow(clippy::type_complexity)]
    fn region_formula(
        &self,
        cube: &Cube,
        er: &ExactRegion,
    ) -> (
        Vec<LFormula>,
        Vec<Option<Rational>>,
        BTreeMap<usize, String>,
    ) {
        let n = self.prep.spec.n_inputs();
        let mut names = BTreeMap::new();
        let mut fixed: Vec<Option<Rational>> = vec![None; n];
        for (i, r) in cube.region.x.iter().enumerate() {
            if r.lo == r.hi {
                fixed[i] = Some(r.lo.clone());
            } else {
                names.insert(i, format!("x{i}"));
            }
        }
        let mut conj: Vec<LFormula> = Vec::new();
        for (&i, name) in &names {
            let r = &cube.region.x[i];
            conj.push(LFormula::Cmp(
                CmpOp::Le,
                num(&r.lo),
                Term::Var(name.clone()),
            ));
            conj.push(LFormula::Cmp(
                CmpOp::Le,
                Term::Var(name.clone()),
                num(&r.hi),
            ));
        }
        for a in self.region_rows(cube, er) {
            // Rows implied by the box are left out.
            if let Some(r) = super::relax::linear_range(&a.expr, &cube.region.x) {
                if r.hi.is_negative() || (a.rel == Rel::Le && r.hi.is_zero()) {
                    continue;
                }
            }
            let p = linear_to_poly(&a.expr);
            conj.push(atom_formula(&p, a.rel == Rel::Lt, &fixed, &names));
        }
        (conj, fixed, names)
    }

    /// The exact question for Z3, over the region's non-flat inputs (named `x<i>`).
    fn smt_formula(&self, cube: &Cube, er: &ExactRegion) -> (LFormula, BTreeMap<usize, String>) {
        let n = self.prep.spec.n_inputs();
        let (mut conj, fixed, names) = self.region_formula(cube, er);
        let sub = |l: Lit| -> LFormula {
            let a = self.prep.spec.literal(l);
            let p = substitute_outputs(&a.poly, er, n);
            atom_formula(&p, a.strict, &fixed, &names)
        };
        for l in &cube.lits {
            conj.push(sub(*l));
        }
        conj.push(nnf_formula(&cube.residual, &sub));
        (and_all(conj), names)
    }

    /// The JSONL record of a decided leaf.
    pub fn report(&self, leaf: &Leaf, d: &Decision) -> PolyRegion {
        let r = &leaf.region;
        let cube = &self.cubes[leaf.cube];
        let (wi, we, wo, wp) = match &d.witness {
            Some((x, y)) => {
                let mut phys = BTreeMap::new();
                for (name, p) in &self.prep.spec.definitions {
                    phys.insert(name.clone(), to_f(&p.eval(x)));
                }
                (
                    Some(x.iter().map(to_f).collect()),
                    Some(x.iter().map(|v| v.to_string()).collect()),
                    Some(y.iter().map(to_f).collect()),
                    Some(phys),
                )
            }
            None => (None, None, None, None),
        };
        let (a, b, polytope_omitted) = written_polytope(r, d);
        PolyRegion {
            a,
            b,
            polytope_omitted,
            m: r.m.clone(),
            c: r.c.clone(),
            pattern: r.pattern.clone(),
            status: d.status,
            decided_by: d.how.clone(),
            tile: cube.tile,
            cube: leaf.cube,
            disjuncts: leaf.disjuncts.clone(),
            witness_input: wi,
            witness_input_exact: we,
            witness_output: wo,
            witness_physical: wp,
            decide_s: [d.time_points, d.time_relax, d.time_smt],
        }
    }
}

/// The polytope a region record carries: none for a leaf the limit left undecided (see
/// [`PolyRegion::polytope_omitted`]).
fn written_polytope(r: &Region, d: &Decision) -> (Vec<Vec<f64>>, Vec<f64>, bool) {
    if d.how == TIMEOUT {
        (Vec::new(), Vec::new(), true)
    } else {
        (r.a.clone(), r.b.clone(), false)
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

fn num(r: &Rational) -> Term {
    Term::Number(r.clone())
}

fn and_all(mut v: Vec<LFormula>) -> LFormula {
    let Some(mut acc) = v.pop() else {
        return LFormula::True;
    };
    while let Some(f) = v.pop() {
        acc = LFormula::And(Box::new(f), Box::new(acc));
    }
    acc
}

fn or_all(mut v: Vec<LFormula>) -> LFormula {
    let Some(mut acc) = v.pop() else {
        return LFormula::False;
    };
    while let Some(f) = v.pop() {
        acc = LFormula::Or(Box::new(f), Box::new(acc));
    }
    acc
}

fn nnf_formula(f: &Nnf, lit: &dyn Fn(Lit) -> LFormula) -> LFormula {
    match f {
        Nnf::True => LFormula::True,
        Nnf::False => LFormula::False,
        Nnf::Lit(l) => lit(*l),
        Nnf::And(fs) => and_all(fs.iter().map(|g| nnf_formula(g, lit)).collect()),
        Nnf::Or(fs) => or_all(fs.iter().map(|g| nnf_formula(g, lit)).collect()),
    }
}

fn linear_to_poly(e: &LinearExpr) -> Polynomial {
    let mut p = Polynomial::default();
    if !e.constant.is_zero() {
        p.terms.insert(Vec::new(), e.constant.clone());
    }
    for (v, c) in &e.terms {
        if let Var::Input(i) = v {
            p.terms.insert(vec![(*i, 1)], c.clone());
        }
    }
    p
}

/// `p(x, M x + c)` for a polynomial linear in the outputs (variables `>= n_in`).
pub fn substitute_outputs(p: &Polynomial, er: &ExactRegion, n_in: usize) -> Polynomial {
    let mut out = Polynomial::default();
    let mut add = |m: Vec<(usize, u32)>, c: Rational| {
        let e = out.terms.entry(m.clone()).or_default();
        *e += c;
        if e.is_zero() {
            out.terms.remove(&m);
        }
    };
    for (m, c) in &p.terms {
        match m.as_slice() {
            [(v, 1)] if *v >= n_in => {
                let j = v - n_in;
                add(Vec::new(), &er.c[j] * c);
                for (i, a) in er.m[j].iter().enumerate() {
                    if !a.is_zero() {
                        add(vec![(i, 1)], a * c);
                    }
                }
            }
            _ => add(m.clone(), c.clone()),
        }
    }
    out
}

/// `p < 0` / `p <= 0` as a formula, with fixed inputs substituted by their values.
fn atom_formula(
    p: &Polynomial,
    strict: bool,
    fixed: &[Option<Rational>],
    names: &BTreeMap<usize, String>,
) -> LFormula {
    let mut reduced: BTreeMap<Vec<(usize, u32)>, Rational> = BTreeMap::new();
    for (m, c) in &p.terms {
        let mut coef = c.clone();
        let mut rest = Vec::new();
        for &(v, e) in m {
            match fixed.get(v).and_then(|f| f.as_ref()) {
                Some(val) => coef *= logic::poly::pow_rational(val, e),
                None => rest.push((v, e)),
            }
        }
        let e = reduced.entry(rest.clone()).or_default();
        *e += coef;
        if e.is_zero() {
            reduced.remove(&rest);
        }
    }
    let mut sum: Option<Term> = None;
    for (m, c) in reduced {
        let mut t = num(&c);
        for (v, e) in m {
            let var = Term::Var(names.get(&v).cloned().unwrap_or_else(|| format!("x{v}")));
            let f = if e == 1 {
                var
            } else {
                Term::Pow(Box::new(var), Box::new(Term::int(e as i64)))
            };
            t = Term::Mul(Box::new(t), Box::new(f));
        }
        sum = Some(match sum {
            None => t,
            Some(s) => Term::Add(Box::new(s), Box::new(t)),
        });
    }
    let lhs = sum.unwrap_or_else(|| Term::int(0));
    LFormula::Cmp(
        if strict { CmpOp::Lt } else { CmpOp::Le },
        lhs,
        Term::int(0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undecided_leaves_omit_their_polytope() {
        let region = Region {
            a: vec![vec![1.0, 0.0], vec![0.0, -1.0]],
            b: vec![1.0, 0.0],
            m: vec![vec![1.0, 1.0]],
            c: vec![0.0],
            witness_input: vec![0.5, 0.5],
            witness_input_exact: vec!["1/2".into(), "1/2".into()],
            witness_output: vec![1.0],
            disjunct: 0,
            status: crate::RegionStatus::Uncertain,
            pattern: vec![vec![1, 0]],
        };
        let (a, b, omitted) = written_polytope(&region, &Decision::timed_out());
        assert!(omitted && a.is_empty() && b.is_empty());
        let decided = Decision {
            how: "relaxation".into(),
            ..Decision::timed_out()
        };
        let (a, b, omitted) = written_polytope(&region, &decided);
        assert!(!omitted);
        assert_eq!((a, b), (region.a.clone(), region.b.clone()));
    }
}
