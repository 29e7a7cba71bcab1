//! Sound linear relaxations of polynomial atoms over a tile, in exact rationals.
//!
//! An atom `p <= 0` (or `< 0`) is split as `p = L + sum_k d_k s_k^2 + sum_b c_b x_i x_j + H`:
//! `L` is the part of degree <= 1 (outputs may only occur here), the quadratic part over the
//! inputs is diagonalised exactly by Lagrange's completion of squares into squares of linear
//! forms `s_k = l_k · x` (for the ABZ specs these are the physical speeds, e.g.
//! `(80 (vlNet + vfNet))^2`), bilinear products left when no square can be completed get
//! McCormick envelopes, and monomials of degree >= 3 get their exact interval range over the
//! tile's box.
//!
//! Over a tile where `s_k` ranges over `[a, b]`: `s^2 >= 2 t s - t^2` for every tangent point
//! `t` (below the convex square) and `s^2 <= (a + b) s - a b` (the secant, above it on
//! `[a, b]`). A lower relaxation of `p` replaces each term with coefficient `> 0` by a lower
//! bound and each term with coefficient `< 0` by an upper bound; every choice of tangent points
//! gives a valid bound, so `p <= 0` implies the conjunction over all choices. All coefficients
//! are exact rationals: the relaxed rows are valid in exact arithmetic (rounding happens only
//! when the engine turns them into `f64` rows, outward, see `spec::LinearAtom::to_f64_row`).

use super::formula::{Mono, PolyAtom, Polynomial};
use crate::spec::{LinearAtom, LinearExpr, Rel, Var};
use crate::Rational;
use num_traits::{One, Signed, ToPrimitive, Zero};
use std::collections::BTreeMap;

/// A linear form over inputs (no constant), leading coefficient 1, no zero coefficients.
pub type Form = Vec<(usize, Rational)>;

/// An exact interval.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RInterval {
    pub lo: Rational,
    pub hi: Rational,
}

impl RInterval {
    pub fn new(lo: Rational, hi: Rational) -> RInterval {
        RInterval { lo, hi }
    }
    pub fn point(v: Rational) -> RInterval {
        RInterval {
            lo: v.clone(),
            hi: v,
        }
    }
    pub fn add(&self, o: &RInterval) -> RInterval {
        RInterval::new(&self.lo + &o.lo, &self.hi + &o.hi)
    }
    pub fn scale(&self, c: &Rational) -> RInterval {
        if c.is_negative() {
            RInterval::new(c * &self.hi, c * &self.lo)
        } else {
            RInterval::new(c * &self.lo, c * &self.hi)
        }
    }
    pub fn mul(&self, o: &RInterval) -> RInterval {
        let p = [
            &self.lo * &o.lo,
            &self.lo * &o.hi,
            &self.hi * &o.lo,
            &self.hi * &o.hi,
        ];
        let lo = p.iter().min().expect("four").clone();
        let hi = p.iter().max().expect("four").clone();
        RInterval::new(lo, hi)
    }
    /// The exact range of `v^n` for `v` in the interval.
    pub fn pow(&self, n: u32) -> RInterval {
        let a = logic::poly::pow_rational(&self.lo, n);
        let b = logic::poly::pow_rational(&self.hi, n);
        if n % 2 == 1 || !self.lo.is_negative() {
            RInterval::new(a.clone().min(b.clone()), a.max(b))
        } else if !self.hi.is_positive() {
            RInterval::new(b, a)
        } else {
            RInterval::new(Rational::zero(), a.max(b))
        }
    }
    pub fn width(&self) -> Rational {
        &self.hi - &self.lo
    }
}

/// One nonlinear term of a decomposed polynomial.
#[derive(Clone, Debug, PartialEq)]
pub enum Term {
    /// `coef * (form k)^2`.
    Square { form: usize, coef: Rational },
    /// `coef * x_i * x_j` (`i < j`).
    Product { i: usize, j: usize, coef: Rational },
    /// `coef * monomial` of degree >= 3 (or any other monomial).
    Monomial { mono: Mono, coef: Rational },
}

