//! The cover tree of a polynomial specification (docs/certificate.md, "Polynomial
//! specifications"): it shows that every point of the unsafe set `U` lies in the input region
//! and one disjunct of some group, whose network claims the group walk ([`crate::check`])
//! then checks. A node's state is a box `B`, linear facts `f(x) <= 0` over the inputs, the
//! literals assumed by the cases above it, and `U` simplified by those literals; the invariant
//! is that every point of `U` in the node's branch lies in `B`, satisfies every fact and every
//! assumed literal, and satisfies the simplified formula.

use crate::affine::{shown, Acc, InBox};
use crate::atom::{Atom, Key};
use crate::cert::GroupAtoms;
use crate::cert::{CEnd, CNode, CStep, Cover, FactorKind, JPoly, Sparse};
use crate::check::{sparse, x_form};
use crate::ncubev::{Nnf, Poly, PolyAtom, PolySpec};
use crate::number::parse_rational;
use crate::number::Num;
use num_rational::BigRational as Q;
use num_traits::{Signed, Zero};
use std::collections::HashMap;

/// Most conjunctions of a group leaf's residual formula.
pub const DNF_LIMIT: usize = 4096;

/// What a valid cover held.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counts {
    pub nodes: u64,
    pub cases: u64,
    pub derives: u64,
    pub relaxes: u64,
    pub empties: u64,
    pub leaves: u64,
}

#[derive(Clone)]
struct State {
    lo: Vec<Q>,
    hi: Vec<Q>,
    facts: Vec<Atom>,
    known: Vec<PolyAtom>,
    phi: Nnf,
}

const TRUE: Nnf = Nnf::And(Vec::new());
const FALSE: Nnf = Nnf::Or(Vec::new());

/// Checks the cover of `spec`'s unsafe set by the certificate's `groups`; the error names the
/// failing node (`root.case(pos).steps[2]`).
pub fn check(
    spec: &PolySpec,
    cover: &Cover,
    groups: &[GroupAtoms],
) -> Result<Counts, (String, String)> {
    let n = spec.inputs;
    let at = |s: &'static str| move |e: String| (s.to_string(), e);
    if cover.bx.len() != n {
        return Err(at("box")(format!(
            "{} intervals for {n} inputs",
            cover.bx.len()
        )));
    }
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for (l, h) in &cover.bx {
        lo.push(parse_rational(l).map_err(at("box"))?);
        hi.push(parse_rational(h).map_err(at("box"))?);
    }
    root_box_implied(&spec.unsafe_set, &lo, &hi).map_err(at("box"))?;
    let st = State {
        lo,
        hi,
        facts: Vec::new(),
        known: Vec::new(),
        phi: simplify(&spec.unsafe_set, None),
    };
    let mut w = Walker {
        n,
        m: spec.outputs,
        groups,
        counts: Counts::default(),
    };
    w.node(&cover.root, st, "root")?;
    Ok(w.counts)
}

/// Every bound of the root box is implied by a top-level single-input linear literal of `U`.
fn root_box_implied(u: &Nnf, lo: &[Q], hi: &[Q]) -> Result<(), String> {
    let mut units = Vec::new();
    top_level(u, &mut units);
    for i in 0..lo.len() {
        let (mut has_lo, mut has_hi) = (false, false);
        for a in &units {
            let Some(Atom { x, y, k, .. }) = linear(a, lo.len()) else {
                continue;
            };
            if let ([(v, c)], true) = (x.as_slice(), y.is_empty()) {
                if *v == i {
                    // c x + k <= 0: x <= -k/c for c > 0, x >= -k/c for c < 0.
                    let b = -&k / c;
                    has_hi |= c.is_positive() && hi[i] >= b;
                    has_lo |= c.is_negative() && lo[i] <= b;
                }
            }
        }
        if !(has_lo && has_hi) {
            return Err(format!(
                "input {i}: [{}, {}] is not implied by the unsafe set's top-level bounds",
                lo[i], hi[i]
            ));
        }
    }
    Ok(())
}

