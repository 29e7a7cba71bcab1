//! Exact (rational) description of a leaf region from its ReLU activation pattern.
//!
//! A leaf of the search fixes the phase of every ReLU neuron ([`crate::Region::pattern`]). On the
//! set of inputs where the pre-activations have those signs, the network is the affine map
//! `y = M x + c` obtained by composing the layers with the inactive neurons' outputs replaced by
//! 0. This module computes that map and the phase rows exactly from the network's exact weights
//! (no floating point at all), so a caller can rebuild a streamed region in rationals: the exact
//! region is the group's input polytope intersected with [`ExactRegion::rows`].
//!
//! The arithmetic keeps each layer's map as integer numerators over one common denominator (as
//! `nn::exact` does for the forward pass), so a region costs one big-integer multiply-add per
//! weight and input column and a single gcd reduction per layer.

use crate::Rational;
use ethnum::I256;
use nn::dyadic::{self, common_twos, max_bits, DyadicLayer};
use nn::exact::ExactVector;
use nn::Network;
use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, Zero};

/// The exact phase rows and affine output map of one activation pattern.
#[derive(Clone, Debug, PartialEq)]
pub struct ExactRegion {
    /// Phase rows `a · x <= b` over the input, one per ReLU neuron in layer/neuron order:
    /// `-z(x) <= 0` for an active neuron, `z(x) <= 0` for an inactive one, where `z` is its
    /// pre-activation under the pattern (each row scaled by a positive factor to integers).
    pub rows: Vec<(Vec<Rational>, Rational)>,
    /// `(layer, neuron)` of each row.
    pub origin: Vec<(usize, usize)>,
    /// Output map rows (`n_out x n_in`): on the region, `y = m x + c`.
    pub m: Vec<Vec<Rational>>,
    pub c: Vec<Rational>,
    /// The activation pattern the region was built from.
    pub pattern: Vec<Vec<i8>>,
}

impl ExactRegion {
    /// True if `x` satisfies every phase row exactly.
    pub fn contains(&self, x: &[Rational]) -> bool {
        self.rows.iter().all(|(a, b)| dot(a, x) <= *b)
    }

    /// `m x + c` (the network output at `x` when `x` is in the region).
    pub fn output(&self, x: &[Rational]) -> Vec<Rational> {
        self.m
            .iter()
            .zip(&self.c)
            .map(|(row, c)| dot(row, x) + c)
            .collect()
    }
}

fn dot(a: &[Rational], x: &[Rational]) -> Rational {
    a.iter()
        .zip(x)
        .filter(|(p, _)| !p.is_zero())
        .map(|(p, q)| p * q)
        .sum()
}

/// A pattern that does not fit the network.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum PatternError {
    #[error("the pattern has {got} layers but the network has {expected}")]
    Layers { expected: usize, got: usize },
    #[error(
        "layer {layer} of the pattern has {got} entries but the layer has {expected} ReLU neurons"
    )]
    Neurons {
        layer: usize,
        expected: usize,
        got: usize,
    },
    #[error("pattern entry ({layer}, {neuron}) is {value}, expected 0 (inactive) or 1 (active)")]
    Value {
        layer: usize,
        neuron: usize,
        value: i8,
    },
}

/// A layer's exact weights as integers over common denominators.
#[derive(Clone, Debug)]
struct IntLayer {
    inputs: usize,
    outputs: usize,
    relu: bool,
    w: Vec<BigInt>,
    w_den: BigInt,
    b: Vec<BigInt>,
    b_den: BigInt,
}

/// The network's exact weights prepared for many [`ExactNetwork::region`] calls.
#[derive(Clone, Debug)]
pub struct ExactNetwork {
    n_in: usize,
    layers: Vec<IntLayer>,
    /// The weights as dyadics for the fast path (`None` when some weight is not dyadic).
    dyadic: Option<Vec<DyadicLayer>>,
}

