//! Outward-rounded `f64` intervals and the interval forward pass.
//!
//! Each floating-point result is computed with round-to-nearest and then widened by one ulp in
//! the outward direction (`next_down` / `next_up`), which encloses the exact real result because
//! round-to-nearest is off by at most half an ulp.

use crate::network::Network;

/// A closed interval `[lo, hi]` of reals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub fn new(lo: f64, hi: f64) -> Interval {
        Interval { lo, hi }
    }

    pub fn point(x: f64) -> Interval {
        Interval { lo: x, hi: x }
    }

    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    pub fn relu(self) -> Interval {
        Interval {
            lo: self.lo.max(0.0),
            hi: self.hi.max(0.0),
        }
    }
}

/// Outward-rounded sum.
impl std::ops::Add for Interval {
    type Output = Interval;
    fn add(self, o: Interval) -> Interval {
        Interval {
            lo: down(self.lo + o.lo),
            hi: up(self.hi + o.hi),
        }
    }
}

/// Outward-rounded product.
impl std::ops::Mul for Interval {
    type Output = Interval;
    fn mul(self, o: Interval) -> Interval {
        let c = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Interval {
            lo: down(lo),
            hi: up(hi),
        }
    }
}

/// One ulp below, unless the value is exactly representable zero (products/sums of which are exact).
pub fn down(x: f64) -> f64 {
    if x == 0.0 {
        // A rounded result of 0 may hide a tiny negative exact value (underflow): widen.
        -f64::from_bits(1)
    } else {
        x.next_down()
    }
}

pub fn up(x: f64) -> f64 {
    if x == 0.0 {
        f64::from_bits(1)
    } else {
        x.next_up()
    }
}

/// Interval forward pass enclosing the exact network over the input box.
pub fn forward(net: &Network, x: &[Interval]) -> Vec<Interval> {
    assert_eq!(x.len(), net.input_dim(), "input dimension");
    let mut v = x.to_vec();
    for layer in &net.layers {
        let mut out = Vec::with_capacity(layer.outputs);
        for i in 0..layer.outputs {
            let (bias, weights): (Interval, Vec<Interval>) = match &layer.enclosure {
                None => (
                    Interval::point(layer.b[i]),
                    layer.row(i).iter().map(|&w| Interval::point(w)).collect(),
                ),
                Some(e) => (
                    Interval::new(e.b_lo[i], e.b_hi[i]),
                    (0..layer.inputs)
                        .map(|j| {
                            let k = i * layer.inputs + j;
                            Interval::new(e.w_lo[k], e.w_hi[k])
                        })
                        .collect(),
                ),
            };
            let mut acc = bias;
            for (w, xv) in weights.iter().zip(&v) {
                acc = acc + *w * *xv;
            }
            out.push(if layer.relu { acc.relu() } else { acc });
        }
        v = out;
    }
    v
}

impl Network {
    /// Outward-rounded interval forward pass: every exact output for an input in the box lies
    /// in the returned intervals.
    pub fn forward_interval(&self, x: &[Interval]) -> Vec<Interval> {
        forward(self, x)
    }
}