/// A polynomial as linear part plus nonlinear terms.
#[derive(Clone, Debug, PartialEq)]
pub struct Decomposed {
    pub linear: LinearExpr,
    pub terms: Vec<Term>,
}

/// The registry of square forms shared by all atoms (tiles are boxes over these forms).
#[derive(Clone, Debug, Default)]
pub struct Forms {
    pub forms: Vec<Form>,
}

impl Forms {
    /// The index of `form` (normalised: leading coefficient 1), and the factor `f` with
    /// `form = f * normalised`.
    fn intern(&mut self, form: Form) -> (usize, Rational) {
        let lead = form[0].1.clone();
        let norm: Form = form.into_iter().map(|(v, c)| (v, c / &lead)).collect();
        if let Some(k) = self.forms.iter().position(|f| *f == norm) {
            return (k, lead);
        }
        self.forms.push(norm);
        (self.forms.len() - 1, lead)
    }

    /// The square to complete next: a diagonal entry whose form is already registered (so
    /// atoms share forms and tiles stay low-dimensional), else the last diagonal entry.
    fn pivot(&self, quad: &BTreeMap<(usize, usize), Rational>) -> Option<usize> {
        let diagonal: Vec<usize> = quad.keys().filter(|(a, b)| a == b).map(|k| k.0).collect();
        let two = Rational::from_integer(2.into());
        for &i in &diagonal {
            let d = &quad[&(i, i)];
            let mut form: Form = vec![(i, Rational::one())];
            for ((a, b), e) in quad {
                if (*a == i) != (*b == i) {
                    form.push((if *a == i { *b } else { *a }, e / (&two * d)));
                }
            }
            form.sort_by_key(|(v, _)| *v);
            let lead = form[0].1.clone();
            let norm: Form = form.into_iter().map(|(v, c)| (v, c / &lead)).collect();
            if self.forms.contains(&norm) {
                return Some(i);
            }
        }
        diagonal.last().copied()
    }

    /// Decomposes `p` (inputs `0..n_in`, outputs after).
    pub fn decompose(&mut self, p: &Polynomial, n_in: usize) -> Decomposed {
        let mut linear = LinearExpr::default();
        let mut quad: BTreeMap<(usize, usize), Rational> = BTreeMap::new();
        let mut terms = Vec::new();
        for (m, c) in &p.terms {
            match m.as_slice() {
                [] => linear.constant = c.clone(),
                [(v, 1)] => {
                    linear
                        .terms
                        .insert(super::formula::var_of(*v, n_in), c.clone());
                }
                [(v, 2)] => {
                    quad.insert((*v, *v), c.clone());
                }
                [(v, 1), (w, 1)] => {
                    quad.insert((*v, *w), c.clone());
                }
                _ => terms.push(Term::Monomial {
                    mono: m.clone(),
                    coef: c.clone(),
                }),
            }
        }
        // Lagrange: while some diagonal entry is non-zero, complete the square on it.
        while let Some(i) = self.pivot(&quad) {
            let d = quad.remove(&(i, i)).expect("diagonal");
            // d x_i^2 + sum_j e_j x_i x_j + rest = d (x_i + sum_j e_j/(2d) x_j)^2 - (...)
            let mut form: Form = vec![(i, Rational::one())];
            let keys: Vec<(usize, usize)> = quad
                .keys()
                .filter(|(a, b)| *a == i || *b == i)
                .cloned()
                .collect();
            let two = Rational::from_integer(2.into());
            for k in keys {
                let e = quad.remove(&k).expect("key");
                let j = if k.0 == i { k.1 } else { k.0 };
                form.push((j, e / (&two * &d)));
            }
            form.sort_by_key(|(v, _)| *v);
            // Subtract d * (form)^2 - d x_i^2 - cross terms with x_i, i.e. the terms among the
            // other variables: d * a_j a_k x_j x_k.
            let others: Vec<(usize, Rational)> =
                form.iter().filter(|(v, _)| *v != i).cloned().collect();
            for (p1, (j, aj)) in others.iter().enumerate() {
                for (k, ak) in others.iter().skip(p1) {
                    let key = (*j.min(k), *j.max(k));
                    let mut v = &d * aj * ak;
                    if j != k {
                        v *= &two;
                    }
                    let e = quad.entry(key).or_default();
                    *e -= v;
                    if e.is_zero() {
                        quad.remove(&key);
                    }
                }
            }
            let (k, f) = self.intern(form);
            terms.push(Term::Square {
                form: k,
                coef: d * &f * &f,
            });
        }
        for ((i, j), c) in quad {
            terms.push(Term::Product { i, j, coef: c });
        }
        Decomposed { linear, terms }
    }
}

