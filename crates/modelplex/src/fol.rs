//! First-order helpers the chase needs: free variables, capture-avoiding substitution, fresh names.
//! They work on modality-free formulas only: the chase eliminates programs from the inside out, so
//! every formula it substitutes into is first order.

use logic::ast::{Formula, Term};
use std::collections::{BTreeMap, BTreeSet};

pub fn term_vars(t: &Term, out: &mut BTreeSet<String>) {
    match t {
        Term::Var(v) | Term::DiffSymbol(v) => {
            out.insert(v.clone());
        }
        Term::FuncApp(_, args) => args.iter().for_each(|a| term_vars(a, out)),
        Term::Number(_) | Term::Dot(_) => {}
        Term::Neg(a) | Term::Differential(a) => term_vars(a, out),
        Term::Add(a, b)
        | Term::Sub(a, b)
        | Term::Mul(a, b)
        | Term::Div(a, b)
        | Term::Pow(a, b)
        | Term::Pair(a, b) => {
            term_vars(a, out);
            term_vars(b, out);
        }
    }
}

/// Free variables of a first-order formula.
pub fn free_vars(f: &Formula) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    free_into(f, &mut out);
    out
}

fn free_into(f: &Formula, out: &mut BTreeSet<String>) {
    match f {
        Formula::True | Formula::False => {}
        Formula::Cmp(_, a, b) => {
            term_vars(a, out);
            term_vars(b, out);
        }
        Formula::Pred(_, Some(args)) => args.iter().for_each(|a| term_vars(a, out)),
        Formula::Pred(_, None) => {}
        Formula::Not(a) | Formula::Differential(a) => free_into(a, out),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            free_into(a, out);
            free_into(b, out);
        }
        Formula::Forall(vs, body) | Formula::Exists(vs, body) => {
            let mut inner = BTreeSet::new();
            free_into(body, &mut inner);
            for v in vs {
                inner.remove(v);
            }
            out.extend(inner);
        }
        Formula::Box(..) | Formula::Diamond(..) | Formula::Refines(..) | Formula::ProgEq(..) => {
            unreachable!("fol::free_vars on a modal formula")
        }
    }
}

pub fn subst_term(t: &Term, s: &BTreeMap<String, Term>) -> Term {
    let b = |x: &Term| Box::new(subst_term(x, s));
    match t {
        Term::Var(v) => s.get(v).cloned().unwrap_or_else(|| t.clone()),
        Term::Number(_) | Term::Dot(_) | Term::DiffSymbol(_) => t.clone(),
        Term::FuncApp(n, args) => {
            Term::FuncApp(n.clone(), args.iter().map(|a| subst_term(a, s)).collect())
        }
        Term::Neg(a) => Term::Neg(b(a)),
        Term::Differential(a) => Term::Differential(b(a)),
        Term::Add(x, y) => Term::Add(b(x), b(y)),
        Term::Sub(x, y) => Term::Sub(b(x), b(y)),
        Term::Mul(x, y) => Term::Mul(b(x), b(y)),
        Term::Div(x, y) => Term::Div(b(x), b(y)),
        Term::Pow(x, y) => Term::Pow(b(x), b(y)),
        Term::Pair(x, y) => Term::Pair(b(x), b(y)),
    }
}

/// Simultaneous capture-avoiding substitution of variables by terms in a first-order formula.
/// A binder that would capture a free variable of a substituted term is renamed first.
pub fn subst_formula(f: &Formula, s: &BTreeMap<String, Term>, fresh: &mut Fresh) -> Formula {
    let rec = |g: &Formula, fresh: &mut Fresh| Box::new(subst_formula(g, s, fresh));
    match f {
        Formula::True | Formula::False => f.clone(),
        Formula::Cmp(op, a, b) => Formula::Cmp(*op, subst_term(a, s), subst_term(b, s)),
        Formula::Pred(n, args) => Formula::Pred(
            n.clone(),
            args.as_ref()
                .map(|a| a.iter().map(|t| subst_term(t, s)).collect()),
        ),
        Formula::Not(a) => Formula::Not(rec(a, fresh)),
        Formula::Differential(a) => Formula::Differential(rec(a, fresh)),
        Formula::And(a, b) => Formula::And(rec(a, fresh), rec(b, fresh)),
        Formula::Or(a, b) => Formula::Or(rec(a, fresh), rec(b, fresh)),
        Formula::Imply(a, b) => Formula::Imply(rec(a, fresh), rec(b, fresh)),
        Formula::Equiv(a, b) => Formula::Equiv(rec(a, fresh), rec(b, fresh)),
        Formula::Forall(vs, body) | Formula::Exists(vs, body) => {
            // Drop substitutions for the bound names; rename binders that would capture.
            let mut inner: BTreeMap<String, Term> = s
                .iter()
                .filter(|(k, _)| !vs.contains(k))
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            let mut incoming = BTreeSet::new();
            for t in inner.values() {
                term_vars(t, &mut incoming);
            }
            let mut new_vs = Vec::with_capacity(vs.len());
            for v in vs {
                if incoming.contains(v) {
                    let nv = fresh.name(v);
                    inner.insert(v.clone(), Term::Var(nv.clone()));
                    new_vs.push(nv);
                } else {
                    new_vs.push(v.clone());
                }
            }
            let body = Box::new(subst_formula(body, &inner, fresh));
            if matches!(f, Formula::Forall(..)) {
                Formula::Forall(new_vs, body)
            } else {
                Formula::Exists(new_vs, body)
            }
        }
        Formula::Box(..) | Formula::Diamond(..) | Formula::Refines(..) | Formula::ProgEq(..) => {
            unreachable!("fol::subst_formula on a modal formula")
        }
    }
}

/// A supply of names that occur nowhere in the input: `x_1`, `x_2`, ... (KeYmaera X's indexed
/// names), skipping any name already taken.
#[derive(Default, Clone, Debug)]
pub struct Fresh {
    taken: BTreeSet<String>,
}

impl Fresh {
    pub fn avoiding(taken: BTreeSet<String>) -> Self {
        Fresh { taken }
    }

    pub fn reserve(&mut self, name: &str) {
        self.taken.insert(name.to_string());
    }

    pub fn name(&mut self, base: &str) -> String {
        let stem = match base.rsplit_once('_') {
            Some((s, idx)) if !s.is_empty() && idx.bytes().all(|b| b.is_ascii_digit()) => s,
            _ => base,
        };
        let stem = stem.trim_end_matches('_');
        for i in 0.. {
            let cand = format!("{stem}_{i}");
            if !self.taken.contains(&cand) {
                self.taken.insert(cand.clone());
                return cand;
            }
        }
        unreachable!()
    }
}

/// Free variables, or `None` when the formula has modalities or program comparisons.
pub fn free_vars_checked(f: &Formula) -> Option<BTreeSet<String>> {
    fn first_order(f: &Formula) -> bool {
        match f {
            Formula::Box(..)
            | Formula::Diamond(..)
            | Formula::Refines(..)
            | Formula::ProgEq(..) => false,
            Formula::Not(a) | Formula::Differential(a) => first_order(a),
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Imply(a, b)
            | Formula::Equiv(a, b) => first_order(a) && first_order(b),
            Formula::Forall(_, b) | Formula::Exists(_, b) => first_order(b),
            _ => true,
        }
    }
    first_order(f).then(|| free_vars(f))
}
