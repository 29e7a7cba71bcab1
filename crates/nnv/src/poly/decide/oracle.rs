//! Step (3), Z3 (`qfnra-nlsat`) with the per-region budget `smt_timeout`: the exact linear
//! question (relaxed rows, exact phase rows and output map) first, then the pieces the
//! branch and bound left open one by one (smaller boxes, one output conjunction each), then the
//! whole region's exact formula with what is left of the budget. A model makes the region
//! `certain` only after the full exact check; `unsat` on exact rationals refutes it.
//!
//! Not for: building the formulas (`questions`), nor the cheaper steps before it.

use super::questions::{and_all, atom_formula, box_formulas, linear_to_poly};
use super::refute::Refutation;
use super::rows::substitute_outputs;
use super::{Decider, Decision, Leaf, Status};
use crate::exact::ExactRegion;
use crate::poly::formula::Lit;
use crate::poly::skeleton::Cube;
use crate::poly::tile::Tile;
use crate::spec::Rel;
use crate::Rational;
use logic::ast::Formula as LFormula;
use std::time::{Duration, Instant};

/// Most open branch-and-bound pieces sent to Z3 one by one (more: the whole region at once).
const MAX_SMT_PIECES: usize = 16;

impl Decider<'_> {
    /// The thin leaf's exact linear question on a short first try: true when Z3 finds it
    /// empty. Records the call and its time in `d`.
    pub(super) fn thin_leaf_empty(
        &self,
        cube: &Cube,
        leaf: &Leaf,
        er: &ExactRegion,
        d: &mut Decision,
    ) -> bool {
        let t = Instant::now();
        d.smt_called = true;
        // A short first try: on a non-empty thin leaf nlsat may spend the whole budget on
        // this linear question (measured: 10 s `unknown`), which the later steps need.
        let opts = smt::QueryOptions {
            timeout: Some(self.opts.smt_timeout / 10),
        };
        let (linear, _) = self.linear_formula(cube, leaf, er);
        let empty = matches!(smt::Z3Oracle::new().satisfiable(&linear, &opts), Ok(None));
        d.time_smt = t.elapsed().as_secs_f64();
        empty
    }

    /// Step (3) on a leaf that the earlier steps left undecided (`pieces`: the open pieces of
    /// the branch and bound; `thin`: the linear question was already asked, see
    /// [`Decider::thin_leaf_empty`]).
    pub(super) fn ask_z3(
        &self,
        cube: &Cube,
        leaf: &Leaf,
        er: &ExactRegion,
        pieces: &[(usize, Tile)],
        thin: bool,
        mut d: Decision,
    ) -> Decision {
        // The clock includes the thin-leaf linear check above (one budget, one time).
        let t = Instant::now()
            .checked_sub(std::time::Duration::from_secs_f64(d.time_smt))
            .unwrap_or_else(Instant::now);
        d.smt_called = true;
        let opts = smt::QueryOptions {
            timeout: Some(self.opts.smt_timeout),
        };
        let (linear, _) = self.linear_formula(cube, leaf, er);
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
            match self.smt_pieces(cube, er, pieces) {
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
        self.smt_region(cube, er, left, &mut d);
        d.time_smt = t.elapsed().as_secs_f64();
        d
    }

    /// Z3 on the whole region's exact formula within `left`: refuted on `unsat`, certain on a
    /// rational model that passes the exact check; otherwise `d.how` says why not.
    fn smt_region(&self, cube: &Cube, er: &ExactRegion, left: Duration, d: &mut Decision) {
        let opts = smt::QueryOptions {
            timeout: Some(left),
        };
        let (formula, names) = self.smt_formula(cube, er);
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
                    match self.check_point(cube, er, &x) {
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
            box_formulas(&names, &piece.x, &mut conj);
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
}
