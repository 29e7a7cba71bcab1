//! Exact linear feasibility of a box and rational rows, by a small dense simplex.
//!
//! Used on leaves thinner than `f64` resolves, where float LPs cannot tell an empty region of
//! nearly tied outputs from a tiny non-empty one. Everything is in exact rationals (no float
//! enters), with Bland's rule (no cycling). The answer is checked independently of the
//! tableau before it is returned: a point against every row exactly, emptiness by a Farkas
//! vector `y >= 0` checked exactly against the original rows. A size or pivot limit, or a
//! certificate that does not check, gives [`Exact::Unknown`] (the caller falls back to Z3).
//!
//! With `u = x - lo >= 0` over the free inputs (fixed inputs substituted), the rows read
//! `A u <= b` (some strict) plus the box rows `u <= hi - lo`. The strict rows are handled by
//! maximising `t` in `A_s u + t <= b_s`, `A_n u <= b_n`, `0 <= t <= 1`: the rows are feasible
//! iff the optimum is positive.

use super::relax::RInterval;
use crate::spec::{LinearAtom, Rel, Var};
use crate::Rational;
use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, Zero};

/// What [`feasible`] found.
#[derive(Clone, Debug, PartialEq)]
pub enum Exact {
    /// Proved empty (an exactly checked Farkas vector).
    Empty,
    /// A point of the box satisfying every row exactly (strict rows strictly).
    Point(Vec<Rational>),
    /// Too large, pivot limit, rows over outputs, or a certificate that did not check.
    Unknown,
}

/// Largest tableau (rows × columns) attempted.
const MAX_CELLS: usize = 200_000;
/// Pivot limit per phase.
const MAX_PIVOTS: usize = 5_000;
/// Degenerate pivots in a row after which Bland's rule takes over.
const DEGENERATE_RUN: usize = 50;

/// Rows over the free inputs: `a · u <= b` (`strict`: `<`).
struct Rows {
    a: Vec<Vec<Rational>>,
    b: Vec<Rational>,
    strict: Vec<bool>,
}

/// Is `{x in box : rows}` empty? Rows mentioning outputs give `Unknown`.
pub fn feasible(x: &[RInterval], rows: &[LinearAtom]) -> Exact {
    feasible_seeded(x, rows, &[])
}

/// [`feasible`], with the constraint generation started from the rows `seed` (indices into
/// `rows`, e.g. a float LP's decisive rows): the answer is the same, found in fewer rounds
/// when the seed is good.
pub fn feasible_seeded(x: &[RInterval], rows: &[LinearAtom], seed: &[usize]) -> Exact {
    if x.iter().any(|r| r.lo > r.hi) {
        return Exact::Empty;
    }
    let Some((s, found)) = solve_seeded(x, rows, seed) else {
        return Exact::Unknown;
    };
    match found {
        Some(Found::Point(u)) => {
            let mut p: Vec<Rational> = x.iter().map(|r| r.lo.clone()).collect();
            for (k, &i) in s.free.iter().enumerate() {
                p[i] += &u[k];
            }
            if point_satisfies(x, rows, &p) {
                Exact::Point(p)
            } else {
                Exact::Unknown
            }
        }
        Some(Found::Farkas(y)) if farkas_checks(&s.sys, &y) => Exact::Empty,
        _ => Exact::Unknown,
    }
}

/// Multipliers `y >= 0`, one per row of `rows`, proving `{x in box : rows}` empty (exactly
/// checked, box rows left out: their weights are what the box contributes), or `None` if the
/// rows are feasible or the answer is unknown. With `u = x - lo`, the check `y^T A >= 0`,
/// `y^T b < 0` (or `<= 0` with weight on a strict row) over the box's `u >= 0` rows means
/// `min over the box of Σ y_i r_i(x)` is positive (or zero with a strict row weighted).
pub fn farkas(x: &[RInterval], rows: &[LinearAtom]) -> Option<Vec<Rational>> {
    farkas_seeded(x, rows, &[])
}

/// [`farkas`], with the constraint generation started from the rows `seed` (indices into
/// `rows`, e.g. the rows a float LP found decisive): the same answer, in fewer rounds when the
/// seed is good.
pub fn farkas_seeded(
    x: &[RInterval],
    rows: &[LinearAtom],
    seed: &[usize],
) -> Option<Vec<Rational>> {
    if x.iter().any(|r| r.lo > r.hi) {
        return None;
    }
    match solve_seeded(x, rows, seed)? {
        (s, Some(Found::Farkas(y))) if farkas_checks(&s.sys, &y) => {
            let mut out = vec![Rational::zero(); rows.len()];
            for (yi, o) in y.into_iter().zip(s.origin) {
                if let Some(o) = o {
                    out[o] = yi;
                }
            }
            Some(out)
        }
        _ => None,
    }
}

