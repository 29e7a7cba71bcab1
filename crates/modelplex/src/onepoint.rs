//! ModelPlex "Optimization 1": eliminate existentials by the one-point rule
//! `\exists x (x = t & P(x)) <-> P(t)` (x not free in t), after distributing `\exists` over `|`.

use crate::fol::{self, Fresh};
use logic::ast::{CmpOp, Formula, Term};
use std::collections::{BTreeMap, BTreeSet};

pub fn eliminate(f: Formula, fresh: &mut Fresh) -> Formula {
    match f {
        Formula::Exists(vs, body) => {
            let body = eliminate(*body, fresh);
            exists(vs, body, fresh)
        }
        Formula::And(a, b) => Formula::And(
            Box::new(eliminate(*a, fresh)),
            Box::new(eliminate(*b, fresh)),
        ),
        Formula::Or(a, b) => Formula::Or(
            Box::new(eliminate(*a, fresh)),
            Box::new(eliminate(*b, fresh)),
        ),
        Formula::Not(a) => Formula::Not(Box::new(eliminate(*a, fresh))),
        Formula::Imply(a, b) => Formula::Imply(
            Box::new(eliminate(*a, fresh)),
            Box::new(eliminate(*b, fresh)),
        ),
        Formula::Forall(vs, body) => Formula::Forall(vs, Box::new(eliminate(*body, fresh))),
        other => other,
    }
}

fn exists(vs: Vec<String>, body: Formula, fresh: &mut Fresh) -> Formula {
    let mut body = body;
    // Innermost binder first, so that `\exists x \exists y B` treats `y` before `x`.
    for v in vs.into_iter().rev() {
        body = exists_one(&v, body, fresh);
    }
    body
}

/// `\exists v body`, with the quantifier eliminated where one of these equivalences applies:
/// * `v` not free: `\exists v B <-> B` (the reals are non-empty);
/// * a pin: when `B` implies `v = t` (syntactically, see [`pins`]) with `v` not free in `t`,
///   `\exists v B <-> B[v := t]` — the one-point rule generalised to equations that hold on
///   every disjunctive branch;
/// * distribution: `\exists v (A | B) <-> \exists v A | \exists v B`, and conjuncts without `v`
///   move out of the quantifier;
/// * interval bounds: `\exists v (l1 <= v & v <= u1 & ...) <->` every lower bound is below every
///   upper bound (Fourier-Motzkin for one variable with unit coefficients).
fn exists_one(v: &str, body: Formula, fresh: &mut Fresh) -> Formula {
    if !fol::free_vars(&body).contains(v) {
        return body;
    }
    if let Some(t) = pins(&body, v) {
        let mut s = BTreeMap::new();
        s.insert(v.to_string(), t);
        return fol::subst_formula(&body, &s, fresh);
    }
    if let Formula::Or(a, b) = body {
        return Formula::Or(
            Box::new(exists_one(v, *a, fresh)),
            Box::new(exists_one(v, *b, fresh)),
        );
    }
    let mut parts = Vec::new();
    flatten_and(body, &mut parts);
    let (with, without): (Vec<Formula>, Vec<Formula>) = parts
        .into_iter()
        .partition(|p| fol::free_vars(p).contains(v));
    let inner = if let Some(i) = with.iter().position(|p| matches!(p, Formula::Or(..))) {
        // Distribute one disjunction over the other conjuncts that mention v.
        let mut rest = with;
        let Formula::Or(a, b) = rest.remove(i) else {
            unreachable!()
        };
        let mut left = rest.clone();
        left.push(*a);
        let mut right = rest;
        right.push(*b);
        Formula::Or(
            Box::new(exists_one(v, rebuild_and(left), fresh)),
            Box::new(exists_one(v, rebuild_and(right), fresh)),
        )
    } else {
        interval_bounds(v, &with)
            .unwrap_or_else(|| Formula::Exists(vec![v.to_string()], Box::new(rebuild_and(with))))
    };
    let mut out = without;
    out.push(inner);
    rebuild_and(out)
}

/// A term `t` such that `f` implies `v = t` on every branch, when there is one.
fn pins(f: &Formula, v: &str) -> Option<Term> {
    match f {
        Formula::Cmp(CmpOp::Eq, l, r) => isolate(l, r, v),
        Formula::And(a, b) => pins(a, v).or_else(|| pins(b, v)),
        Formula::Or(a, b) => {
            let t = pins(a, v)?;
            (pins(b, v)? == t).then_some(t)
        }
        Formula::Exists(vs, body) => {
            let t = pins(body, v)?;
            let mut tv = BTreeSet::new();
            fol::term_vars(&t, &mut tv);
            (!vs.iter().any(|x| x == v || tv.contains(x))).then_some(t)
        }
        _ => None,
    }
}

/// `\exists v` of a conjunction of bounds `l <= v`, `v < u`, ... on `v` alone.
fn interval_bounds(v: &str, conjuncts: &[Formula]) -> Option<Formula> {
    let mut lower: Vec<(Term, bool)> = Vec::new(); // (bound, strict)
    let mut upper: Vec<(Term, bool)> = Vec::new();
    for c in conjuncts {
        let Formula::Cmp(op, a, b) = c else {
            return None;
        };
        let is_v = |t: &Term| matches!(t, Term::Var(x) if x == v);
        let (bound, v_on_left) = match (is_v(a), is_v(b)) {
            (true, false) if !contains(b, v) => (b.clone(), true),
            (false, true) if !contains(a, v) => (a.clone(), false),
            _ => return None,
        };
        // Normalise to `v op bound`.
        let op = if v_on_left { *op } else { crate::flip(*op) };
        match op {
            CmpOp::Le => upper.push((bound, false)),
            CmpOp::Lt => upper.push((bound, true)),
            CmpOp::Ge => lower.push((bound, false)),
            CmpOp::Gt => lower.push((bound, true)),
            CmpOp::Eq | CmpOp::Ne => return None,
        }
    }
    let mut out = Vec::new();
    for (l, ls) in &lower {
        for (u, us) in &upper {
            let op = if *ls || *us { CmpOp::Lt } else { CmpOp::Le };
            out.push(Formula::Cmp(op, l.clone(), u.clone()));
        }
    }
    Some(rebuild_and(out))
}