/// Ranges over a tile: the input box and the range of every square form.
#[derive(Clone, Debug)]
pub struct Ranges<'a> {
    pub x: &'a [RInterval],
    pub s: &'a [RInterval],
}

fn lin_form(form: &Form, scale: &Rational) -> LinearExpr {
    let mut e = LinearExpr::default();
    for (v, c) in form {
        e.terms.insert(Var::Input(*v), c * scale);
    }
    e
}

/// Why a term's affine bound holds: the argument a certificate records (docs/certificate.md,
/// "Polynomial specifications"). `term - bound` (a lower bound) or `bound - term` (an upper
/// one) is the non-negative polynomial named here.
#[derive(Clone, Debug, PartialEq)]
pub enum Why {
    /// `s^2 - (2 t s - t^2) = (s - t)^2`.
    Tangent { form: usize, t: Rational },
    /// `(a + b) s - a b - s^2 = (s - a)(b - s)`, non-negative for `s` in `[a, b]`.
    Secant {
        form: usize,
        lo: Rational,
        hi: Rational,
    },
    /// McCormick: the product of the two box-bound factors `x_i - x_i^*`, `x_j - x_j^*` (each
    /// `*` the named end of the box, `true` the upper), up to sign.
    Corner {
        i: usize,
        j: usize,
        i_hi: bool,
        j_hi: bool,
        lo_i: Rational,
        hi_i: Rational,
        lo_j: Rational,
        hi_j: Rational,
    },
    /// The interval range of a monomial of degree >= 3 (no polynomial argument recorded).
    Interval,
}

/// Affine functions (over `Var`s) bounding a term from below (`lower == true`) or above.
fn bounds(term: &Term, forms: &Forms, r: &Ranges, lower: bool, tangents: usize) -> Vec<LinearExpr> {
    bounds_why(term, forms, r, lower, tangents, None)
        .into_iter()
        .map(|(e, _)| e)
        .collect()
}

