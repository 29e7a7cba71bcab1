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
//!
//! One module per step; a module uses only this one and those on its left below (`a ← b`: `b`
//! uses `a`), never a sibling the other way; this module runs the steps in order
//! ([`Decider::decide`]):
//!
//! ```text
//! rows  ←  points, questions  ←  refute  ←  oracle          report
//! ```
//!
//! | module | concept |
//! | --- | --- |
//! | `rows` | the leaf region's exact rows; the output map substituted into rows and polynomials |
//! | `points` | step (1): the exact check of a point and the cheap point search |
//! | `questions` | the exact questions for Z3 as `logic::ast` formulas |
//! | `refute` | step (2): relaxations on the region's own box, branch and bound |
//! | `oracle` | step (3): Z3 on the linear question, the open pieces, the whole region |
//! | `report` | the JSONL record of a decided leaf |

mod oracle;
mod points;
mod questions;
mod refute;
mod report;
mod rows;

pub use report::PolyRegion;
pub use rows::substitute_outputs;

use super::skeleton::Cube;
use super::tile::Tile;
use super::{PolyOptions, Prepared};
use crate::exact::ExactNetwork;
use crate::lp::LpSolver;
use crate::{Rational, Region};
use num_traits::ToPrimitive;
use points::Points;
use refute::Refutation;
use serde::Serialize;
use std::time::Instant;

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
        // (1) Points.
        let t = Instant::now();
        let (er, rows, scan) = match self.find_point(cube, leaf) {
            Points::Found((how, x, y)) => {
                d.time_points = t.elapsed().as_secs_f64();
                d.status = Status::Certain;
                d.how = how.into();
                d.witness = Some((x, y));
                return d;
            }
            Points::BadPattern(e) => {
                d.how = format!("bad pattern: {e}");
                return d;
            }
            Points::Scanned { er, rows, scan } => (er, rows, scan),
        };
        d.time_points = t.elapsed().as_secs_f64();
        if scan.empty == leaf.disjuncts.len() {
            d.status = Status::Refuted;
            d.how = "farkas".into();
            return d;
        }
        // A leaf thinner than f64 resolves (no ball of radius 1e-9 fits in its linear rows):
        // typically the float engine kept an exactly empty region of nearly tied outputs. The
        // exact linear question (Z3 in rationals) settles those; relaxation LPs cannot.
        let thin = scan.thickest < 1e-9;
        if thin
            && !scan.linear_nonempty
            && !self.opts.no_smt
            && self.thin_leaf_empty(cube, leaf, &er, &mut d)
        {
            d.status = Status::Refuted;
            d.how = "linear".into();
            return d;
        }
        // (2) Refutation by tighter relaxations on the region's box.
        let t = Instant::now();
        let refuted = self.refute(cube, leaf, &er, &rows);
        d.time_relax = t.elapsed().as_secs_f64();
        let pieces: Vec<(usize, Tile)> = match refuted {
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
        self.ask_z3(cube, leaf, &er, &pieces, thin, d)
    }
}