fn top_level<'a>(f: &'a Nnf, out: &mut Vec<&'a PolyAtom>) {
    match f {
        Nnf::Atom(a) => out.push(a),
        Nnf::And(v) => v.iter().for_each(|g| top_level(g, out)),
        Nnf::Or(_) => {}
    }
}

/// The atom as a linear atom over `X` (variables `< n`) and `Y`, if its degree is at most 1.
fn linear(a: &PolyAtom, n: usize) -> Option<Atom> {
    let mut at = Atom {
        x: Vec::new(),
        y: Vec::new(),
        k: Q::zero(),
        strict: a.strict,
    };
    for (m, c) in &a.poly.0 {
        match m.as_slice() {
            [] => at.k = c.clone(),
            [(v, 1)] if *v < n => at.x.push((*v, c.clone())),
            [(v, 1)] => at.y.push((v - n, c.clone())),
            _ => return None,
        }
    }
    Some(at)
}

/// `a = λ p` with `λ > 0`.
fn positive_multiple(a: &Poly, p: &Poly) -> bool {
    let Some(((m0, a0), (p0m, p0))) = a.0.iter().next().zip(p.0.iter().next()) else {
        return false;
    };
    if m0 != p0m || a.0.len() != p.0.len() {
        return false;
    }
    let l = a0 / p0;
    l.is_positive()
        && a.0
            .iter()
            .zip(&p.0)
            .all(|((ma, ca), (mp, cp))| ma == mp && *ca == &l * cp)
}

/// Whether the literal `l` implies the atom `a` (`Some(true)`), its negation (`Some(false)`),
/// or neither.
fn implied_by(l: &PolyAtom, a: &PolyAtom) -> Option<bool> {
    // l: p ⋈ 0 with a = λ p: a holds when l does, unless a is strict and l is not.
    if positive_multiple(&a.poly, &l.poly) && (l.strict || !a.strict) {
        return Some(true);
    }
    let na = a.negated();
    (positive_multiple(&na.poly, &l.poly) && (l.strict || !na.strict)).then_some(false)
}

/// `f` with the atoms that `l` decides (and those without variables) replaced by their values
/// (`And []` true, `Or []` false).
fn simplify(f: &Nnf, l: Option<&PolyAtom>) -> Nnf {
    let (is_and, parts) = match f {
        Nnf::Atom(a) => {
            let value = match a.poly.as_constant() {
                Some(c) => Some(c.is_negative() || (c.is_zero() && !a.strict)),
                None => l.and_then(|l| implied_by(l, a)),
            };
            return match value {
                Some(true) => TRUE,
                Some(false) => FALSE,
                None => f.clone(),
            };
        }
        Nnf::And(v) => (true, v),
        Nnf::Or(v) => (false, v),
    };
    let (unit, absorbing) = if is_and { (TRUE, FALSE) } else { (FALSE, TRUE) };
    let mut out = Vec::new();
    for g in parts {
        match simplify(g, l) {
            h if h == absorbing => return absorbing,
            h if h == unit => {}
            h => out.push(h),
        }
    }
    match (out.len(), is_and) {
        (1, _) => out.pop().expect("one"),
        (_, true) => Nnf::And(out),
        (_, false) => Nnf::Or(out),
    }
}