/// [`bounds`] with each bound's [`Why`]; `extra_tangent`: one more tangent point (lower bounds
/// of squares only).
fn bounds_why(
    term: &Term,
    forms: &Forms,
    r: &Ranges,
    lower: bool,
    tangents: usize,
    extra_tangent: Option<&Rational>,
) -> Vec<(LinearExpr, Why)> {
    let two = Rational::from_integer(2.into());
    match term {
        Term::Square { form, .. } => {
            let s = &r.s[*form];
            let f = &forms.forms[*form];
            if lower {
                let n = tangents.max(1);
                let mut ts: Vec<Rational> = (0..n)
                    .map(|k| {
                        if n == 1 {
                            (&s.lo + &s.hi) / &two
                        } else {
                            &s.lo + s.width() * Rational::new(k.into(), (n - 1).into())
                        }
                    })
                    .collect();
                if let Some(t) = extra_tangent {
                    if !ts.contains(t) {
                        ts.push(t.clone());
                    }
                }
                ts.into_iter()
                    .map(|t| {
                        let mut e = lin_form(f, &(&two * &t));
                        e.constant = -(&t * &t);
                        (e, Why::Tangent { form: *form, t })
                    })
                    .collect()
            } else {
                let mut e = lin_form(f, &(&s.lo + &s.hi));
                e.constant = -(&s.lo * &s.hi);
                let why = Why::Secant {
                    form: *form,
                    lo: s.lo.clone(),
                    hi: s.hi.clone(),
                };
                vec![(e, why)]
            }
        }
        Term::Product { i, j, .. } => {
            let (x, y) = (&r.x[*i], &r.x[*j]);
            let mk = |cx: &Rational, cy: &Rational, i_hi: bool, j_hi: bool| {
                let mut e = LinearExpr::default();
                if !cx.is_zero() {
                    e.terms.insert(Var::Input(*i), cx.clone());
                }
                if !cy.is_zero() {
                    e.terms.insert(Var::Input(*j), cy.clone());
                }
                e.constant = -(cx * cy);
                let why = Why::Corner {
                    i: *i,
                    j: *j,
                    i_hi,
                    j_hi,
                    lo_i: x.lo.clone(),
                    hi_i: x.hi.clone(),
                    lo_j: y.lo.clone(),
                    hi_j: y.hi.clone(),
                };
                (e, why)
            };
            // Lower: x_i x_j - e = (x_i - x_lo)(x_j - y_lo) or (x_i - x_hi)(x_j - y_hi).
            // Upper: e - x_i x_j = (x_i - x_hi)(y_lo - x_j) or (x_i - x_lo)(y_hi - x_j).
            if lower {
                vec![mk(&y.lo, &x.lo, false, false), mk(&y.hi, &x.hi, true, true)]
            } else {
                vec![mk(&y.lo, &x.hi, true, false), mk(&y.hi, &x.lo, false, true)]
            }
        }
        Term::Monomial { mono, .. } => {
            let range = mono_range(mono, r.x);
            let c = if lower { range.lo } else { range.hi };
            vec![(LinearExpr::constant(c), Why::Interval)]
        }
    }
}

fn term_coef(t: &Term) -> &Rational {
    match t {
        Term::Square { coef, .. } | Term::Product { coef, .. } | Term::Monomial { coef, .. } => {
            coef
        }
    }
}

/// Exact range of a monomial over a box.
pub fn mono_range(mono: &Mono, x: &[RInterval]) -> RInterval {
    let mut acc = RInterval::point(Rational::one());
    for &(v, e) in mono {
        acc = acc.mul(&x[v].pow(e));
    }
    acc
}

/// Range of a linear expression over a box (outputs are not bounded here: `None`).
pub fn linear_range(e: &LinearExpr, x: &[RInterval]) -> Option<RInterval> {
    let mut acc = RInterval::point(e.constant.clone());
    for (v, c) in &e.terms {
        match v {
            Var::Input(i) => acc = acc.add(&x[*i].scale(c)),
            Var::Output(_) => return None,
        }
    }
    Some(acc)
}

/// The box's bounds as `f64`s, each within half an ulp (`to_f64` rounds to nearest; a bound
/// beyond the doubles is infinite), for [`negative_on_box`].
pub fn float_bounds(x: &[RInterval]) -> Vec<(f64, f64)> {
    x.iter()
        .map(|r| {
            (
                r.lo.to_f64().unwrap_or(f64::NAN),
                r.hi.to_f64().unwrap_or(f64::NAN),
            )
        })
        .collect()
}

