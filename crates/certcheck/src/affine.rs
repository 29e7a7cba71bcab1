//! Affine forms in the network input `x`, the input box `B`, and the exact minimum of a form
//! over the box, alone or as a multiplier-weighted sum of rows (the Farkas and bound checks).
//!
//! The box keeps one common denominator, so the minimum of a dyadic form is one dyadic sum
//! divided by one integer: rationals are built once per minimum, not once per term.

use crate::number::{self, Dyadic, Num, Sum};
use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};
use std::rc::Rc;

/// `Σ c_i x_i + k`.
#[derive(Clone, Debug, PartialEq)]
pub struct Form<T> {
    pub c: Vec<T>,
    pub k: T,
}

pub type DForm = Form<Dyadic>;
pub type QForm = Form<BigRational>;

impl DForm {
    pub fn zero(n: usize) -> DForm {
        Form {
            c: vec![Dyadic::zero(); n],
            k: Dyadic::zero(),
        }
    }

    pub fn neg(&self) -> DForm {
        Form {
            c: self.c.iter().map(Dyadic::neg).collect(),
            k: self.k.neg(),
        }
    }

    pub fn to_rational(&self) -> QForm {
        Form {
            c: self.c.iter().map(Dyadic::to_rational).collect(),
            k: self.k.to_rational(),
        }
    }

    /// `Σ_j a_j f_j`, exact; each `f_j` is read once, for all its coordinates.
    pub fn combine(a: &[Dyadic], f: &[DForm], n: usize) -> DForm {
        let mut sums = vec![Sum::default(); n + 1];
        for (a, f) in a.iter().zip(f).filter(|(a, _)| !a.is_zero()) {
            for (s, c) in sums.iter_mut().zip(f.c.iter().chain([&f.k])) {
                s.add_product(a, c);
            }
        }
        let mut c: Vec<Dyadic> = sums.into_iter().map(Sum::finish).collect();
        let k = c.pop().unwrap_or_else(Dyadic::zero);
        Form { c, k }
    }
}

/// A row `r(x) <= 0` of the state: from the group (rational) or a phase row (dyadic).
#[derive(Clone, Debug)]
pub enum Row {
    D(Rc<DForm>),
    Q(Rc<QForm>),
}

/// `lo_i = lo[i] / den`, `hi_i = hi[i] / den`.
#[derive(Clone, Debug)]
pub struct InBox {
    den: BigInt,
    lo: Vec<BigInt>,
    hi: Vec<BigInt>,
}

fn lcm_all<'a>(qs: impl IntoIterator<Item = &'a BigRational>) -> BigInt {
    qs.into_iter().fold(BigInt::one(), |d, q| d.lcm(q.denom()))
}

impl InBox {
    pub fn new(lo: &[BigRational], hi: &[BigRational]) -> InBox {
        let den = lcm_all(lo.iter().chain(hi));
        let scale = |q: &BigRational| q.numer() * (&den / q.denom());
        InBox {
            lo: lo.iter().map(scale).collect(),
            hi: hi.iter().map(scale).collect(),
            den,
        }
    }

    pub fn dim(&self) -> usize {
        self.lo.len()
    }

    /// `(lo_i, hi_i)`.
    pub fn bounds(&self, i: usize) -> (BigRational, BigRational) {
        let q = |n: &BigInt| BigRational::new(n.clone(), self.den.clone());
        (q(&self.lo[i]), q(&self.hi[i]))
    }

    /// Intersects with `x_i <= v` (`low`) or `x_i >= v`; `i` must be below [`InBox::dim`].
    pub fn cut(&mut self, i: usize, v: &BigRational, low: bool) {
        let (mut lo, mut hi): (Vec<_>, Vec<_>) = (0..self.dim()).map(|j| self.bounds(j)).unzip();
        if low {
            hi[i] = hi[i].clone().min(v.clone());
        } else {
            lo[i] = lo[i].clone().max(v.clone());
        }
        *self = InBox::new(&lo, &hi);
    }