/// The DNF of a formula of linear atoms: conjunctions without repeated atoms, and without an
/// atom together with its negation (such a conjunction is empty). `Err` past [`DNF_LIMIT`] or
/// on a nonlinear atom.
fn dnf(f: &Nnf, n: usize) -> Result<Vec<Vec<Atom>>, String> {
    Ok(match f {
        Nnf::Atom(a) => {
            let at = linear(a, n).ok_or("a nonlinear literal is left undecided")?;
            vec![vec![at]]
        }
        Nnf::Or(v) => {
            let mut out = Vec::new();
            for g in v {
                out.extend(dnf(g, n)?);
                if out.len() > DNF_LIMIT {
                    return Err(format!("more than {DNF_LIMIT} DNF conjunctions"));
                }
            }
            out
        }
        Nnf::And(v) => {
            let mut acc: Vec<Vec<Atom>> = vec![Vec::new()];
            for g in v {
                let d = dnf(g, n)?;
                let mut next = Vec::new();
                for a in &acc {
                    'b: for b in &d {
                        let mut c = a.clone();
                        for at in b {
                            if c.iter().any(|x| complementary(x, at)) {
                                continue 'b;
                            }
                            if !c.contains(at) {
                                c.push(at.clone());
                            }
                        }
                        next.push(c);
                        if next.len() > DNF_LIMIT {
                            return Err(format!("more than {DNF_LIMIT} DNF conjunctions"));
                        }
                    }
                }
                acc = next;
            }
            acc
        }
    })
}

/// `a` is the negation of `b`: a positive multiple of it, strictness included.
fn complementary(a: &Atom, b: &Atom) -> bool {
    let neg = b.negated();
    a.strict == neg.strict && a.key() == neg.key()
}

fn affine_poly(a: &Atom) -> Poly {
    let mut p = Poly::constant(a.k.clone());
    for (i, c) in &a.x {
        p = p.add(&Poly::var(*i).mul(&Poly::constant(c.clone())));
    }
    p
}

/// Largest exponent in a case atom (its expansion costs the exponent's count of products).
pub const MAX_EXPONENT: u32 = 64;

fn poly_of(j: &JPoly, vars: usize) -> Result<PolyAtom, String> {
    let mut p = Poly::default();
    for (m, c) in &j.terms {
        let ok = m.windows(2).all(|w| w[0].0 < w[1].0)
            && m.iter()
                .all(|(v, e)| *v < vars && (1..=MAX_EXPONENT).contains(e));
        let c = parse_rational(c)?;
        if !ok || c.is_zero() {
            return Err(format!("a monomial's variables are not increasing or out of range, an exponent is outside 1..={MAX_EXPONENT}, or its coefficient is zero"));
        }
        let mono = m.iter().fold(Poly::constant(c), |acc, (v, e)| {
            (0..*e).fold(acc, |acc, _| acc.mul(&Poly::var(*v)))
        });
        p = p.add(&mono);
    }
    Ok(PolyAtom {
        poly: p,
        strict: j.strict,
    })
}

struct Walker<'a> {
    n: usize,
    m: usize,
    groups: &'a [GroupAtoms],
    counts: Counts,
}