/// The system [`solve_lazily`] works on: the shifted rows, each one's index in the caller's
/// rows (`None` for the box rows), and the free inputs (the columns).
struct System {
    sys: Rows,
    origin: Vec<Option<usize>>,
    free: Vec<usize>,
}

/// The rows shifted to the free inputs and solved by constraint generation from `seed`
/// (indices into `rows`); `None` when a row mentions outputs. The box must not be empty.
fn solve_seeded(
    x: &[RInterval],
    rows: &[LinearAtom],
    seed: &[usize],
) -> Option<(System, Option<Found>)> {
    let free: Vec<usize> = (0..x.len()).filter(|&i| x[i].lo != x[i].hi).collect();
    let (sys, origin) = shifted_rows(x, rows, &free)?;
    let start: Vec<usize> = origin
        .iter()
        .enumerate()
        .filter(|(_, o)| o.is_some_and(|o| seed.contains(&o)))
        .map(|(i, _)| i)
        .collect();
    let found = solve_lazily(&sys, free.len(), &start);
    Some((System { sys, origin, free }, found))
}

/// Does `p` lie in the box and satisfy every row exactly?
pub fn point_satisfies(x: &[RInterval], rows: &[LinearAtom], p: &[Rational]) -> bool {
    if p.len() != x.len() || p.iter().zip(x).any(|(v, r)| *v < r.lo || *v > r.hi) {
        return false;
    }
    rows.iter().all(|a| {
        let mut v = a.expr.constant.clone();
        for (var, c) in &a.expr.terms {
            match var {
                Var::Input(j) => v += c * &p[*j],
                Var::Output(_) => return false,
            }
        }
        match a.rel {
            Rel::Le => !v.is_positive(),
            Rel::Lt => v.is_negative(),
        }
    })
}

/// The rows in `u = x - lo` over the free inputs, plus the box rows `u_k <= hi - lo`.
/// With each system row's index in `rows` (`None` for the box rows).
fn shifted_rows(
    x: &[RInterval],
    rows: &[LinearAtom],
    free: &[usize],
) -> Option<(Rows, Vec<Option<usize>>)> {
    let pos: Vec<Option<usize>> = (0..x.len())
        .map(|i| free.iter().position(|&j| j == i))
        .collect();
    let mut sys = Rows {
        a: Vec::new(),
        b: Vec::new(),
        strict: Vec::new(),
    };
    let mut origin = Vec::new();
    let fb = super::relax::float_bounds(x);
    for (ri, r) in rows.iter().enumerate() {
        // Rows that hold on the whole box are left out (most of a leaf's phase rows): they
        // cannot make the system empty, and the tableau's size is what the time goes into.
        // The rigorous float test settles most of them; the exact range the rest.
        if super::relax::negative_on_box(&r.expr, &fb) {
            continue;
        }
        if let Some(range) = super::relax::linear_range(&r.expr, x) {
            let holds = match r.rel {
                Rel::Le => !range.hi.is_positive(),
                Rel::Lt => range.hi.is_negative(),
            };
            if holds {
                continue;
            }
        }
        let mut a = vec![Rational::zero(); free.len()];
        let mut k = r.expr.constant.clone();
        for (var, c) in &r.expr.terms {
            let Var::Input(j) = var else { return None };
            let j = *j;
            if j >= x.len() {
                return None;
            }
            k += c * &x[j].lo;
            if let Some(p) = pos[j] {
                a[p] += c;
            }
        }
        sys.a.push(a);
        sys.b.push(-k);
        sys.strict.push(r.rel == Rel::Lt);
        origin.push(Some(ri));
    }
    for (p, &i) in free.iter().enumerate() {
        let mut a = vec![Rational::zero(); free.len()];
        a[p] = Rational::one();
        sys.a.push(a);
        sys.b.push(&x[i].hi - &x[i].lo);
        sys.strict.push(false);
        origin.push(None);
    }
    Some((sys, origin))
}

