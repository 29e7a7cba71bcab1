//! Adaptive tiles: boxes over the inputs and the square forms, refined where the relaxation gap
//! of an undecided nonlinear atom is large, and exact bound propagation.
//!
//! A tile is `x in X, s_k(x) in S_k` for every square form `s_k` (see [`super::relax`]). It
//! starts as the bounds implied by the unsafe set's top-level linear input constraints and is
//! bisected along the form (or variable) contributing most to the largest relative gap, only
//! while some nonlinear atom is undecided on it. Tiles far from a curved boundary stay large,
//! so the number of engine groups stays small.

use super::relax::{form_range, Forms, RInterval, Ranges, RelaxedAtom, Term};
use crate::spec::{LinearAtom, LinearExpr, Rel, Var};
use crate::Rational;
use num_traits::{Signed, Zero};

/// A tile of the input space.
#[derive(Clone, Debug)]
pub struct Tile {
    pub x: Vec<RInterval>,
    pub s: Vec<RInterval>,
    pub depth: usize,
}

impl Tile {
    pub fn ranges(&self) -> Ranges<'_> {
        Ranges {
            x: &self.x,
            s: &self.s,
        }
    }

    /// The tile's form bounds as linear atoms (single-variable forms are box bounds already).
    pub fn form_rows(&self, forms: &Forms) -> Vec<LinearAtom> {
        let mut out = Vec::new();
        for (k, f) in forms.forms.iter().enumerate() {
            if f.len() < 2 {
                continue;
            }
            let range = form_range(f, &self.x);
            let mut e = LinearExpr::default();
            for (v, c) in f {
                e.terms.insert(Var::Input(*v), c.clone());
            }
            if self.s[k].hi < range.hi {
                let mut up = e.clone();
                up.constant = -self.s[k].hi.clone();
                out.push(LinearAtom {
                    expr: up,
                    rel: Rel::Le,
                });
            }
            if self.s[k].lo > range.lo {
                let mut lo = e.clone().negated();
                lo.constant = self.s[k].lo.clone();
                out.push(LinearAtom {
                    expr: lo,
                    rel: Rel::Le,
                });
            }
        }
        out
    }
}

/// Optional bounds, for propagation from an unbounded start.
pub type Bounds = Vec<(Option<Rational>, Option<Rational>)>;

/// Tightens `bounds` with the input-only linear atoms (exact interval propagation, a few
/// rounds). Returns `false` when the bounds become empty (no input satisfies the atoms).
pub fn propagate(bounds: &mut Bounds, atoms: &[&LinearAtom], rounds: usize) -> bool {
    for _ in 0..rounds {
        let mut changed = false;
        for a in atoms {
            // sum c_i x_i + k <= 0: for each j, c_j x_j <= -k - sum_{i != j} min(c_i x_i).
            let terms: Vec<(usize, &Rational)> = a
                .expr
                .terms
                .iter()
                .filter_map(|(v, c)| match v {
                    Var::Input(i) => Some((*i, c)),
                    Var::Output(_) => None,
                })
                .collect();
            if terms.len() != a.expr.terms.len() {
                continue;
            }
            let min_of = |i: usize, c: &Rational, b: &Bounds| -> Option<Rational> {
                if c.is_positive() {
                    b[i].0.as_ref().map(|l| c * l)
                } else {
                    b[i].1.as_ref().map(|h| c * h)
                }
            };
            let mins: Vec<Option<Rational>> =
                terms.iter().map(|(i, c)| min_of(*i, c, bounds)).collect();
            let missing = mins.iter().filter(|m| m.is_none()).count();
            if missing > 1 {
                continue;
            }
            let total: Rational = mins.iter().flatten().sum::<Rational>() + &a.expr.constant;
            if missing == 0 && (total.is_positive() || (a.rel == Rel::Lt && total.is_zero())) {
                return false;
            }
            for (p, (j, c)) in terms.iter().enumerate() {
                let rest = match &mins[p] {
                    Some(m) => {
                        if missing == 1 {
                            continue;
                        }
                        &total - m
                    }
                    None => total.clone(),
                };
                // c_j x_j <= -rest
                let bound = -rest / *c;
                let b = &mut bounds[*j];
                if c.is_positive() {
                    if b.1.as_ref().is_none_or(|h| &bound < h) {
                        b.1 = Some(bound);
                        changed = true;
                    }
                } else if b.0.as_ref().is_none_or(|l| &bound > l) {
                    b.0 = Some(bound);
                    changed = true;
                }
                if let (Some(l), Some(h)) = (&b.0, &b.1) {
                    if l > h {
                        return false;
                    }
                }
            }
        }
        if !changed {
            break;
        }
    }
    true
}