impl Walker<'_> {
    fn node(&mut self, node: &CNode, mut st: State, path: &str) -> Result<(), (String, String)> {
        self.counts.nodes += 1;
        for (s, step) in node.steps.iter().enumerate() {
            let fail = |e: String| (format!("{path}.steps[{s}]"), e);
            let fact = match step {
                CStep::Derive(d) => {
                    self.counts.derives += 1;
                    let row = d.row.read(self.n, 0).map_err(fail)?;
                    if row.strict {
                        return Err(fail("a derived row is not strict".into()));
                    }
                    // For x in B with every fact f_i(x) <= 0:
                    // -row(x) >= -row(x) + Σ y_i f_i(x) >= min >= 0.
                    let (min, _) = combine(&st, &d.y, Some(&row)).map_err(fail)?;
                    if min.is_negative() {
                        return Err(fail(format!(
                            "bound check fails: minimum {} < 0",
                            shown(&min)
                        )));
                    }
                    row
                }
                CStep::Relax(r) => {
                    self.counts.relaxes += 1;
                    let lit = st.known.get(r.lit).ok_or_else(|| {
                        fail(format!(
                            "literal {} is not assumed ({} are)",
                            r.lit,
                            st.known.len()
                        ))
                    })?;
                    let row = r.row.read(self.n, 0).map_err(fail)?;
                    // p - row - Σ λ f_a f_b - Σ λ s^2 = c: with every f <= 0 and p ⋈ 0,
                    // row = p - c - (non-negative terms) <= p ⋈ 0 (strict if p < 0 or c > 0).
                    let mut acc = lit.poly.add(&affine_poly(&row).neg());
                    for (l, a, b) in &r.products {
                        let l = positive(l).map_err(fail)?;
                        let fa = factor(&st, *a).map_err(fail)?;
                        let fb = factor(&st, *b).map_err(fail)?;
                        acc = acc.add(&fa.mul(&fb).mul(&Poly::constant(-l)));
                    }
                    for (l, s) in &r.squares {
                        let l = positive(l).map_err(fail)?;
                        let s = s.read(self.n, 0).map_err(fail)?;
                        if s.strict {
                            return Err(fail("a square's form is marked strict".into()));
                        }
                        let s = affine_poly(&s);
                        acc = acc.add(&s.mul(&s).mul(&Poly::constant(-l)));
                    }
                    let c = acc.as_constant().ok_or_else(|| {
                        fail("the literal minus the row is not the sum of the given non-negative terms and a constant".into())
                    })?;
                    if c.is_negative() || (row.strict && !lit.strict && c.is_zero()) {
                        return Err(fail(format!(
                            "the remainder {c} is negative, or zero with a strict row from a non-strict literal"
                        )));
                    }
                    row
                }
            };
            add_fact(&mut st, fact);
        }
        match &node.end {
            CEnd::Case(c) => {
                self.counts.cases += 1;
                let a =
                    poly_of(&c.atom, self.n + self.m).map_err(|e| (format!("{path}.case"), e))?;
                for (side, lit) in [("pos", a.clone()), ("neg", a.negated())] {
                    let mut s2 = st.clone();
                    s2.phi = simplify(&s2.phi, Some(&lit));
                    s2.known.push(lit);
                    self.node(
                        if side == "pos" { &c.pos } else { &c.neg },
                        s2,
                        &format!("{path}.case({side})"),
                    )?;
                }
                Ok(())
            }
            CEnd::Empty(y) => {
                self.counts.empties += 1;
                let fail = |e: String| (format!("{path}.empty"), e);
                let (min, strict) = combine(&st, y, None).map_err(fail)?;
                if min.is_positive() || (min.is_zero() && strict) {
                    Ok(())
                } else {
                    Err(fail(format!("Farkas check fails: minimum {}", shown(&min))))
                }
            }
            // False, or (over linear atoms) every DNF conjunction holds an atom and its negation.
            CEnd::False if st.phi == FALSE || dnf(&st.phi, self.n).is_ok_and(|d| d.is_empty()) => {
                Ok(())
            }
            CEnd::False => Err((
                format!("{path}.false"),
                "the residual formula is not false".into(),
            )),
            CEnd::Group(g) => {
                self.counts.leaves += 1;
                self.leaf(&st, *g)
                    .map_err(|e| (format!("{path}.group({g})"), e))
            }
        }
    }

    /// Every point of the branch lies in group `g`'s input region and one of its disjuncts.
    fn leaf(&self, st: &State, g: usize) -> Result<(), String> {
        let (input, disjuncts) = self.groups.get(g).ok_or("no such group")?;
        let mut facts: HashMap<Key, bool> = HashMap::new();
        for f in &st.facts {
            *facts.entry(f.key()).or_insert(false) |= f.strict;
        }
        // An atom is implied by a fact or a literal of the conjunction that is a positive
        // multiple of it (strict only where that one is), or, bounding one input, by the box.
        let implied = |a: &Atom, strict: bool, c: &HashMap<Key, bool>| {
            let k = a.key();
            let by = |m: &HashMap<Key, bool>| m.get(&k).is_some_and(|s| *s || !strict);
            by(&facts)
                || by(c)
                || a.input_bound()
                    .is_some_and(|(i, upper, b)| match (upper, strict) {
                        (true, false) => st.hi[i] <= b,
                        (true, true) => st.hi[i] < b,
                        (false, false) => st.lo[i] >= b,
                        (false, true) => st.lo[i] > b,
                    })
        };
        let none = HashMap::new();
        // The group's input atoms are refuted without their strictness (docs/certificate.md).
        if let Some(i) = input.iter().position(|a| !implied(a, false, &none)) {
            return Err(format!(
                "input atom {i} of the group is not implied by the facts or the box"
            ));
        }
        let conjunctions = dnf(&st.phi, self.n)?;
        for (ci, c) in conjunctions.iter().enumerate() {
            let mut keys: HashMap<Key, bool> = HashMap::new();
            for a in c {
                *keys.entry(a.key()).or_insert(false) |= a.strict;
            }
            if !disjuncts
                .iter()
                .any(|d| d.iter().all(|a| implied(a, a.strict, &keys)))
            {
                let shown: Vec<String> = c.iter().map(crate::cover::show).collect();
                return Err(format!(
                    "conjunction {ci} of the residual formula's DNF ({} conjunctions) is in no disjunct of the group: {}",
                    conjunctions.len(),
                    shown.join(" and ")
                ));
            }
        }
        Ok(())
    }
}