/// Exactly: `y >= 0`, `y^T A >= 0`, `y^T b <= 0`, and `y^T b < 0` or `y_i > 0` on a strict
/// row. Then no `u >= 0` satisfies the rows: `0 <= y^T A u <= y^T b`, strictly if a strict row
/// has weight.
fn farkas_checks(sys: &Rows, y: &[Rational]) -> bool {
    if y.len() != sys.a.len() || y.iter().any(Signed::is_negative) {
        return false;
    }
    let n = sys.a.first().map_or(0, Vec::len);
    for j in 0..n {
        let s: Rational = y.iter().zip(&sys.a).map(|(yi, a)| yi * &a[j]).sum();
        if s.is_negative() {
            return false;
        }
    }
    let yb: Rational = y.iter().zip(&sys.b).map(|(yi, b)| yi * b).sum();
    let strict_weight = y
        .iter()
        .zip(&sys.strict)
        .any(|(yi, &s)| s && yi.is_positive());
    yb.is_negative() || (!yb.is_positive() && strict_weight)
}

/// Rows added per round of [`solve_lazily`].
const ROWS_PER_ROUND: usize = 16;

/// [`solve`] by constraint generation: start with the box rows, solve, add the rows the
/// sub-problem's point violates most, repeat. Sound both ways: a Farkas vector of a subset of
/// the rows (extended by zeros) is one of all rows, and the point is returned only when it
/// satisfies every row (the caller checks it once more against the original rows). A leaf's
/// thin piece has hundreds of phase rows of which a few decide; the full tableau's cost grows
/// with the square of the row count.
fn solve_lazily(sys: &Rows, n: usize, start: &[usize]) -> Option<Found> {
    let m = sys.a.len();
    let boxes = m - n;
    let mut chosen: Vec<usize> = start.iter().copied().filter(|&i| i < boxes).collect();
    chosen.extend(boxes..m);
    loop {
        let sub = Rows {
            a: chosen.iter().map(|&i| sys.a[i].clone()).collect(),
            b: chosen.iter().map(|&i| sys.b[i].clone()).collect(),
            strict: chosen.iter().map(|&i| sys.strict[i]).collect(),
        };
        match solve(&sub, n)? {
            Found::Farkas(y) => {
                let mut full = vec![Rational::zero(); m];
                for (k, &i) in chosen.iter().enumerate() {
                    full[i] = y.get(k).cloned().unwrap_or_default();
                }
                return Some(Found::Farkas(full));
            }
            Found::Point(u) => {
                let mut violated: Vec<(Rational, usize)> = (0..boxes)
                    .filter(|i| !chosen.contains(i))
                    .filter_map(|i| {
                        let v: Rational = sys.a[i]
                            .iter()
                            .zip(&u)
                            .map(|(a, x)| a * x)
                            .sum::<Rational>()
                            - &sys.b[i];
                        let bad = v.is_positive() || (sys.strict[i] && v.is_zero());
                        bad.then_some((v, i))
                    })
                    .collect();
                if violated.is_empty() {
                    return Some(Found::Point(u));
                }
                violated.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
                chosen.extend(violated.iter().take(ROWS_PER_ROUND).map(|(_, i)| *i));
            }
        }
    }
}

enum Found {
    Point(Vec<Rational>),
    Farkas(Vec<Rational>),
}

/// Dense integer-preserving tableau (Edmonds): every entry is `num / den` with one shared
/// denominator `den > 0`, the absolute value of the current basis' determinant over the
/// integer start tableau. A pivot is `t_ij <- (p t_ij - t_ic t_rj) / den` (an exact integer
/// division, by Sylvester's identity), then `den <- p`; no gcd is ever taken, which is where a
/// rational tableau spends most of its time. The cost row is kept the same way.
struct Tableau {
    t: Vec<Vec<BigInt>>,
    rhs: Vec<BigInt>,
    den: BigInt,
    basis: Vec<usize>,
}

/// A cost row over the tableau's denominator: value `num_j / den`.
type CostRow = Vec<BigInt>;

impl Tableau {
    /// `(p v - f w) / den`, exact.
    fn combine(p: &BigInt, v: &BigInt, f: &BigInt, w: &BigInt, den: &BigInt) -> BigInt {
        let mut x = p * v;
        if !f.is_zero() && !w.is_zero() {
            x -= f * w;
        }
        if den.is_one() {
            x
        } else {
            debug_assert!((&x % den).is_zero(), "Edmonds division not exact");
            x / den
        }
    }

