//! Exact star-set reachability (nnenum-style path enumeration) with a floating-point core
//! whose decisions are guarded.
//!
//! A star is a polytope `P` of inputs (an input box plus rows `a·x <= b` added by ReLU splits)
//! with an affine map `x -> M x + c` giving the current layer's pre-activations on `P`. A ReLU
//! neuron whose sign is constant on `P` is fixed; otherwise the star splits into the two halves,
//! so the leaves partition the input region into pieces on which the network is affine.
//!
//! One module per concept of the algorithm; a module uses only this one and those on its left
//! in the order below (`a ← b`: `b` uses `a`), never a sibling the other way:
//!
//! ```text
//! star, certified  ←  fix, bounds  ←  overapprox  ←  split  ←  leaf, falsify  ←  worker
//! ```
//!
//! | module | concept |
//! | --- | --- |
//! | `star` | the star: polytope, affine map with its error bounds, decided phases; composition |
//! | `certified` | the search's LPs: relaxed by `tolerance`, counted, answers certified exactly |
//! | `fix` | phase fixing by intervals, earlier LPs' multipliers (duals) or neuron LPs |
//! | `bounds` | float layer bounds: symbolic intervals, back-substitution, next-layer cache |
//! | `overapprox` | excluding disjuncts by those bounds, the rigorous re-check, split scores |
//! | `split` | choice of neuron or input to split, the ReLU split, box contraction |
//! | `leaf` | leaf LPs, witnesses and their exact check, reported region polytopes |
//! | `falsify` | simulations and gradient attack before the search |
//! | `worker` | the search loop: root, input-split recursion, explore, one step |
//!
//! This module holds what they share: the search's inputs ([`Search`]), its [`Mode`], its
//! counters ([`Progress`], [`LpKind`]) and the stop and counterexample flags.
//!
//! Where floating point enters, and why the answers stay sound (`Settings::certify` on, the
//! default, with an LP backend that returns multipliers such as the dense simplex): each module's
//! top comment says it for its own code, next to that code:
//! * `star`: the map `M x + c` is `f64` with a rigorous error bound `err` per neuron; split rows
//!   are widened by it, so a star's float polytope contains the exact region of its pattern.
//! * `certified`: an LP's "infeasible" prunes, and its optimum fixes a bound, only after its
//!   multipliers are checked exactly; with `certify=false` the answers are trusted up to the
//!   margin `tolerance`.
//! * `fix`: the interval margin `range_margin` covers the range's rounding for every
//!   `tolerance`; fixing by earlier multipliers (`dual_fix`) is checked exactly as an LP optimum.
//! * `bounds` and `overapprox`: the float over-approximation only proposes prunes; a rigorous
//!   re-check (every rounding bounded) decides; the next layer's cached bounds are rigorous.
//! * `split`: input splitting drops a half only where the certified over-approximation
//!   excludes every disjunct, and the halves cover the box.
//! * `leaf` and `falsify`: every counterexample is re-checked exactly (rational network and
//!   formula); a feasible leaf without a passing witness is `uncertain`.
//! * Input atoms over several inputs become float rows whose right-hand side is rounded up and
//!   widened by the coefficients' rounding error times the box magnitude (`query::groups`), so
//!   the float polytope contains the exact one.

// Index loops over parallel coefficient arrays read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

mod bounds;
mod certified;
mod exact_leaf;
mod falsify;
mod fix;
mod leaf;
mod overapprox;
mod split;
mod star;
mod worker;

pub use bounds::{split_weights, transposed_weights};

use crate::lp::LpSolver;
use crate::query::InputGroup;
use crate::region::Region;
use crate::settings::Settings;
use crate::Rational;
use nn::Network;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering::Relaxed};
use std::sync::Mutex;
use std::time::Instant;

