//! Lazy enumeration of the unsafe set's consistent conjunctions on a tile (a small DPLL over the
//! propositional skeleton, without any DNF of the whole formula).
//!
//! On a tile, input-only atoms that interval bounds decide become constants. The search then
//! branches on the remaining input-only atoms (linear ones first), propagating forced (unit)
//! literals, and prunes a branch as soon as its input literals are infeasible: exactly, by
//! bound propagation, or by an LP over their relaxations. Branching on an atom puts the atom in
//! one child and its negation in the other, so the cubes of a tile are disjoint. When no
//! input-only atom is left, the residual formula mentions only mixed (input/output) atoms; its
//! small DNF is the cube's output disjunction, handed to one engine group together with the
//! cube's input polytope (the Mosaic "tile x output disjunction" pairing).

use super::formula::{Lit, Nnf};
use super::relax::RInterval;
use super::tile::{propagate, to_box, Bounds, Tile};
use super::Prepared;
use crate::lp::LpSolver;
use crate::spec::LinearAtom;

/// One input conjunction of a tile and the mixed conjunctions it is paired with.
#[derive(Clone, Debug)]
pub struct Cube {
    pub tile: usize,
    /// Input literals assigned on the way (each holds on the cube).
    pub lits: Vec<Lit>,
    /// Tightened box and form ranges.
    pub region: Tile,
    /// Linear rows over the inputs: relaxations of `lits` plus the tile's form bounds.
    pub input_rows: Vec<LinearAtom>,
    /// Mixed conjunctions (literals) and their relaxations.
    pub mixed: Vec<Vec<Lit>>,
    pub mixed_rows: Vec<Vec<LinearAtom>>,
    /// The unsafe set restricted to the cube (only mixed atoms left): what the exact decision
    /// checks, independent of how `mixed` was obtained.
    pub residual: Nnf,
}

/// Counters of the enumeration.
#[derive(Clone, Debug, Default)]
pub struct SkeletonStats {
    pub nodes: u64,
    pub lps: u64,
    pub pruned: u64,
}

/// The cubes of one tile.
pub fn cubes(
    prep: &Prepared,
    tile_index: usize,
    tile: &Tile,
    lp: &dyn LpSolver,
    dnf_limit: usize,
    stats: &mut SkeletonStats,
) -> Vec<Cube> {
    cubes_traced(prep, tile_index, tile, lp, dnf_limit, stats, false).0
}

/// What the enumeration did on a tile, recorded for a certificate's cover tree.
#[derive(Clone, Debug)]
pub enum Trace {
    /// `run` on `tile`: each unit-propagation round's new literals and the tile tightened by
    /// them (`None`: empty, which ends the branch), then `end`.
    Run {
        tile: Tile,
        rounds: Vec<(Vec<Lit>, Option<Tile>)>,
        end: RunEnd,
    },
    /// A branch literal whose tightening of `tile` (the parent's) was empty; `lits` with it.
    Empty { tile: Tile, lits: Vec<Lit> },
}

/// How a [`Trace::Run`] ended.
#[derive(Clone, Debug)]
pub enum RunEnd {
    /// The formula became false on the last tile.
    False,
    /// The last propagation round emptied the tile.
    Tightened,
    /// The LP over the literals' relaxations on the last tile is infeasible.
    Infeasible,
    /// On `atom`: the positive literal's branch, then the negative one's.
    Branch {
        atom: usize,
        pos: Box<Trace>,
        neg: Box<Trace>,
    },
    /// The cube of this index (in the tile's list).
    Cube(usize),
    /// The residual formula's DNF is empty (every conjunction contradictory).
    NoConjunction,
}

/// [`cubes`], with the [`Trace`] when `record`.
pub fn cubes_traced(
    prep: &Prepared,
    tile_index: usize,
    tile: &Tile,
    lp: &dyn LpSolver,
    dnf_limit: usize,
    stats: &mut SkeletonStats,
    record: bool,
) -> (Vec<Cube>, Option<Trace>) {
    let f = prep.spec.unsafe_set.simplify(&|l| prep.decided(l, tile));
    let mut out = Vec::new();
    let mut search = Search {
        prep,
        tile_index,
        lp,
        dnf_limit,
        stats,
        out: &mut out,
    };
    let trace = search.run(f, tile.clone(), Vec::new());
    (out, record.then_some(trace))
}