    /// Pivot on `(r, c)`, updating the cost rows `costs` alike.
    fn pivot(&mut self, r: usize, c: usize, costs: &mut [&mut CostRow]) {
        let p = self.t[r][c].clone();
        let (row, rr) = (self.t[r].clone(), self.rhs[r].clone());
        let den = std::mem::take(&mut self.den);
        for i in 0..self.t.len() {
            if i == r {
                continue;
            }
            let f = self.t[i][c].clone();
            for (v, w) in self.t[i].iter_mut().zip(&row) {
                if !v.is_zero() || !(f.is_zero() || w.is_zero()) {
                    *v = Self::combine(&p, v, &f, w, &den);
                }
            }
            self.rhs[i] = Self::combine(&p, &self.rhs[i], &f, &rr, &den);
        }
        for d in costs.iter_mut() {
            let f = d[c].clone();
            for (v, w) in d.iter_mut().zip(&row) {
                if !v.is_zero() || !(f.is_zero() || w.is_zero()) {
                    *v = Self::combine(&p, v, &f, w, &den);
                }
            }
        }
        self.den = p;
        self.basis[r] = c;
        if self.den.is_negative() {
            // Same values with a positive denominator (only where a pivot element is negative:
            // driving an artificial out after phase 1).
            self.den = -std::mem::take(&mut self.den);
            for v in self.t.iter_mut().flatten().chain(self.rhs.iter_mut()) {
                *v = -std::mem::take(v);
            }
            for d in costs.iter_mut() {
                for v in d.iter_mut() {
                    *v = -std::mem::take(v);
                }
            }
        }
    }

    /// Reduced costs `c_j - c_B B^{-1} A_j` and the objective value `c_B x_B`, both over `den`
    /// (`cost` is integer: 0 and ±1 here).
    fn reduced(&self, cost: &[i8]) -> (CostRow, BigInt) {
        let mut d: CostRow = cost.iter().map(|&c| BigInt::from(c) * &self.den).collect();
        let mut val = BigInt::zero();
        for (i, &b) in self.basis.iter().enumerate() {
            match cost[b] {
                0 => continue,
                1 => {
                    for (dj, tij) in d.iter_mut().zip(&self.t[i]) {
                        *dj -= tij;
                    }
                    val += &self.rhs[i];
                }
                -1 => {
                    for (dj, tij) in d.iter_mut().zip(&self.t[i]) {
                        *dj += tij;
                    }
                    val -= &self.rhs[i];
                }
                k => {
                    let k = BigInt::from(k);
                    for (dj, tij) in d.iter_mut().zip(&self.t[i]) {
                        *dj -= &k * tij;
                    }
                    val += &k * &self.rhs[i];
                }
            }
        }
        (d, val)
    }

    /// Minimises `cost` over the columns `allowed`: Dantzig's rule (most negative reduced
    /// cost: few pivots), switching to Bland's rule (which cannot cycle) after a run of
    /// degenerate pivots. `None` at the pivot limit or when unbounded (cannot happen here:
    /// every variable is bounded). Values share `den > 0`, so comparing reduced costs is
    /// comparing numerators, and the ratio test compares `rhs_i / t_ic` by cross products.
    fn minimise(&mut self, cost: &[i8], allowed: &dyn Fn(usize) -> bool) -> Option<()> {
        let (mut d, _) = self.reduced(cost);
        let mut degenerate = 0usize;
        for _ in 0..MAX_PIVOTS {
            let bland = degenerate > DEGENERATE_RUN;
            let mut entering: Option<usize> = None;
            for j in (0..d.len()).filter(|&j| allowed(j) && d[j].is_negative()) {
                if bland {
                    entering = Some(j);
                    break;
                }
                if entering.is_none_or(|e| d[j] < d[e]) {
                    entering = Some(j);
                }
            }
            let Some(c) = entering else {
                return Some(());
            };
            let mut best: Option<usize> = None;
            for i in 0..self.t.len() {
                if !self.t[i][c].is_positive() {
                    continue;
                }
                let better = match best {
                    None => true,
                    Some(bi) => {
                        // rhs_i / t_ic against rhs_bi / t_bic, both denominators positive.
                        let lhs = &self.rhs[i] * &self.t[bi][c];
                        let rhs = &self.rhs[bi] * &self.t[i][c];
                        lhs < rhs || (lhs == rhs && self.basis[i] < self.basis[bi])
                    }
                };
                if better {
                    best = Some(i);
                }
            }
            let r = best?;
            if self.rhs[r].is_zero() {
                degenerate += 1;
            } else {
                degenerate = 0;
            }
            self.pivot(r, c, &mut [&mut d]);
        }
        None
    }
}