fn positive(s: &str) -> Result<Q, String> {
    let v = parse_rational(s)?;
    match v.is_positive() {
        true => Ok(v),
        false => Err(format!("multiplier {v} is not positive")),
    }
}

/// The non-positive affine form a factor names.
fn factor(st: &State, (kind, j): (FactorKind, usize)) -> Result<Poly, String> {
    let bound = |v: &[Q]| v.get(j).cloned().ok_or(format!("no input {j}"));
    Ok(match kind {
        FactorKind::F => affine_poly(st.facts.get(j).ok_or(format!("no fact {j}"))?),
        FactorKind::Lo => Poly::constant(bound(&st.lo)?).add(&Poly::var(j).neg()),
        FactorKind::Hi => Poly::var(j).add(&Poly::constant(-bound(&st.hi)?)),
    })
}

/// `min over B of (Σ y_i f_i(x) - row(x))` (without `row` if `None`; item 6's minimum, possibly
/// unreduced), and whether a strict fact has weight.
fn combine(st: &State, y: &Sparse, row: Option<&Atom>) -> Result<(Q, bool), String> {
    let n = st.lo.len();
    let mut acc = Acc::new(n);
    let mut strict = false;
    for (i, w) in sparse(y, st.facts.len())? {
        acc.add_q(&w, &x_form(&st.facts[i], n));
        strict |= st.facts[i].strict;
    }
    if let Some(r) = row {
        acc.add_q(&Num::Q(-Q::from_integer(1.into())), &x_form(r, n));
    }
    Ok((acc.min(&InBox::new(&st.lo, &st.hi)), strict))
}

