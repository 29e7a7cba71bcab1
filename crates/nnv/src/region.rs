//! Leaf regions as streamed to the user (one JSON object per line with `--regions`).

use crate::Rational;
use num_traits::ToPrimitive;
use serde::Serialize;

/// Whether a region's witness passed the exact re-check.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RegionStatus {
    /// The exact rational witness satisfies the unsafe formula on the exact network.
    Certain,
    /// The float search found the region feasible but no witness passed the exact check.
    Uncertain,
}

/// A leaf star intersecting an unsafe disjunct: on `A x <= b` the network is `y = M x + c`.
#[derive(Clone, Debug, Serialize)]
pub struct Region {
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
    #[serde(rename = "M")]
    pub m: Vec<Vec<f64>>,
    pub c: Vec<f64>,
    pub witness_input: Vec<f64>,
    /// Exact witness as `"p/q"` strings (integers without `/`).
    pub witness_input_exact: Vec<String>,
    /// Exact network output at the exact witness, rounded to `f64`.
    pub witness_output: Vec<f64>,
    /// Index of the unsafe disjunct (conjunction of the unsafe set's DNF) it violates.
    pub disjunct: usize,
    pub status: RegionStatus,
    /// ReLU activation pattern of the leaf, one vector per network layer (empty for layers
    /// without ReLU, so usually the last one), one entry per neuron: 1 = active (`z >= 0`),
    /// 0 = inactive (`z <= 0`), where `z` is the neuron's pre-activation. Every ReLU neuron has a
    /// phase at a leaf, whether it was split or fixed by bounds. The exact region is the input
    /// box of the group intersected with these phase constraints; see
    /// [`crate::exact::region_constraints`] for its rows and the exact affine map.
    pub pattern: Vec<Vec<i8>>,
}

impl Region {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        polytope: (Vec<Vec<f64>>, Vec<f64>),
        m: &[f64],
        c: &[f64],
        n_in: usize,
        pattern: Vec<Vec<i8>>,
        x: &[Rational],
        y: &[Rational],
        disjunct: usize,
        status: RegionStatus,
    ) -> Region {
        Region {
            a: polytope.0,
            b: polytope.1,
            m: m.chunks(n_in.max(1)).map(|r| r.to_vec()).collect(),
            c: c.to_vec(),
            witness_input: x.iter().map(to_f64).collect(),
            witness_input_exact: x.iter().map(|r| r.to_string()).collect(),
            witness_output: y.iter().map(to_f64).collect(),
            disjunct,
            status,
            pattern,
        }
    }
}

/// Nearest `f64` of a rational (0 for zero, which `to_f64` handles too).
pub fn to_f64(r: &Rational) -> f64 {
    r.to_f64().unwrap_or(f64::NAN)
}

/// How a region line of either verifier was decided (`status`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordStatus {
    /// An exactly checked witness lies in the region.
    Certain,
    /// Neither a witness nor a refutation.
    Uncertain,
    /// Exactly shown to hold no counterexample (polynomial specifications only).
    Refuted,
}

/// A line of `dlguard verify --regions`, read back: the fields a consumer (replay, sampling)
/// needs, common to [`Region`] (linear specifications) and [`crate::poly::PolyRegion`]
/// (polynomial ones). Unknown fields are ignored; a missing field is an error.
///
/// The region is `{x : A x <= b}` (the `f64` entries read as exact rationals; these rows
/// include the input box and over-approximate the phase rows) intersected with the exact
/// activation region of `pattern` ([`crate::exact::in_pattern_region`]). A leaf that the run's
/// limit left undecided is written with empty `A` and `b` (`"polytope_omitted": true`): its
/// pattern determines it, and it has no witness to replay.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct RegionRecord {
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
    #[serde(rename = "M")]
    pub m: Vec<Vec<f64>>,
    pub c: Vec<f64>,
    pub pattern: Vec<Vec<i8>>,
    pub status: RecordStatus,
    /// `"p/q"` strings; absent or `null` when the region has no exact witness.
    #[serde(default)]
    pub witness_input_exact: Option<Vec<String>>,
}