/// Columns: `n` inputs `u`, then `t`, then one slack per row (the last row is `t <= 1`), then
/// one artificial per row whose right-hand side is negative. Row `i` is scaled by the least
/// common multiple `L_i` of its denominators, so the start tableau is integer with the slack
/// (now `L_i s_i`) and artificial columns the identity; a slack's reduced cost is then
/// `1 / L_i` times the unscaled one, and the multipliers are scaled back by `L_i`.
fn solve(sys: &Rows, n: usize) -> Option<Found> {
    let m = sys.a.len() + 1;
    let t_col = n;
    let slack = n + 1;
    let negative: Vec<usize> = (0..sys.b.len())
        .filter(|&i| sys.b[i].is_negative())
        .collect();
    let art = slack + m;
    let cols = art + negative.len();
    if m * (cols + 1) > MAX_CELLS {
        return None;
    }
    let mut tab = Tableau {
        t: vec![vec![BigInt::zero(); cols]; m],
        rhs: vec![BigInt::zero(); m],
        den: BigInt::one(),
        basis: vec![0; m],
    };
    let mut scale: Vec<BigInt> = Vec::with_capacity(m);
    for i in 0..m {
        let (a, b, strict): (&[Rational], Rational, bool) = if i < sys.a.len() {
            (&sys.a[i], sys.b[i].clone(), sys.strict[i])
        } else {
            (&[], Rational::one(), false)
        };
        let l = a
            .iter()
            .chain(std::iter::once(&b))
            .fold(BigInt::one(), |l, v| l.lcm(v.denom()));
        let row = &mut tab.t[i];
        for (cell, v) in row.iter_mut().zip(a) {
            *cell = v.numer() * (&l / v.denom());
        }
        if strict || i == m - 1 {
            row[t_col] = l.clone();
        }
        row[slack + i] = BigInt::one();
        tab.rhs[i] = b.numer() * (&l / b.denom());
        tab.basis[i] = slack + i;
        scale.push(l);
    }
    for (k, &i) in negative.iter().enumerate() {
        for v in tab.t[i].iter_mut() {
            *v = -std::mem::take(v);
        }
        tab.rhs[i] = -std::mem::take(&mut tab.rhs[i]);
        tab.t[i][art + k] = BigInt::one();
        tab.basis[i] = art + k;
    }
    let farkas = |tab: &Tableau, d: &CostRow| -> Vec<Rational> {
        farkas_from(d, slack, sys.a.len())
            .iter()
            .zip(&scale)
            .map(|(dj, l)| Rational::new(dj * l, tab.den.clone()))
            .collect()
    };
    // Phase 1: minimise the artificials' sum.
    let mut cost = vec![0i8; cols];
    for c in cost.iter_mut().skip(art) {
        *c = 1;
    }
    tab.minimise(&cost, &|_| true)?;
    let (d, w) = tab.reduced(&cost);
    if w.is_positive() {
        return Some(Found::Farkas(farkas(&tab, &d)));
    }
    // Drive artificials (at level 0) out of the basis; a row with no other nonzero entry is
    // redundant and stays with its artificial pinned at 0 (artificials never enter again).
    for i in 0..m {
        if tab.basis[i] >= art {
            if let Some(c) = (0..art).find(|&j| !tab.t[i][j].is_zero()) {
                tab.pivot(i, c, &mut []);
            }
        }
    }
    // Phase 2: maximise `t`.
    let mut cost = vec![0i8; cols];
    cost[t_col] = -1;
    tab.minimise(&cost, &|j| j < art)?;
    let (d, val) = tab.reduced(&cost);
    if val.is_negative() {
        let mut u = vec![Rational::zero(); n];
        for (i, &b) in tab.basis.iter().enumerate() {
            if b < n {
                u[b] = Rational::new(tab.rhs[i].clone(), tab.den.clone());
            }
        }
        Some(Found::Point(u))
    } else {
        Some(Found::Farkas(farkas(&tab, &d)))
    }
}

/// The row multipliers read off the slack columns' reduced costs (checked by the caller).
fn farkas_from<T: Clone>(d: &[T], slack: usize, rows: usize) -> Vec<T> {
    d[slack..slack + rows].to_vec()
}