struct Search<'a> {
    prep: &'a Prepared,
    tile_index: usize,
    lp: &'a dyn LpSolver,
    dnf_limit: usize,
    stats: &'a mut SkeletonStats,
    out: &'a mut Vec<Cube>,
}

impl Search<'_> {
    fn run(&mut self, mut f: Nnf, mut tile: Tile, mut lits: Vec<Lit>) -> Trace {
        self.stats.nodes += 1;
        let entry = tile.clone();
        let mut rounds = Vec::new();
        let done = |rounds, end| Trace::Run {
            tile: entry.clone(),
            rounds,
            end,
        };
        // Unit propagation of forced input literals.
        loop {
            if f == Nnf::False {
                return done(rounds, RunEnd::False);
            }
            let units: Vec<Lit> = f
                .units()
                .into_iter()
                .filter(|l| !self.prep.spec.is_mixed(l.atom))
                .collect();
            if units.is_empty() {
                break;
            }
            let mut new = Vec::new();
            for u in &units {
                if !lits.contains(u) {
                    lits.push(*u);
                    new.push(*u);
                }
            }
            let Some(t) = self.tighten(&tile, &lits) else {
                self.stats.pruned += 1;
                rounds.push((new, None));
                return done(rounds, RunEnd::Tightened);
            };
            rounds.push((new, Some(t.clone())));
            tile = t;
            f = self.simplify(&f, &lits, &tile);
        }
        if !self.feasible(&tile, &lits) {
            self.stats.pruned += 1;
            return done(rounds, RunEnd::Infeasible);
        }
        let mut open = Vec::new();
        f.literals(&mut open);
        let next = open
            .iter()
            .filter(|l| !self.prep.spec.is_mixed(l.atom))
            .min_by_key(|l| (!self.prep.relaxed[l.atom].is_linear(), l.atom))
            .copied();
        match next {
            Some(l) => {
                let mut children = Vec::new();
                for positive in [true, false] {
                    let lit = Lit {
                        atom: l.atom,
                        positive,
                    };
                    let mut lits2 = lits.clone();
                    lits2.push(lit);
                    let Some(t) = self.tighten(&tile, &lits2) else {
                        self.stats.pruned += 1;
                        children.push(Trace::Empty {
                            tile: tile.clone(),
                            lits: lits2,
                        });
                        continue;
                    };
                    let g = self.simplify(&f, &lits2, &t);
                    children.push(self.run(g, t, lits2));
                }
                let neg = children.pop().expect("two");
                let pos = children.pop().expect("two");
                done(
                    rounds,
                    RunEnd::Branch {
                        atom: l.atom,
                        pos: Box::new(pos),
                        neg: Box::new(neg),
                    },
                )
            }
            None => {
                let before = self.out.len();
                self.emit(f, tile, lits);
                let end = match self.out.len() > before {
                    true => RunEnd::Cube(before),
                    false => RunEnd::NoConjunction,
                };
                done(rounds, end)
            }
        }
    }

    fn simplify(&self, f: &Nnf, lits: &[Lit], tile: &Tile) -> Nnf {
        f.simplify(&|l: Lit| {
            if let Some(a) = lits.iter().find(|a| a.atom == l.atom) {
                return Some(a.positive == l.positive);
            }
            self.prep.decided(l, tile)
        })
    }

    /// Bound propagation with the linear literals; `None` if empty.
    fn tighten(&self, tile: &Tile, lits: &[Lit]) -> Option<Tile> {
        let rows: Vec<LinearAtom> = lits
            .iter()
            .filter(|l| self.prep.relaxed[l.atom].is_linear())
            .flat_map(|l| self.prep.relax_lit(*l, tile))
            .collect();
        let refs: Vec<&LinearAtom> = rows.iter().collect();
        super::tile::tighten(tile.clone(), &self.prep.forms, &refs)
    }

    /// LP feasibility of all input literals' relaxations (float, pruning only with a margin).
    fn feasible(&mut self, tile: &Tile, lits: &[Lit]) -> bool {
        let mut rows: Vec<LinearAtom> = lits
            .iter()
            .filter(|l| !self.prep.relaxed[l.atom].is_linear())
            .flat_map(|l| self.prep.relax_lit(*l, tile))
            .collect();
        if rows.is_empty() {
            return true;
        }
        rows.extend(tile.form_rows(&self.prep.forms));
        rows.extend(
            lits.iter()
                .filter(|l| self.prep.relaxed[l.atom].is_linear())
                .flat_map(|l| self.prep.relax_lit(*l, tile)),
        );
        self.stats.lps += 1;
        !lp_infeasible(self.lp, &tile.x, &rows, self.prep.spec.n_inputs())
    }

    fn emit(&mut self, f: Nnf, tile: Tile, lits: Vec<Lit>) {
        let Some(mixed) = f.dnf(self.dnf_limit) else {
            // Too many output conjunctions: keep the whole residual as one group per
            // conjunction anyway would explode; fall back to the trivially true disjunction
            // (an over-approximation: the exact decision still uses the real formula).
            self.push(tile, lits, vec![Vec::new()], f);
            return;
        };
        if mixed.is_empty() {
            return;
        }
        self.push(tile, lits, mixed, f);
    }

    fn push(&mut self, tile: Tile, lits: Vec<Lit>, mixed: Vec<Vec<Lit>>, residual: Nnf) {
        let mut input_rows: Vec<LinearAtom> = Vec::new();
        for l in &lits {
            for r in self.prep.relax_lit(*l, &tile) {
                if !input_rows.contains(&r) {
                    input_rows.push(r);
                }
            }
        }
        for r in tile.form_rows(&self.prep.forms) {
            if !input_rows.contains(&r) {
                input_rows.push(r);
            }
        }
        let mixed_rows = mixed
            .iter()
            .map(|c| {
                c.iter()
                    .flat_map(|l| self.prep.relax_lit(*l, &tile))
                    .collect()
            })
            .collect();
        self.out.push(Cube {
            tile: self.tile_index,
            lits,
            region: tile,
            input_rows,
            mixed,
            mixed_rows,
            residual,
        });
    }
}