/// A rigorous float test that `e < 0` on the whole box (`fb` from [`float_bounds`]): `true`
/// only when it is; `false` means "not shown" (the caller decides exactly).
///
/// Where floats enter, and why it is safe: every coefficient and bound is converted to the
/// nearest `f64` (relative error at most `2^-53`, plus `2^-1074` absolute below the normal
/// range), the supremum `k + Σ max(c lo, c hi)` is summed in `f64`, and the total error of all
/// of that is bounded by `2 (n + 8) eps A + tiny`, where `A` is the sum of the magnitudes
/// summed and `tiny` covers underflow; the claim is made only when the sum plus that bound is
/// negative. A non-finite value anywhere gives `false`.
pub fn negative_on_box(e: &LinearExpr, fb: &[(f64, f64)]) -> bool {
    let k = e.constant.to_f64().unwrap_or(f64::NAN);
    let mut sup = k;
    let mut mag = k.abs();
    let mut tiny = 1.0f64;
    for (v, c) in &e.terms {
        let Var::Input(i) = v else { return false };
        let Some(&(lo, hi)) = fb.get(*i) else {
            return false;
        };
        let c = c.to_f64().unwrap_or(f64::NAN);
        if !(c.is_finite() && lo.is_finite() && hi.is_finite()) {
            return false;
        }
        let t = (c * lo).max(c * hi);
        sup += t;
        mag += (c * lo).abs().max((c * hi).abs());
        tiny += (c.abs() + 1.0) * (lo.abs() + hi.abs() + 1.0);
    }
    if !sup.is_finite() || !mag.is_finite() || !tiny.is_finite() {
        return false;
    }
    let n = e.terms.len() as f64;
    let err = 2.0 * (n + 8.0) * f64::EPSILON * mag + 1e-290 * tiny;
    sup + err < 0.0
}

/// Range of the form `k` over a box.
pub fn form_range(form: &Form, x: &[RInterval]) -> RInterval {
    let mut acc = RInterval::point(Rational::zero());
    for (v, c) in form {
        acc = acc.add(&x[*v].scale(c));
    }
    acc
}

impl Decomposed {
    /// Sound range of the polynomial over the tile (`None` when outputs occur).
    pub fn range(&self, r: &Ranges) -> Option<RInterval> {
        let mut acc = linear_range(&self.linear, r.x)?;
        for t in &self.terms {
            let tr = match t {
                Term::Square { form, .. } => r.s[*form].pow(2),
                Term::Product { i, j, .. } => r.x[*i].mul(&r.x[*j]),
                Term::Monomial { mono, .. } => mono_range(mono, r.x),
            };
            acc = acc.add(&tr.scale(term_coef(t)));
        }
        Some(acc)
    }

    /// The largest distance between the polynomial and its lower relaxation over the tile,
    /// per term (same order as `terms`).
    pub fn gaps(&self, r: &Ranges, tangents: usize) -> Vec<Rational> {
        let four = Rational::from_integer(4.into());
        self.terms
            .iter()
            .map(|t| {
                let c = term_coef(t).abs();
                let g = match t {
                    Term::Square { form, coef } => {
                        let h = r.s[*form].width();
                        if coef.is_positive() {
                            let n = tangents.max(1);
                            let step = if n == 1 {
                                h
                            } else {
                                h / Rational::from_integer(((n - 1) as i64).into())
                            };
                            // Max of s^2 - max tangent: (step/2)^2 between two tangent points
                            // (at most (h/2)^2 beyond a single midpoint tangent).
                            &step * &step / &four
                        } else {
                            &h * &h / &four
                        }
                    }
                    Term::Product { i, j, .. } => r.x[*i].width() * r.x[*j].width() / &four,
                    Term::Monomial { mono, .. } => mono_range(mono, r.x).width(),
                };
                c * g
            })
            .collect()
    }

    /// Linear atoms implied by `self <= 0` (`strict`: `< 0`) on the tile: every choice of lower
    /// bounds for the terms gives one row. At most `max_rows` rows: the number of tangent
    /// points is lowered until the product fits.
    pub fn relax(
        &self,
        forms: &Forms,
        r: &Ranges,
        strict: bool,
        tangents: usize,
        max_rows: usize,
    ) -> Vec<LinearAtom> {
        self.relax_why(forms, r, strict, tangents, max_rows, false)
            .into_iter()
            .map(|(a, _)| a)
            .collect()
    }

