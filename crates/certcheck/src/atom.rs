//! Linear atoms `Σ c X_i + Σ d Y_j + k <= 0` (`< 0` when strict), as the VNN-LIB reader
//! produces them and as a certificate writes them, and the test "implied by a positive multiple"
//! that the coverage check uses.

use num_rational::BigRational;
use num_traits::{Signed, Zero};

/// An atom up to positive scaling (see [`Atom::key`]).
pub type Key = (
    Vec<(usize, BigRational)>,
    Vec<(usize, BigRational)>,
    BigRational,
);

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Atom {
    /// `(i, c)` with strictly increasing `i` and non-zero `c`.
    pub x: Vec<(usize, BigRational)>,
    pub y: Vec<(usize, BigRational)>,
    pub k: BigRational,
    pub strict: bool,
}

impl Atom {
    /// The atom scaled so that its first non-zero number (in `x`, `y`, `k` order) is `±1`:
    /// two atoms are positive multiples of each other exactly when their keys are equal.
    pub fn key(&self) -> Key {
        let first = self.x.iter().chain(&self.y).map(|(_, c)| c).next();
        let s = first.unwrap_or(&self.k).abs();
        if s.is_zero() {
            return (Vec::new(), Vec::new(), BigRational::zero());
        }
        let scale = |v: &[(usize, BigRational)]| v.iter().map(|(i, c)| (*i, c / &s)).collect();
        (scale(&self.x), scale(&self.y), &self.k / &s)
    }

    /// The single input this atom bounds, if it has exactly one `x` term and no `y` term:
    /// `(i, is_upper, bound)` for `x_i <= bound` or `x_i >= bound`.
    pub fn input_bound(&self) -> Option<(usize, bool, BigRational)> {
        match (self.x.as_slice(), self.y.is_empty()) {
            ([(i, c)], true) => Some((*i, c.is_positive(), -&self.k / c)),
            _ => None,
        }
    }

    /// The negation: `!(e <= 0)` is `-e < 0`, `!(e < 0)` is `-e <= 0`.
    pub fn negated(&self) -> Atom {
        let neg = |v: &[(usize, BigRational)]| v.iter().map(|(i, c)| (*i, -c)).collect();
        Atom {
            x: neg(&self.x),
            y: neg(&self.y),
            k: -&self.k,
            strict: !self.strict,
        }
    }

    /// An atom without variables that is false (`k > 0`, or `k = 0` and strict).
    pub fn is_false_constant(&self) -> bool {
        self.x.is_empty()
            && self.y.is_empty()
            && (self.k.is_positive() || (self.strict && self.k.is_zero()))
    }
}