/// Appends a fact; one bounding a single input also tightens the box (its closure).
fn add_fact(st: &mut State, f: Atom) {
    if let Some((i, upper, b)) = f.input_bound() {
        if upper && b < st.hi[i] {
            st.hi[i] = b;
        } else if !upper && b > st.lo[i] {
            st.lo[i] = b;
        }
    }
    st.facts.push(f);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(n: i64) -> Q {
        Q::from_integer(n.into())
    }

    /// `c0 + c1 x0 + c2 x0^2` as an atom.
    fn atom(c: [i64; 3], strict: bool) -> PolyAtom {
        let mut p = Poly::default();
        for (e, c) in c.iter().enumerate() {
            if *c != 0 {
                let m = if e == 0 { vec![] } else { vec![(0, e as u32)] };
                p.0.insert(m, q(*c));
            }
        }
        PolyAtom { poly: p, strict }
    }

    #[test]
    fn a_literal_implies_its_positive_multiples_only_with_compatible_strictness() {
        let p = atom([1, -2, 1], false); // (x - 1)^2 <= 0
        let p2 = atom([2, -4, 2], false);
        let strict = atom([2, -4, 2], true);
        assert_eq!(implied_by(&p, &p2), Some(true));
        // p <= 0 does not give 2p < 0, but 2p < 0 gives p <= 0.
        assert_eq!(implied_by(&p, &strict), None);
        assert_eq!(implied_by(&strict, &p), Some(true));
        // -p < 0 is the negation of p <= 0: it decides p false.
        assert_eq!(implied_by(&p.negated(), &p), Some(false));
        assert_eq!(implied_by(&p, &p.negated()), Some(false));
        // A negative multiple is another atom.
        assert_eq!(implied_by(&atom([-1, 2, -1], false), &p), None);
        // Nor does a zero polynomial match anything.
        assert_eq!(implied_by(&atom([0, 0, 0], false), &p), None);
    }

    #[test]
    fn simplification_folds_constants_and_decided_atoms() {
        let a = atom([0, 1, 0], false); // x <= 0
        let b = atom([-1, 0, 1], true); // x^2 - 1 < 0
        let f = Nnf::And(vec![
            Nnf::Atom(atom([-1, 0, 0], true)), // -1 < 0: true
            Nnf::Or(vec![Nnf::Atom(a.clone()), Nnf::Atom(b.clone())]),
        ]);
        assert_eq!(
            simplify(&f, None),
            Nnf::Or(vec![Nnf::Atom(a.clone()), Nnf::Atom(b.clone())])
        );
        assert_eq!(simplify(&f, Some(&a)), TRUE);
        assert_eq!(simplify(&f, Some(&a.negated())), Nnf::Atom(b.clone()));
        let g = Nnf::And(vec![Nnf::Atom(atom([0, 0, 0], true)), Nnf::Atom(a)]); // 0 < 0: false
        assert_eq!(simplify(&g, None), FALSE);
    }

    #[test]
    fn the_dnf_drops_contradictions_and_refuses_nonlinear_literals() {
        let a = atom([1, 1, 0], false);
        let f = Nnf::And(vec![
            Nnf::Or(vec![
                Nnf::Atom(a.clone()),
                Nnf::Atom(atom([3, 0, 0], false)),
            ]),
            Nnf::Atom(a.negated()),
        ]);
        // (a | 3 <= 0) & !a: the first conjunction {a, !a} is empty; {3 <= 0, !a} stays.
        let d = dnf(&f, 1).unwrap();
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].len(), 2);
        assert!(dnf(&Nnf::Atom(atom([0, 0, 1], false)), 1).is_err());
    }

    #[test]
    fn case_atoms_are_read_with_bounded_exponents() {
        let j = |e: u32| JPoly {
            terms: vec![(vec![(0, e)], "1".into()), (vec![], "-1".into())],
            strict: false,
        };
        assert_eq!(poly_of(&j(2), 1).unwrap(), atom([-1, 0, 1], false));
        assert!(poly_of(&j(0), 1).is_err());
        assert!(poly_of(&j(MAX_EXPONENT + 1), 1).is_err());
        assert!(poly_of(&j(u32::MAX), 1).is_err());
        // A variable out of range, and a zero coefficient.
        assert!(poly_of(&j(1), 0).is_err());
        let zero = JPoly {
            terms: vec![(vec![(0, 1)], "0".into())],
            strict: false,
        };
        assert!(poly_of(&zero, 1).is_err());
    }

    #[test]
    fn the_root_box_must_contain_the_top_level_bounds() {
        // 0 <= x & x <= 2 & x^2 <= 1
        let u = Nnf::And(vec![
            Nnf::Atom(atom([0, -1, 0], false)),
            Nnf::Atom(atom([-2, 1, 0], false)),
            Nnf::Atom(atom([-1, 0, 1], false)),
        ]);
        assert!(root_box_implied(&u, &[q(0)], &[q(2)]).is_ok());
        assert!(root_box_implied(&u, &[q(-1)], &[q(3)]).is_ok());
        assert!(root_box_implied(&u, &[q(0)], &[q(1)]).is_err());
        assert!(root_box_implied(&u, &[q(1)], &[q(2)]).is_err());
    }
}