/// Counters shared with a progress display.
#[derive(Debug, Default)]
pub struct Progress {
    pub branches: AtomicU64,
    pub open: AtomicI64,
    pub lps: AtomicU64,
    pub regions_certain: AtomicU64,
    pub regions_uncertain: AtomicU64,
    /// LP answers that would have pruned but whose certificate did not check exactly (the
    /// branch was kept instead).
    pub certificate_failures: AtomicU64,
    /// LPs per purpose, indexed by [`LpKind`].
    pub lps_by_kind: [AtomicU64; LpKind::COUNT],
    /// Time spent in LP solves (nanoseconds, all threads) and the sum of their row counts
    /// (for the mean LP size).
    pub lp_nanos: AtomicU64,
    pub lp_rows: AtomicU64,
    /// Stars that reached a leaf (every neuron decided), and subtrees closed (leaves, empty
    /// stars, stars with no unsafe disjunct reachable).
    pub leaves: AtomicU64,
    pub pruned: AtomicU64,
    /// The most split rows (ReLU phase constraints from splits) of any star so far.
    pub max_depth: AtomicU64,
    /// Stars that entered hidden/output layer `k` (`k` capped at 7).
    pub layer_entries: [AtomicU64; 8],
    /// Input groups whose search has started.
    pub groups_started: AtomicU64,
    /// Neurons decided by earlier LPs' multipliers instead of an LP (see `Settings::dual_pool`).
    pub dual_fixes: AtomicU64,
    /// Over-approximation LPs not solved because a known point of the star met every row
    /// (see `Settings::overapprox_point_skip`).
    pub lps_skipped: AtomicU64,
}

/// What an LP of the search is for (for the statistics in [`Progress::lps_by_kind`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LpKind {
    /// Feasibility of the input region.
    Root,
    /// Lower bound of a neuron (fix active or find a negative point).
    FixMin,
    /// Upper bound of a neuron.
    FixMax,
    /// Box contraction.
    Contract,
    /// Over-approximation with relaxed output rows.
    Overapprox,
    /// Leaf: the star meets an unsafe disjunct.
    Leaf,
    /// Leaf: a maximally interior witness.
    Interior,
}

impl LpKind {
    pub const COUNT: usize = 7;
    pub const ALL: [LpKind; LpKind::COUNT] = [
        LpKind::Root,
        LpKind::FixMin,
        LpKind::FixMax,
        LpKind::Contract,
        LpKind::Overapprox,
        LpKind::Leaf,
        LpKind::Interior,
    ];
}

/// What the search should produce.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Stop at the first certain counterexample.
    FirstCounterexample,
    /// Enumerate every leaf region containing an unsafe point.
    AllRegions,
}

/// Found counterexample (exact).
#[derive(Clone, Debug)]
pub struct Found {
    pub input: Vec<Rational>,
    pub output: Vec<Rational>,
}

/// The search over one input group ([`Search::run`]; its loop is in `worker`).
pub struct Search<'a> {
    pub net: &'a Network,
    pub group: &'a InputGroup,
    pub settings: &'a Settings,
    pub lp: &'a dyn LpSolver,
    pub mode: Mode,
    pub deadline: Option<Instant>,
    pub progress: &'a Progress,
    pub stop: &'a AtomicBool,
    pub timed_out: &'a AtomicBool,
    pub found: &'a Mutex<Option<Found>>,
    pub on_region: &'a (dyn Fn(Region) + Sync),
    /// Per layer: the weights split into positive and negative parts (row-major).
    pub split_weights: Vec<(Vec<f64>, Vec<f64>)>,
    /// Per layer: the weights transposed (column `j`, the weights out of input `j`, contiguous).
    pub weights_t: Vec<Vec<f64>>,
    /// Record the decisions for a proof certificate ([`crate::cert`]); [`Search::run`] then
    /// returns the group's proof tree.
    pub record: bool,
}

impl Search<'_> {
    /// The network's input dimension (the stars' polytopes live in it).
    fn n_in(&self) -> usize {
        self.net.input_dim()
    }

    /// Whether the search is to stop: another worker found what the mode asks for, or the
    /// deadline passed (which this records as a timeout).
    fn should_stop(&self) -> bool {
        if self.stop.load(Relaxed) {
            return true;
        }
        if let Some(d) = self.deadline {
            if Instant::now() >= d {
                self.timed_out.store(true, Relaxed);
                self.stop.store(true, Relaxed);
                return true;
            }
        }
        false
    }

    /// Keeps the first exactly checked counterexample; in first-counterexample mode it stops
    /// the search.
    fn record_found(&self, input: Vec<Rational>, output: Vec<Rational>) {
        let mut f = self.found.lock().expect("lock");
        if f.is_none() {
            *f = Some(Found { input, output });
        }
        if self.mode == Mode::FirstCounterexample {
            self.stop.store(true, Relaxed);
        }
    }
}