impl ExactNetwork {
    pub fn new(net: &Network) -> ExactNetwork {
        let layers = net
            .layers
            .iter()
            .map(|l| {
                let w = ExactVector::from_rationals(&l.w_exact);
                let b = ExactVector::from_rationals(&l.b_exact);
                IntLayer {
                    inputs: l.inputs,
                    outputs: l.outputs,
                    relu: l.relu,
                    w: w.nums,
                    w_den: w.den,
                    b: b.nums,
                    b_den: b.den,
                }
            })
            .collect();
        let dyadic = net
            .layers
            .iter()
            .map(|l| l.dyadic_form().cloned())
            .collect();
        ExactNetwork {
            n_in: net.input_dim(),
            layers,
            dyadic,
        }
    }

    fn check(&self, pattern: &[Vec<i8>]) -> Result<(), PatternError> {
        let n = self.layers.len();
        // The trailing entry of a non-ReLU output layer may be left out.
        let trailing_optional = !self.layers[n - 1].relu;
        if pattern.len() != n && !(trailing_optional && pattern.len() + 1 == n) {
            return Err(PatternError::Layers {
                expected: n,
                got: pattern.len(),
            });
        }
        for (k, l) in self.layers.iter().enumerate() {
            let entries = pattern.get(k).map(Vec::as_slice).unwrap_or(&[]);
            let expected = if l.relu { l.outputs } else { 0 };
            if entries.len() != expected {
                return Err(PatternError::Neurons {
                    layer: k,
                    expected,
                    got: entries.len(),
                });
            }
            if let Some((i, &v)) = entries.iter().enumerate().find(|(_, &v)| v != 0 && v != 1) {
                return Err(PatternError::Value {
                    layer: k,
                    neuron: i,
                    value: v,
                });
            }
        }
        Ok(())
    }

    /// The exact phase rows and output map of `pattern` (see [`crate::Region::pattern`]).
    pub fn region(&self, pattern: &[Vec<i8>]) -> Result<ExactRegion, PatternError> {
        self.check(pattern)?;
        Ok(self
            .region_dyadic(pattern)
            .unwrap_or_else(|| self.region_bigint(pattern)))
    }

    /// [`ExactNetwork::region`] in 256-bit dyadic arithmetic (no gcd, no allocation per
    /// product); `None` when a weight is not dyadic or a bit-length bound is exceeded (see
    /// [`nn::dyadic`]). Rows are divided by their common power of two only.
    fn region_dyadic(&self, pattern: &[Vec<i8>]) -> Option<ExactRegion> {
        let dyadic = self.dyadic.as_ref()?;
        let n = self.n_in;
        let s = n + 1;
        let mut map = vec![I256::ZERO; n * s];
        for j in 0..n {
            map[j * s + j] = I256::ONE;
        }
        let mut exp = 0u32;
        let mut rows = Vec::new();
        let mut origin = Vec::new();
        for (k, (l, dl)) in self.layers.iter().zip(dyadic).enumerate() {
            let (mut next, e) = dl.affine(l.inputs, l.outputs, &map, s, exp, max_bits(&map))?;
            if l.relu {
                for o in 0..l.outputs {
                    let z = &mut next[o * s..(o + 1) * s];
                    let active = pattern[k][o] == 1;
                    let shift = common_twos(z).min(255);
                    let sign = if active { -1 } else { 1 };
                    let q =
                        |v: &I256| Rational::from_integer(dyadic::to_bigint(&(*v >> shift)) * sign);
                    // sign * (a x + c) <= 0  <=>  sign * a x <= -sign * c.
                    rows.push((z[..n].iter().map(q).collect(), -q(&z[n])));
                    origin.push((k, o));
                    if !active {
                        z.iter_mut().for_each(|v| *v = I256::ZERO);
                    }
                }
            }
            let shift = common_twos(&next).min(e);
            if shift > 0 {
                next.iter_mut().for_each(|v| *v >>= shift);
            }
            exp = e - shift;
            map = next;
        }
        let n_out = self.layers.last().map(|l| l.outputs).unwrap_or(0);
        let q = |v: &I256| dyadic::to_rational(v, exp);
        Some(ExactRegion {
            pattern: pattern.to_vec(),
            rows,
            origin,
            m: (0..n_out)
                .map(|o| map[o * s..o * s + n].iter().map(q).collect())
                .collect(),
            c: (0..n_out).map(|o| q(&map[o * s + n])).collect(),
        })
    }

