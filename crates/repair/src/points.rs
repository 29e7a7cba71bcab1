//! Training points: inputs with the actions that are unsafe there.
//!
//! Two sources: points drawn in the specification's input box (so that the network learns
//! the unsafe set everywhere, not only where a round found it), and points at and around the
//! verifier's regions (the engine's point of every leaf, the exact witness of certain ones).
//! Only points where some action is unsafe are kept: elsewhere the property says nothing,
//! and the distillation loss keeps the network as it was.

use crate::labels::ActionLabeler;
use highway::rng::Pcg64;
use nnv::poly::formula::PolySpec;
use nnv::poly::{PolyOptions, Prepared};

/// An input and, per action, whether it is unsafe there (within the labeler's margin).
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub x: Vec<f64>,
    pub unsafe_actions: Vec<bool>,
}

/// Uniform draws in the input box, with each coordinate put on a bound or on 0 with some
/// probability: properties such as the paper's pin coordinates to exact values (a car
/// present or absent, an absent car's row zero), which uniform draws would never hit.
pub struct BoxSampler {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl BoxSampler {
    /// The box the verifier starts from (the precondition's bounds, propagated), rounded
    /// outward is not needed: a point outside it is labelled like any other.
    pub fn of_spec(spec: &PolySpec) -> Result<BoxSampler, String> {
        let d = PolyOptions::default();
        let prep = Prepared::new(spec.clone(), d.tangents, d.max_rows);
        let tile = prep
            .root_tile()
            .map_err(|e| e.to_string())?
            .ok_or("the precondition's input set is empty")?;
        Ok(BoxSampler {
            lo: tile.x.iter().map(|r| nnv::region::to_f64(&r.lo)).collect(),
            hi: tile.x.iter().map(|r| nnv::region::to_f64(&r.hi)).collect(),
        })
    }

    pub fn draw(&self, rng: &mut Pcg64) -> Vec<f64> {
        self.lo
            .iter()
            .zip(&self.hi)
            .map(|(&lo, &hi)| {
                let r = rng.next_f64();
                if lo >= hi || r < 0.15 {
                    lo
                } else if r < 0.3 {
                    hi
                } else if r < 0.45 && lo < 0.0 && 0.0 < hi {
                    0.0
                } else {
                    rng.uniform(lo, hi)
                }
            })
            .collect()
    }

    /// `x` with about half of its coordinates moved by up to `radius` (kept in the box); the
    /// others stay, so that coordinates pinned to exact values usually keep them.
    pub fn near(&self, x: &[f64], radius: f64, rng: &mut Pcg64) -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(i, &v)| {
                if self.lo[i] >= self.hi[i] || rng.next_f64() < 0.5 {
                    v
                } else {
                    (v + rng.uniform(-radius, radius)).clamp(self.lo[i], self.hi[i])
                }
            })
            .collect()
    }
}

/// Labels `x`; `None` when no action is unsafe there.
pub fn labelled(labeler: &ActionLabeler, x: Vec<f64>) -> Option<Point> {
    let u = labeler.unsafe_actions(&x);
    // Every action unsafe: nothing to push towards (the property is then violated whatever
    // the network does; the verifier will say so).
    if u.iter().any(|b| *b) && !u.iter().all(|b| *b) {
        Some(Point {
            x,
            unsafe_actions: u,
        })
    } else {
        None
    }
}

/// Up to `n` labelled points from `tries` draws in the box.
pub fn sample_box(
    labeler: &ActionLabeler,
    sampler: &BoxSampler,
    n: usize,
    rng: &mut Pcg64,
) -> Vec<Point> {
    let mut out = Vec::with_capacity(n);
    let tries = n.saturating_mul(200).max(1000);
    for _ in 0..tries {
        if out.len() >= n {
            break;
        }
        if let Some(p) = labelled(labeler, sampler.draw(rng)) {
            out.push(p);
        }
    }
    out
}

/// The region point itself and `k` points near it (radii from `radius` down to a tenth).
pub fn around(
    labeler: &ActionLabeler,
    sampler: &BoxSampler,
    x: &[f64],
    k: usize,
    radius: f64,
    rng: &mut Pcg64,
) -> Vec<Point> {
    let mut out: Vec<Point> = labelled(labeler, x.to_vec()).into_iter().collect();
    for i in 0..k {
        let r = radius * (1.0 - 0.9 * i as f64 / k.max(1) as f64);
        out.extend(labelled(labeler, sampler.near(x, r, rng)));
    }
    out
}