/// The box of `bounds` when every variable is bounded.
pub fn to_box(bounds: &Bounds) -> Result<Vec<RInterval>, (usize, &'static str)> {
    bounds
        .iter()
        .enumerate()
        .map(|(i, (l, h))| match (l, h) {
            (Some(l), Some(h)) => Ok(RInterval::new(l.clone(), h.clone())),
            (None, _) => Err((i, "lower")),
            (_, None) => Err((i, "upper")),
        })
        .collect()
}

/// Tightens a tile's box and form ranges with the given atoms and its own form bounds; `None`
/// when it is empty.
pub fn tighten(mut t: Tile, forms: &Forms, atoms: &[&LinearAtom]) -> Option<Tile> {
    let rows = t.form_rows(forms);
    let mut all: Vec<&LinearAtom> = atoms.to_vec();
    all.extend(rows.iter());
    let mut b: Bounds =
        t.x.iter()
            .map(|r| (Some(r.lo.clone()), Some(r.hi.clone())))
            .collect();
    if !propagate(&mut b, &all, 4) {
        return None;
    }
    t.x = to_box(&b).ok()?;
    for (k, f) in forms.forms.iter().enumerate() {
        let r = form_range(f, &t.x);
        let lo = t.s[k].lo.clone().max(r.lo);
        let hi = t.s[k].hi.clone().min(r.hi);
        if lo > hi {
            return None;
        }
        t.s[k] = RInterval::new(lo, hi);
    }
    Some(t)
}

/// What to bisect: a form or an input variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SplitOn {
    Form(usize),
    Var(usize),
}

/// Where the relaxation of `atom` loses most on the tile, with the relative gap
/// (`sum of gaps / scale`).
pub fn worst_term(
    atom: &RelaxedAtom,
    t: &Tile,
    tangents: usize,
    scale: &Rational,
) -> Option<(SplitOn, Rational)> {
    let gaps = atom.dec.gaps(&t.ranges(), tangents);
    let total: Rational = gaps.iter().sum();
    if total.is_zero() || !scale.is_positive() {
        return None;
    }
    let (k, _) = gaps.iter().enumerate().max_by(|a, b| a.1.cmp(b.1))?;
    let on = match &atom.dec.terms[k] {
        Term::Square { form, .. } => SplitOn::Form(*form),
        Term::Product { i, j, .. } => {
            if t.x[*i].width() >= t.x[*j].width() {
                SplitOn::Var(*i)
            } else {
                SplitOn::Var(*j)
            }
        }
        Term::Monomial { mono, .. } => {
            let (v, _) = mono
                .iter()
                .max_by(|a, b| t.x[a.0].width().cmp(&t.x[b.0].width()))?;
            SplitOn::Var(*v)
        }
    };
    Some((on, total / scale))
}

/// The two halves of a tile.
pub fn bisect(t: &Tile, on: SplitOn, forms: &Forms) -> [Tile; 2] {
    let two = Rational::from_integer(2.into());
    let mut a = t.clone();
    let mut b = t.clone();
    a.depth += 1;
    b.depth += 1;
    match on {
        SplitOn::Form(k) => {
            let mid = (&t.s[k].lo + &t.s[k].hi) / &two;
            a.s[k].hi = mid.clone();
            b.s[k].lo = mid.clone();
            if forms.forms[k].len() == 1 {
                let (v, c) = &forms.forms[k][0];
                // s = c x with c = 1 (normalised): the box follows.
                debug_assert!(*c == Rational::from_integer(1.into()));
                a.x[*v].hi = mid.clone();
                b.x[*v].lo = mid;
            }
        }
        SplitOn::Var(v) => {
            let mid = (&t.x[v].lo + &t.x[v].hi) / &two;
            a.x[v].hi = mid.clone();
            b.x[v].lo = mid;
        }
    }
    [a, b]
}