/// Whether input rows are infeasible on a box: a float LP finds a Farkas ray, and only an exact
/// rational check of it against the exact rows prunes (see [`super::exact_lp`]); when the check
/// fails the branch is kept.
pub fn lp_infeasible(lp: &dyn LpSolver, x: &[RInterval], rows: &[LinearAtom], n_in: usize) -> bool {
    super::exact_lp::check_infeasible(lp, x, rows, n_in) == super::exact_lp::Feasibility::Infeasible
}

/// Root bounds from the unsafe set's forced linear input literals (`None`: they are
/// contradictory, the unsafe set is empty).
pub fn root_bounds(prep: &Prepared) -> Option<Bounds> {
    let n = prep.spec.n_inputs();
    let mut b: Bounds = vec![(None, None); n];
    let units: Vec<LinearAtom> = prep
        .spec
        .unsafe_set
        .units()
        .into_iter()
        .filter(|l| !prep.spec.is_mixed(l.atom) && prep.relaxed[l.atom].is_linear())
        .flat_map(|l| {
            let a = prep.spec.literal(l);
            a.poly.as_linear(n).map(|expr| LinearAtom {
                expr,
                rel: if a.strict {
                    crate::spec::Rel::Lt
                } else {
                    crate::spec::Rel::Le
                },
            })
        })
        .collect();
    let refs: Vec<&LinearAtom> = units.iter().collect();
    propagate(&mut b, &refs, 6).then_some(b)
}

/// The unbounded input, if any.
pub fn unbounded(b: &Bounds) -> Option<(usize, &'static str)> {
    to_box(b).err()
}