    /// [`Decomposed::relax`] with each row's argument: per term, its coefficient and the
    /// [`Why`] of the bound chosen for it. `refute`: also a tangent at the point of each
    /// square's interval minimum (`0` clamped into its range), so that the rows are at least as
    /// strong as the interval range [`Decomposed::range`] (used to refute a literal that the
    /// range decides).
    pub fn relax_why(
        &self,
        forms: &Forms,
        r: &Ranges,
        strict: bool,
        tangents: usize,
        max_rows: usize,
        refute: bool,
    ) -> Vec<(LinearAtom, Vec<(Rational, Why)>)> {
        let mut k = tangents.max(1);
        let choices = loop {
            let choices: Vec<Vec<(LinearExpr, Why)>> = self
                .terms
                .iter()
                .map(|t| {
                    let coef = term_coef(t);
                    let extra = match t {
                        Term::Square { form, .. } if refute => {
                            let s = &r.s[*form];
                            Some(Rational::zero().max(s.lo.clone()).min(s.hi.clone()))
                        }
                        _ => None,
                    };
                    // Lower bound of coef * t: coef > 0 -> coef * lower(t); else coef * upper(t).
                    bounds_why(t, forms, r, coef.is_positive(), k, extra.as_ref())
                        .into_iter()
                        .map(|(e, w)| (e.scale(coef), w))
                        .collect()
                })
                .collect();
            let count: usize = choices.iter().map(|c| c.len()).product();
            if count <= max_rows || k == 1 || refute {
                break choices;
            }
            k -= 1;
        };
        let mut rows: Vec<(LinearExpr, Vec<usize>)> = vec![(self.linear.clone(), Vec::new())];
        for c in &choices {
            let mut next = Vec::new();
            for (base, picks) in &rows {
                for (n, (e, _)) in c.iter().enumerate() {
                    let mut p = picks.clone();
                    p.push(n);
                    next.push((base.clone().plus(e), p));
                }
            }
            rows = next;
        }
        let rel = if strict { Rel::Lt } else { Rel::Le };
        let mut out: Vec<(LinearAtom, Vec<(Rational, Why)>)> = Vec::new();
        for (expr, picks) in rows {
            let a = LinearAtom { expr, rel };
            if !out.iter().any(|(b, _)| *b == a) {
                let why = picks
                    .iter()
                    .enumerate()
                    .map(|(t, &n)| (term_coef(&self.terms[t]).clone(), choices[t][n].1.clone()))
                    .collect();
                out.push((a, why));
            }
        }
        out
    }
}

impl Decomposed {
    /// One linear atom that *implies* `self <= 0` (`strict`: `< 0`) on the tile: the linear
    /// part plus an affine upper bound of every nonlinear term (secants above convex squares,
    /// the tangent at the range midpoint above concave ones, a McCormick upper envelope for
    /// products, the interval maximum for other monomials). Valid only for points of the tile
    /// (box and form ranges): an inner approximation, used to *find* exact witnesses.
    pub fn inner(&self, forms: &Forms, r: &Ranges, strict: bool) -> LinearAtom {
        let mut expr = self.linear.clone();
        for t in &self.terms {
            let coef = term_coef(t);
            // Upper bound of coef * t: coef > 0 -> coef * upper(t); else coef * lower(t).
            let b = bounds(t, forms, r, !coef.is_positive(), 1)
                .into_iter()
                .next()
                .expect("every term has a bound");
            expr = expr.plus(&b.scale(coef));
        }
        LinearAtom {
            expr,
            rel: if strict { Rel::Lt } else { Rel::Le },
        }
    }
}

/// A decomposed atom together with its strictness.
#[derive(Clone, Debug)]
pub struct RelaxedAtom {
    pub atom: PolyAtom,
    pub dec: Decomposed,
}

impl RelaxedAtom {
    pub fn is_linear(&self) -> bool {
        self.dec.terms.is_empty()
    }

    /// Truth on the whole tile when interval bounds decide it.
    pub fn decide(&self, r: &Ranges) -> Option<bool> {
        let range = self.dec.range(r)?;
        if self.atom.strict {
            if range.hi.is_negative() {
                Some(true)
            } else if !range.lo.is_negative() {
                Some(false)
            } else {
                None
            }
        } else if !range.hi.is_positive() {
            Some(true)
        } else if range.lo.is_positive() {
            Some(false)
        } else {
            None
        }
    }
}