    /// [`ExactNetwork::region`] in `BigInt` arithmetic (any rational weights): the fallback of
    /// the dyadic path, public as its reference (tests and the `exact_pass` benchmark).
    pub fn region_bigint(&self, pattern: &[Vec<i8>]) -> ExactRegion {
        let n = self.n_in;
        let s = n + 1;
        // Current map: rows of `s` integer numerators (input coefficients, constant) over `den`;
        // starts as the identity on the input.
        let mut map: Vec<BigInt> = vec![BigInt::zero(); n * s];
        for j in 0..n {
            map[j * s + j] = BigInt::one();
        }
        let mut den = BigInt::one();
        let mut rows = Vec::new();
        let mut origin = Vec::new();
        for (k, l) in self.layers.iter().enumerate() {
            let mut next = vec![BigInt::zero(); l.outputs * s];
            let b_scale = &l.w_den * &den;
            for o in 0..l.outputs {
                let out = &mut next[o * s..(o + 1) * s];
                for (i, w) in l.w[o * l.inputs..(o + 1) * l.inputs].iter().enumerate() {
                    if w.is_zero() {
                        continue;
                    }
                    for (t, v) in map[i * s..(i + 1) * s].iter().enumerate() {
                        if !v.is_zero() {
                            out[t] += w * v;
                        }
                    }
                }
                for v in out.iter_mut() {
                    *v *= &l.b_den;
                }
                out[n] += &l.b[o] * &b_scale;
            }
            den = b_scale * &l.b_den;
            if l.relu {
                for o in 0..l.outputs {
                    let z = &mut next[o * s..(o + 1) * s];
                    let active = pattern[k][o] == 1;
                    rows.push(phase_row(z, n, active));
                    origin.push((k, o));
                    if !active {
                        z.iter_mut().for_each(|v| *v = BigInt::zero());
                    }
                }
            }
            reduce(&mut next, &mut den);
            map = next;
        }
        let n_out = self.layers.last().map(|l| l.outputs).unwrap_or(0);
        let q = |v: &BigInt| Rational::new(v.clone(), den.clone());
        ExactRegion {
            pattern: pattern.to_vec(),
            rows,
            origin,
            m: (0..n_out)
                .map(|o| map[o * s..o * s + n].iter().map(q).collect())
                .collect(),
            c: (0..n_out).map(|o| q(&map[o * s + n])).collect(),
        }
    }
}

/// The row `-z <= 0` (active) or `z <= 0` (inactive) for `z = (num · x + num_c) / den`, divided
/// by the positive `den` and the gcd of its entries.
fn phase_row(z: &[BigInt], n: usize, active: bool) -> (Vec<Rational>, Rational) {
    let g = z
        .iter()
        .filter(|v| !v.is_zero())
        .fold(BigInt::zero(), |g, v| g.gcd(v));
    let g = if g.is_zero() { BigInt::one() } else { g };
    let sign = if active {
        -BigInt::one()
    } else {
        BigInt::one()
    };
    let a = z[..n]
        .iter()
        .map(|v| Rational::from_integer(&sign * v / &g))
        .collect();
    // sign * (a x + c) <= 0  <=>  sign * a x <= -sign * c.
    let b = Rational::from_integer(-(&sign * &z[n]) / &g);
    (a, b)
}

/// Divides all numerators and the (positive) denominator by their gcd.
fn reduce(nums: &mut [BigInt], den: &mut BigInt) {
    let mut g = den.clone();
    for v in nums.iter() {
        if g.is_one() {
            return;
        }
        if !v.is_zero() {
            g = g.gcd(v);
        }
    }
    if !g.is_one() && g.is_positive() {
        for v in nums.iter_mut() {
            *v = &*v / &g;
        }
        *den = &*den / &g;
    }
}

/// The exact phase rows and output map of an activation pattern (builds an [`ExactNetwork`];
/// keep one of those for many regions of the same network).
pub fn region_constraints(net: &Network, pattern: &[Vec<i8>]) -> Result<ExactRegion, PatternError> {
    ExactNetwork::new(net).region(pattern)
}

