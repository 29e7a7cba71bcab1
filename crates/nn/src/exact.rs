//! The exact forward pass: the network's rational function evaluated without rounding.
//!
//! The pass avoids per-operation gcd normalisation (the cost of `BigRational`) by working with
//! integer vectors over one common denominator ([`crate::rational`]): a layer's weights are
//! stored as integers over a common denominator once, so each layer costs one big-integer
//! multiply-add per weight and a single gcd reduction of the result vector. Not here: the
//! conversions between floats and rationals (`crate::rational`), the f64 pass (`Network`).

use crate::network::Network;
pub use crate::rational::{rational_to_f64_enclosure, to_rational, ExactVector, IntegerLayer};
use crate::Rational;
use num_bigint::BigInt;
use num_traits::{Signed, Zero};

impl Network {
    /// Exact forward pass (see [`forward`]).
    pub fn forward_exact(&self, x: &[Rational]) -> Vec<Rational> {
        forward(self, x)
    }
}

/// Exact forward pass of the network's rational function.
pub fn forward(net: &Network, x: &[Rational]) -> Vec<Rational> {
    forward_with_pattern(net, x).0
}

/// Exact forward pass that also returns the activation pattern: per layer, for a ReLU layer one
/// entry per neuron (1: pre-activation `>= 0`, so ties count as active; 0: negative), for a
/// linear layer an empty vector. One integer pass, so this costs no more than [`forward`].
pub fn forward_with_pattern(net: &Network, x: &[Rational]) -> (Vec<Rational>, Vec<Vec<i8>>) {
    assert_eq!(x.len(), net.input_dim(), "input dimension");
    forward_dyadic(net, x).unwrap_or_else(|| forward_bigint(net, x))
}

/// [`forward_with_pattern`] in 256-bit dyadic arithmetic ([`crate::dyadic`]); `None` when a
/// weight or input is not dyadic or a bit-length bound is exceeded.
fn forward_dyadic(net: &Network, x: &[Rational]) -> Option<(Vec<Rational>, Vec<Vec<i8>>)> {
    use crate::dyadic::{max_bits, DyadicVec};
    use ethnum::I256;
    let mut v = DyadicVec::from_rationals(x)?;
    v.normalise();
    let mut pattern = Vec::with_capacity(net.layers.len());
    for layer in &net.layers {
        let dl = layer.dyadic_form()?;
        let (mut z, exp) = dl.affine(
            layer.inputs,
            layer.outputs,
            &v.nums,
            1,
            v.exp,
            max_bits(&v.nums),
        )?;
        if layer.relu {
            let mut phases = Vec::with_capacity(layer.outputs);
            for y in &mut z {
                let active = !y.is_negative();
                phases.push(i8::from(active));
                if !active {
                    *y = I256::ZERO;
                }
            }
            pattern.push(phases);
        } else {
            pattern.push(Vec::new());
        }
        v = DyadicVec { nums: z, exp };
        v.normalise();
    }
    Some((v.to_rationals(), pattern))
}

/// [`forward_with_pattern`] in `BigInt` arithmetic (any rationals).
pub fn forward_bigint(net: &Network, x: &[Rational]) -> (Vec<Rational>, Vec<Vec<i8>>) {
    assert_eq!(x.len(), net.input_dim(), "input dimension");
    let mut v = ExactVector::from_rationals(x);
    let mut pattern = Vec::with_capacity(net.layers.len());
    for layer in &net.layers {
        let il = layer.integer_form();
        let n_in = layer.inputs;
        let scale_b = &il.w_den * &v.den;
        let mut nums = Vec::with_capacity(layer.outputs);
        let mut phases = Vec::with_capacity(if layer.relu { layer.outputs } else { 0 });
        for i in 0..layer.outputs {
            let row = &il.w[i * n_in..(i + 1) * n_in];
            let mut acc = BigInt::zero();
            for (w, xv) in row.iter().zip(&v.nums) {
                if !w.is_zero() && !xv.is_zero() {
                    acc += w * xv;
                }
            }
            let mut y = acc * &il.b_den + &il.b[i] * &scale_b;
            if layer.relu {
                // The common denominator is positive, so the numerator's sign is the value's.
                let active = !y.is_negative();
                phases.push(i8::from(active));
                if !active {
                    y = BigInt::zero();
                }
            }
            nums.push(y);
        }
        pattern.push(phases);
        v = ExactVector {
            nums,
            den: scale_b * &il.b_den,
        };
        v.reduce();
    }
    (v.to_rationals(), pattern)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Layer;
    use proptest::prelude::*;

    fn net(dims: &[usize], vals: &[f64]) -> Network {
        let mut it = vals.iter().cycle();
        let layers = dims
            .windows(2)
            .enumerate()
            .map(|(k, w)| {
                let ws = (0..w[0] * w[1]).map(|_| *it.next().unwrap()).collect();
                let bs = (0..w[1]).map(|_| *it.next().unwrap() / 4.0).collect();
                Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
            })
            .collect();
        Network::new(layers).unwrap()
    }

    proptest! {
        /// The dyadic fast path gives exactly the `BigInt` pass's outputs and pattern, on
        /// weights and inputs of very different magnitudes (as `f32` ONNX weights are).
        #[test]
        fn dyadic_pass_equals_bigint_pass(
            vals in proptest::collection::vec((-1000i32..1000, -30i32..4), 8..80),
            xs in proptest::collection::vec((-1000i32..1000, -40i32..2), 3),
            hidden in proptest::collection::vec(1usize..7, 1..4),
        ) {
            let vals: Vec<f64> = vals.iter().map(|&(m, e)| m as f64 * 2f64.powi(e)).collect();
            let mut dims = vec![3];
            dims.extend(hidden);
            dims.push(2);
            let n = net(&dims, &vals);
            let x: Vec<Rational> = xs
                .iter()
                .map(|&(m, e)| Rational::from_float(m as f64 * 2f64.powi(e)).unwrap())
                .collect();
            let fast = forward_dyadic(&n, &x);
            prop_assert!(fast.is_some(), "small dyadic values must take the fast path");
            prop_assert_eq!(fast.unwrap(), forward_bigint(&n, &x));
        }
    }

    #[test]
    fn non_dyadic_input_takes_the_bigint_path() {
        let n = net(
            &[2, 3, 1],
            &[0.5, -1.25, 2.0, 0.75, -0.5, 1.5, 1.0, -2.0, 0.25],
        );
        let x = vec![
            Rational::new(1.into(), 3.into()),
            Rational::new((-2).into(), 7.into()),
        ];
        assert!(forward_dyadic(&n, &x).is_none());
        assert_eq!(forward_with_pattern(&n, &x), forward_bigint(&n, &x));
        let y = forward(&n, &x);
        assert_eq!(y.len(), 1);
    }
}