    /// The exact minimum of a dyadic form: the lower end for positive coefficients, the upper
    /// end for negative ones. Returned as `num / den` (the box's denominator).
    pub fn min_d(&self, f: &DForm) -> (Dyadic, &BigInt) {
        let terms =
            f.c.iter()
                .zip(self.lo.iter().zip(&self.hi))
                .map(|(c, (lo, hi))| c.mul_int(if c.is_positive() { lo } else { hi }));
        let k = f.k.mul_int(&self.den);
        (number::sum(terms.chain([k])), &self.den)
    }

    /// [`InBox::min_d`] as a rational, *not reduced* (its sign and comparisons are what the
    /// checks need, and reducing the large box denominators dominated the bound checks):
    /// `m 2^e / den` with a positive denominator. Show it with [`shown`].
    pub fn min_d_rational(&self, f: &DForm) -> BigRational {
        let (n, d) = self.min_d(f);
        let m = n.mantissa();
        if m.is_zero() {
            return BigRational::zero();
        }
        let e = n.exponent();
        match e >= 0 {
            true => BigRational::new_raw(m << e as u64, d.clone()),
            false => BigRational::new_raw(m, d << (-e) as u64),
        }
    }

    pub fn min_q(&self, f: &QForm) -> BigRational {
        let mut s = BigRational::zero();
        for (c, (lo, hi)) in f.c.iter().zip(self.lo.iter().zip(&self.hi)) {
            s += c * BigRational::from_integer(if c.is_positive() { lo } else { hi }.clone());
        }
        s / BigRational::from_integer(self.den.clone()) + &f.k
    }
}

/// A sum `Σ y_i r_i(x)` built term by term: dyadic products are collected per coordinate and
/// added once at the end; anything rational goes to a rational sum.
pub struct Acc {
    d: Vec<Sum>,
    q: Option<QForm>,
}

impl Acc {
    pub fn new(n: usize) -> Acc {
        Acc {
            d: vec![Sum::default(); n + 1],
            q: None,
        }
    }

    fn q_mut(&mut self) -> &mut QForm {
        let n = self.d.len() - 1;
        self.q.get_or_insert_with(|| Form {
            c: vec![BigRational::zero(); n],
            k: BigRational::zero(),
        })
    }

    pub fn add_d(&mut self, y: &Num, f: &DForm) {
        match y {
            Num::D(y) => {
                for (t, c) in self.d.iter_mut().zip(f.c.iter().chain([&f.k])) {
                    t.add_product(y, c);
                }
            }
            Num::Q(_) => self.add_q(y, &f.to_rational()),
        }
    }

    pub fn add_q(&mut self, y: &Num, f: &QForm) {
        let y = y.to_rational();
        let q = self.q_mut();
        for (t, c) in q.c.iter_mut().zip(&f.c) {
            *t += &y * c;
        }
        q.k += &y * &f.k;
    }

    pub fn add_row(&mut self, y: &Num, r: &Row) {
        match r {
            Row::D(f) => self.add_d(y, f),
            Row::Q(f) => self.add_q(y, f),
        }
    }

    /// The exact minimum of the sum over the box.
    pub fn min(self, b: &InBox) -> BigRational {
        let mut sums: Vec<Dyadic> = self.d.into_iter().map(Sum::finish).collect();
        let k = sums.pop().unwrap_or_else(Dyadic::zero);
        let d = Form { c: sums, k };
        match self.q {
            None => b.min_d_rational(&d),
            Some(mut q) => {
                for (t, c) in q.c.iter_mut().zip(&d.c) {
                    *t += c.to_rational();
                }
                q.k += d.k.to_rational();
                b.min_q(&q)
            }
        }
    }
}

/// A rational in lowest terms, for messages (minima may be returned unreduced).
pub fn shown(q: &BigRational) -> BigRational {
    BigRational::new(q.numer().clone(), q.denom().clone())
}