pub fn flatten_and(f: Formula, out: &mut Vec<Formula>) {
    match f {
        Formula::And(a, b) => {
            flatten_and(*a, out);
            flatten_and(*b, out);
        }
        other => out.push(other),
    }
}

pub fn rebuild_and(parts: Vec<Formula>) -> Formula {
    let mut it = parts.into_iter().rev();
    let Some(last) = it.next() else {
        return Formula::True;
    };
    it.fold(last, |acc, p| Formula::And(Box::new(p), Box::new(acc)))
}

fn contains(t: &Term, v: &str) -> bool {
    let mut s = BTreeSet::new();
    fol::term_vars(t, &mut s);
    s.contains(v)
}

/// Solves `l = r` for `v` when `v` occurs exactly once as a summand with coefficient +1 or -1.
fn isolate(l: &Term, r: &Term, v: &str) -> Option<Term> {
    let mut summands = Vec::new();
    summands_of(l, true, &mut summands);
    summands_of(r, false, &mut summands);
    let mut pos = None;
    let mut scale: Option<logic::Rational> = None;
    for (i, (_, t)) in summands.iter().enumerate() {
        if contains(t, v) {
            if pos.is_some() {
                return None;
            }
            scale = match t {
                Term::Var(x) if x == v => None,
                // c*v or v*c with a nonzero numeric c
                Term::Mul(a, b) => match (&**a, &**b) {
                    (Term::Number(c), Term::Var(x)) | (Term::Var(x), Term::Number(c))
                        if x == v && !num_traits::Zero::is_zero(c) =>
                    {
                        Some(c.clone())
                    }
                    _ => return None,
                },
                _ => return None,
            };
            pos = Some(i);
        }
    }
    let (sign, _) = summands.remove(pos?);
    // sign*v + sum(rest) = 0  =>  v = -sign * sum(rest)
    let mut acc: Option<Term> = None;
    for (s, t) in summands {
        // move to the other side: flip relative to v's sign
        let positive = s != sign;
        acc = Some(match (acc, positive) {
            (None, true) => t,
            (None, false) => Term::Neg(Box::new(t)),
            (Some(a), true) => Term::Add(Box::new(a), Box::new(t)),
            (Some(a), false) => Term::Sub(Box::new(a), Box::new(t)),
        });
    }
    let solved = acc.unwrap_or_else(|| Term::int(0));
    Some(match scale {
        None => solved,
        Some(c) => Term::Div(Box::new(solved), Box::new(Term::Number(c))),
    })
}

/// The summands of `t` with their sign, as they stand on the left (`left = true`) of `= 0`.
fn summands_of(t: &Term, left: bool, out: &mut Vec<(bool, Term)>) {
    match t {
        Term::Add(a, b) => {
            summands_of(a, left, out);
            summands_of(b, left, out);
        }
        Term::Sub(a, b) => {
            summands_of(a, left, out);
            summands_of(b, !left, out);
        }
        other => out.push((left, other.clone())),
    }
}

/// Eliminates the existentials in positive positions (under `&`, `|`, `\exists` only) with the
/// equivalences of [`exists_one`], without the syntactic simplification that produced the
/// monitor; the correctness check proves the monitor against this quantifier-free form.
pub fn instantiate_positive(f: Formula, fresh: &mut Fresh) -> Formula {
    match f {
        Formula::And(a, b) => Formula::And(
            Box::new(instantiate_positive(*a, fresh)),
            Box::new(instantiate_positive(*b, fresh)),
        ),
        Formula::Or(a, b) => Formula::Or(
            Box::new(instantiate_positive(*a, fresh)),
            Box::new(instantiate_positive(*b, fresh)),
        ),
        // The pinning substitution keeps the equation (it becomes `t = t`), so what is checked
        // against the simplified monitor still contains every constraint of the chase.
        Formula::Exists(vs, body) => {
            let body = instantiate_positive(*body, fresh);
            exists(vs, body, fresh)
        }
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(n: &str) -> Term {
        Term::var(n)
    }

    #[test]
    fn isolates_linear_occurrences() {
        // tpost = t + t_  =>  t_ = tpost - t
        let l = v("tpost");
        let r = Term::Add(Box::new(v("t")), Box::new(v("t_")));
        let t = isolate(&l, &r, "t_").unwrap();
        assert_eq!(t, Term::Sub(Box::new(v("tpost")), Box::new(v("t"))));
        // x*x = y: not isolable
        let sq = Term::Mul(Box::new(v("x")), Box::new(v("x")));
        assert!(isolate(&sq, &v("y"), "x").is_none());
    }

    #[test]
    fn one_point_removes_pinned_existentials() {
        let f = Formula::Exists(
            vec!["a_0".into()],
            Box::new(Formula::And(
                Box::new(Formula::Cmp(CmpOp::Le, v("a_0"), v("A"))),
                Box::new(Formula::Cmp(CmpOp::Eq, v("apost"), v("a_0"))),
            )),
        );
        let g = crate::simplify::simplify(eliminate(f, &mut Fresh::default()));
        assert_eq!(g, Formula::Cmp(CmpOp::Le, v("apost"), v("A")));
    }
}
