//! Feed-forward ReLU networks: a [`Network`] of dense affine layers, each optionally followed by
//! a ReLU, with forward passes in `f64`, in exact rationals and in outward-rounded intervals,
//! plus ONNX import ([`onnx::load`]) and export ([`onnx::save`]).
//!
//! Where floats enter: the network's *meaning* is the exact rational function given by its
//! weights ([`Layer::w_exact`]); weights read from ONNX are `f32`/`f64` numbers converted to
//! rationals without rounding, and normalisation layers are folded into the affine maps in exact
//! arithmetic. The `f64` copies ([`Layer::w`]) are nearest-rounded from the exact weights and
//! are only used for fast approximate passes; the interval pass encloses the exact function
//! (every rounding is directed outward, and inexact `f64` weights carry enclosures).

pub mod dyadic;
pub mod exact;
pub mod interval;
mod network;
pub mod onnx;
mod rational;

pub use exact::{to_rational, ExactVector};
pub use interval::Interval;
pub use network::{Layer, Network, NetworkError};

/// Exact rational numbers (the same type as `logic::ast::Rational`).
pub type Rational = num_rational::BigRational;
