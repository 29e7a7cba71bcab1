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

/// A feasible point of the rows (relaxed by the pruning margin), or `None` when they are
/// infeasible even with the margin (float-guarded, as [`lp_infeasible`]).
fn lp_point(
    lp: &dyn LpSolver,
    x: &[RInterval],
    rows: &[LinearAtom],
    n_in: usize,
) -> Option<Vec<f64>> {
    let lo: Vec<f64> = x.iter().map(|r| round_down(&r.lo)).collect();
    let hi: Vec<f64> = x.iter().map(|r| round_up(&r.hi)).collect();
    let lp_rows: Vec<Row> = rows
        .iter()
        .filter(|a| !a.expr.mentions_outputs())
        .map(|a| {
            let r = a.to_f64_row(n_in, 0);
            let scale: f64 = 1.0 + r.rhs.abs() + r.a_x.iter().map(|v| v.abs()).sum::<f64>();
            Row {
                b: r.rhs + 1e-7 * scale + r.coeff_err * scale,
                a: r.a_x,
            }
        })
        .collect();
    let obj = vec![0.0; n_in];
    match lp.minimise(&Lp {
        lo: &lo,
        hi: &hi,
        rows: &lp_rows,
        objective: &obj,
    }) {
        LpOutcome::Optimal { x, .. } => Some(x),
        // Numerical trouble: "don't know", never a refutation.
        LpOutcome::Failed(_) => Some(vec![f64::NAN; n_in]),
        LpOutcome::Infeasible => None,
    }
}

/// A decided region as written to the regions JSONL.
#[derive(Clone, Debug, Serialize)]
pub struct PolyRegion {
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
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
        if !cube.input_rows.iter().all(|a| a.eval(x, &[])) || !er.contains(x) {
            return None;
        }
        let y = self.net.forward_exact(x);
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
        let er = match self.exact.region(&leaf.region.pattern) {
            Ok(er) => er,
            Err(e) => {
                d.how = format!("bad pattern: {e}");
                return d;
            }
        };
        // (1) Points.
        let t = Instant::now();
        let mut tried: Vec<Vec<Rational>> = Vec::new();
        for w in &leaf.witnesses {
            if tried.contains(w) {
                continue;
            }
            tried.push(w.clone());
            if let Some(y) = self.check_point(cube, &er, w) {
                d.time_points = t.elapsed().as_secs_f64();
                d.status = Status::Certain;
                d.how = "witness".into();
                d.witness = Some((w.clone(), y));
                return d;
            }
        }
        let rows = self.region_rows(cube, &er);
        for &k in &leaf.disjuncts {
            let mut all = rows.clone();
            all.extend(self.mixed_rows_x(&cube.mixed_rows[k], &er));
            let Some(centre) = self.interior(&cube.region.x, &all) else {
                continue;
            };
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
        }
        d.time_points = t.elapsed().as_secs_f64();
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
        let t = Instant::now();
        d.smt_called = true;
        let opts = smt::QueryOptions {
            timeout: Some(self.opts.smt_timeout),
        };
        let (linear, _) = self.linear_formula(cube, leaf, &er);
        if let Ok(None) = smt::Z3Oracle::new().satisfiable(&linear, &opts) {
            d.status = Status::Refuted;
            d.how = "linear".into();
            d.time_smt = t.elapsed().as_secs_f64();
            return d;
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
        rows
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
                LinearAtom {
                    expr: e,
                    rel: a.rel,
                }
            })
            .collect()
    }

    /// A point as far inside the rows as an LP finds (Chebyshev-style centre), as rationals.
    fn interior(&self, x: &[RInterval], rows: &[LinearAtom]) -> Option<Vec<Rational>> {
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
                x.pop();
                x.iter().map(|&v| Rational::from_float(v)).collect()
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
        let x = &cube.region.x;
        let lo: Vec<f64> = x
            .iter()
            .map(|r| round_up(&r.lo).min(round_down(&r.hi)))
            .collect();
        let hi: Vec<f64> = x
            .iter()
            .map(|r| round_down(&r.hi).max(round_up(&r.lo)))
            .collect();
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

    /// Min and max of a linear form over the rows (float LP), widened by a margin.
    fn lp_range(&self, x: &[RInterval], rows: &[Row], obj: &[f64]) -> Option<(f64, f64)> {
        let lo: Vec<f64> = x.iter().map(|r| round_down(&r.lo)).collect();
        let hi: Vec<f64> = x.iter().map(|r| round_up(&r.hi)).collect();
        let neg: Vec<f64> = obj.iter().map(|v| -v).collect();
        let a = match self.lp.minimise(&Lp {
            lo: &lo,
            hi: &hi,
            rows,
            objective: obj,
        }) {
            LpOutcome::Optimal { value, .. } => value,
            _ => return None,
        };
        let b = match self.lp.minimise(&Lp {
            lo: &lo,
            hi: &hi,
            rows,
            objective: &neg,
        }) {
            LpOutcome::Optimal { value, .. } => -value,
            _ => return None,
        };
        let m = |v: f64| 1e-7 * (1.0 + v.abs());
        Some((a - m(a), b + m(b)))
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
        let lp_rows: Vec<Row> = rows
            .iter()
            .map(|a| {
                let r = a.to_f64_row(n, 0);
                let scale: f64 = 1.0 + r.rhs.abs() + r.a_x.iter().map(|v| v.abs()).sum::<f64>();
                Row {
                    b: r.rhs + 1e-7 * scale + r.coeff_err * scale,
                    a: r.a_x,
                }
            })
            .collect();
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
            let mut obj = vec![0.0; n];
            for (v, c) in f {
                obj[*v] = to_f(c);
            }
            let Some((a, b)) = self.lp_range(&cube.region.x, &lp_rows, &obj) else {
                return Refutation::Open(Vec::new());
            };
            let (Some(a), Some(b)) = (Rational::from_float(a), Rational::from_float(b)) else {
                return Refutation::Open(Vec::new());
            };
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
        PolyRegion {
            a: r.a.clone(),
            b: r.b.clone(),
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
        }
    }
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
