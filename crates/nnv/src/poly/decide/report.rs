//! The JSONL record of a decided leaf ([`PolyRegion`]): the region, its exact output map and
//! pattern, how it was decided, and the exactly checked witness of a certain one.
//!
//! Not for: deciding (the rest of `decide`); a record only writes down a [`Decision`].

use super::{to_f, Decider, Decision, Leaf, Status, TIMEOUT};
use crate::Region;
use serde::Serialize;
use std::collections::BTreeMap;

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
    /// The engine's point of the leaf (network coordinates, rounded to `f64`): a point of the
    /// relaxed unsafe set's piece, not a counterexample unless the region is certain. For
    /// verification-guided training: where the relaxation still meets the network's graph.
    pub engine_point: Vec<f64>,
    /// Seconds spent deciding: points, relaxations, Z3.
    pub decide_s: [f64; 3],
}

impl Decider<'_> {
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
            engine_point: r.witness_input.clone(),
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