/// The activation pattern of the exact network at `x` (ties `z = 0` count as active), in the
/// layout of [`crate::Region::pattern`].
pub fn pattern_at(net: &Network, x: &[Rational]) -> Vec<Vec<i8>> {
    nn::exact::forward_with_pattern(net, x).1
}

/// `at` (a full pattern from [`nn::exact::forward_with_pattern`]) is `pattern`, which may leave
/// out the trailing entry of a linear output layer.
pub fn same_pattern(at: &[Vec<i8>], pattern: &[Vec<i8>]) -> bool {
    at.len() >= pattern.len()
        && at[..pattern.len()] == *pattern
        && at[pattern.len()..].iter().all(Vec::is_empty)
}

/// Whether `x` lies, exactly, in the closed activation region of `pattern`: the exact pattern at
/// `x` is `pattern`, or (a tie `z = 0` read the other way) `x` satisfies the region's exact
/// phase rows.
pub fn in_pattern_region(
    net: &Network,
    pattern: &[Vec<i8>],
    x: &[Rational],
) -> Result<bool, PatternError> {
    let (_, at) = nn::exact::forward_with_pattern(net, x);
    if same_pattern(&at, pattern) {
        return Ok(true);
    }
    Ok(region_constraints(net, pattern)?.contains(x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nn::Layer;
    use proptest::prelude::*;

    fn net_from(dims: &[usize], vals: &[i32]) -> Network {
        let mut it = vals.iter().cycle();
        let layers = dims
            .windows(2)
            .enumerate()
            .map(|(k, w)| {
                let ws = (0..w[0] * w[1])
                    .map(|_| *it.next().unwrap() as f64 / 16.0)
                    .collect();
                let bs = (0..w[1])
                    .map(|_| *it.next().unwrap() as f64 / 32.0)
                    .collect();
                Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
            })
            .collect();
        Network::new(layers).unwrap()
    }

    /// A network from 3 inputs through the `hidden` ReLU layers to 2 outputs.
    fn net_3_to_2(hidden: &[usize], vals: &[i32]) -> Network {
        let mut dims = vec![3];
        dims.extend_from_slice(hidden);
        dims.push(2);
        net_from(&dims, vals)
    }

    /// Independent oracle: the pattern by per-neuron rational dot products.
    fn pattern_at_by_rationals(net: &Network, x: &[Rational]) -> Vec<Vec<i8>> {
        let mut v = x.to_vec();
        let mut out = Vec::with_capacity(net.layers.len());
        for l in &net.layers {
            let z: Vec<Rational> = (0..l.outputs)
                .map(|o| dot(&l.w_exact[o * l.inputs..(o + 1) * l.inputs], &v) + &l.b_exact[o])
                .collect();
            if l.relu {
                out.push(z.iter().map(|z| i8::from(!z.is_negative())).collect());
                v = z
                    .into_iter()
                    .map(|z| if z.is_negative() { Rational::zero() } else { z })
                    .collect();
            } else {
                out.push(Vec::new());
                v = z;
            }
        }
        out
    }

    proptest! {
        /// At any exact point, the region of the point's own pattern contains it and its map
        /// gives the exact network output.
        #[test]
        fn region_of_point_pattern_reproduces_network(
            vals in proptest::collection::vec(-40i32..40, 8..64),
            xs in proptest::collection::vec(-64i32..64, 3),
            hidden in proptest::collection::vec(1usize..6, 1..4),
        ) {
            let net = net_3_to_2(&hidden, &vals);
            let x: Vec<Rational> = xs.iter().map(|&v| Rational::new(v.into(), 16.into())).collect();
            let pattern = pattern_at(&net, &x);
            let r = region_constraints(&net, &pattern).unwrap();
            prop_assert_eq!(r.rows.len(), net.relu_count());
            prop_assert!(r.contains(&x));
            prop_assert_eq!(r.output(&x), net.forward_exact(&x));
        }

        /// The integer forward pass's pattern equals the rational oracle's, ties included
        /// (inputs on a coarse grid hit `z = 0` often).
        #[test]
        fn integer_pattern_matches_rational_oracle(
            vals in proptest::collection::vec(-4i32..4, 8..64),
            xs in proptest::collection::vec(-4i32..4, 3),
            hidden in proptest::collection::vec(1usize..6, 1..4),
        ) {
            let net = net_3_to_2(&hidden, &vals);
            let x: Vec<Rational> = xs.iter().map(|&v| Rational::new(v.into(), 2.into())).collect();
            prop_assert_eq!(pattern_at(&net, &x), pattern_at_by_rationals(&net, &x));
        }

        /// The dyadic fast path and the `BigInt` path give the same region: equal output maps,
        /// and each phase row equal up to a positive factor.
        #[test]
        fn dyadic_region_equals_bigint_region(
            vals in proptest::collection::vec(-40i32..40, 8..64),
            bits in proptest::collection::vec(0u8..3, 0..8),
            hidden in proptest::collection::vec(1usize..6, 1..4),
        ) {
            let net = net_3_to_2(&hidden, &vals);
            let en = ExactNetwork::new(&net);
            let mut bit = bits.iter().cycle();
            let pattern: Vec<Vec<i8>> = net
                .layers
                .iter()
                .map(|l| {
                    if l.relu {
                        (0..l.outputs).map(|_| i8::from(*bit.next().unwrap_or(&1) > 0)).collect()
                    } else {
                        Vec::new()
                    }
                })
                .collect();
            let fast = en.region_dyadic(&pattern).expect("dyadic weights");
            let slow = en.region_bigint(&pattern);
            prop_assert_eq!(&fast.m, &slow.m);
            prop_assert_eq!(&fast.c, &slow.c);
            prop_assert_eq!(&fast.origin, &slow.origin);
            for ((fa, fb), (sa, sb)) in fast.rows.iter().zip(&slow.rows) {
                let f: Vec<&Rational> = fa.iter().chain(std::iter::once(fb)).collect();
                let g: Vec<&Rational> = sa.iter().chain(std::iter::once(sb)).collect();
                let k = f.iter().zip(&g).find(|(p, _)| !p.is_zero()).map(|(p, q)| (*q).clone() / (*p).clone());
                match k {
                    None => prop_assert!(g.iter().all(|v| v.is_zero())),
                    Some(k) => {
                        prop_assert!(k.is_positive());
                        for (p, q) in f.iter().zip(&g) {
                            prop_assert_eq!((*p).clone() * &k, (*q).clone());
                        }
                    }
                }
            }
        }

        /// Flipping one phase excludes points where that neuron's pre-activation is nonzero.
        #[test]
        fn flipped_phase_excludes_point(
            vals in proptest::collection::vec(-40i32..40, 8..64),
            xs in proptest::collection::vec(-64i32..64, 3),
            flip in 0usize..100,
        ) {
            let net = net_from(&[3, 4, 3, 2], &vals);
            let x: Vec<Rational> = xs.iter().map(|&v| Rational::new(v.into(), 16.into())).collect();
            let mut pattern = pattern_at(&net, &x);
            let r = region_constraints(&net, &pattern).unwrap();
            let k = flip % r.rows.len();
            let (a, b) = &r.rows[k];
            let strict = dot(a, &x) < *b;
            let (layer, neuron) = r.origin[k];
            pattern[layer][neuron] = 1 - pattern[layer][neuron];
            let flipped = region_constraints(&net, &pattern).unwrap();
            // The flipped neuron's row is the negation of the original on the same prefix.
            prop_assert_eq!(flipped.contains(&x), !strict);
        }
    }

    #[test]
    fn bad_patterns_are_errors() {
        let net = net_from(&[2, 3, 1], &[1, -2, 3, 5, -7, 2]);
        assert!(region_constraints(&net, &[vec![1, 0, 1], vec![]]).is_ok());
        assert!(region_constraints(&net, &[vec![1, 0, 1]]).is_ok());
        assert_eq!(
            region_constraints(&net, &[vec![1, 0]]),
            Err(PatternError::Neurons {
                layer: 0,
                expected: 3,
                got: 2
            })
        );
        assert_eq!(
            region_constraints(&net, &[vec![1, 2, 0]]),
            Err(PatternError::Value {
                layer: 0,
                neuron: 1,
                value: 2
            })
        );
        assert!(matches!(
            region_constraints(&net, &[]),
            Err(PatternError::Layers { .. })
        ));
    }
}
