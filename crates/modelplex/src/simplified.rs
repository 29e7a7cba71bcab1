//! Equivalence of a simplified verification condition with the one ModelPlex derives, as in the
//! paper's Lemma "Simplified NN Verification":
//!
//! `ctx -> ((pre -> post) <-> \forall q (inv -> mon))`
//!
//! where `q` are the variables the network does not see (the paper: `af`, `al`). Decided without
//! quantified queries by three quantifier-free obligations, each proved by case splitting:
//!
//! * (B1) `ctx & inv -> pre` and (B2) `ctx & pre -> inv[q := w]` for witness terms `w`; together
//!   `ctx -> (pre <-> \exists q inv)`;
//! * (C) `ctx & inv -> (mon <-> post)`.
//!
//! Why this suffices when `q` occurs neither in `pre`, `post` nor `ctx` (it may occur in `mon`):
//! if `pre -> post` and `inv` holds for some `q`, then `pre` (B1), so `post`, so `mon` (C); if
//! `\forall q (inv -> mon)` and `pre`, then `inv[q := w]` (B2), so `mon[q := w]`, so `post` (C).
//! A counterexample to (C) where `mon` is false and `post` true refutes the lemma (there `pre`
//! holds by (B1), so the left side is true and the right side false); so does one where `mon` is
//! true and `post` false, when `q` does not occur in `mon` (then the right side is true).

use crate::cases::{CaseProver, CaseVerdict};
use crate::fol::{self, Fresh};
use logic::ast::{CmpOp, Formula, Term};
use smt::{ArithOracle, Counterexample, QueryOptions};
use std::collections::{BTreeMap, BTreeSet};

#[derive(Debug, Clone, PartialEq)]
pub enum EquivalenceVerdict {
    /// The equivalence is valid; `leaves` counts the arithmetic cases proved.
    Proved {
        leaves: usize,
        witnesses: BTreeMap<String, Term>,
    },
    /// A state where the context holds and the two sides differ.
    Refuted(Counterexample),
    Unknown(String),
}

pub struct SimplifiedCheck<'a> {
    pub ctx: &'a Formula,
    pub pre: &'a Formula,
    pub post: &'a Formula,
    pub inv: &'a Formula,
    pub mon: &'a Formula,
    pub quantified: &'a [String],
}

impl SimplifiedCheck<'_> {
    pub fn run(&self, oracle: &dyn ArithOracle, opts: &QueryOptions) -> EquivalenceVerdict {
        for q in self.quantified {
            for (what, f) in [
                ("pre", self.pre),
                ("post", self.post),
                ("context", self.ctx),
            ] {
                if fol::free_vars(f).contains(q) {
                    return EquivalenceVerdict::Unknown(format!(
                        "`{q}` occurs in the {what}; the decomposition needs it only in the invariant"
                    ));
                }
            }
        }
        let mut total = 0;
        let mut prover = CaseProver::new(oracle, opts.clone());
        let b1 = prover.prove(vec![self.ctx.clone(), self.inv.clone()], self.pre.clone());
        match b1 {
            CaseVerdict::Valid { leaves } => total += leaves,
            other => return EquivalenceVerdict::Unknown(format!("(B1) ctx & inv -> pre: {other}")),
        }
        let Some((witnesses, leaves)) = self.find_witnesses(&mut prover) else {
            return EquivalenceVerdict::Unknown(
                "(B2) no witness terms for the quantified variables make ctx & pre -> inv valid"
                    .into(),
            );
        };
        total += leaves;
        // Atoms that the context decides (e.g. `xl < xf` when the ego car is behind) are replaced
        // by their truth value first: an equivalence under `ctx`, which (C) assumes anyway.
        let mon = crate::simplify::simplify_under(self.mon.clone(), self.ctx, oracle, opts);
        let c = Formula::Equiv(Box::new(mon), Box::new(self.post.clone()));
        match prover.prove(vec![self.ctx.clone(), self.inv.clone()], c) {
            CaseVerdict::Valid { leaves } => EquivalenceVerdict::Proved {
                leaves: total + leaves,
                witnesses,
            },
            CaseVerdict::Invalid(cex) => self.classify(cex, oracle, opts),
            CaseVerdict::Unknown(r) => EquivalenceVerdict::Unknown(format!("(C): {r}")),
        }
    }

    /// Decides whether a counterexample to (C) refutes the lemma (see the module comment),
    /// by exact evaluation.
    fn classify(
        &self,
        cex: Counterexample,
        oracle: &dyn ArithOracle,
        opts: &QueryOptions,
    ) -> EquivalenceVerdict {
        let Some(vals) = cex.rational_valuation() else {
            return EquivalenceVerdict::Unknown(format!("(C) fails at an irrational point {cex}"));
        };
        let ev = |f: &Formula| logic::eval::eval_formula_exact(f, &vals);
        let q_in_mon = self
            .quantified
            .iter()
            .any(|q| fol::free_vars(self.mon).contains(q));
        match (ev(self.mon), ev(self.post)) {
            (Ok(false), Ok(true)) => EquivalenceVerdict::Refuted(cex),
            (Ok(true), Ok(false)) if !q_in_mon => EquivalenceVerdict::Refuted(cex),
            // The left side is false here; the lemma fails iff the right side
            // `\forall q (inv -> mon)` holds at this state: fix every other variable to its value
            // and ask the oracle about the remaining formula in `q` alone.
            (Ok(true), Ok(false)) if self.right_side_holds(&vals, oracle, opts) => {
                EquivalenceVerdict::Refuted(cex)
            }
            (mon, post) => {
                let shown = |r: Result<bool, _>| match r {
                    Ok(b) => b.to_string(),
                    Err(e) => format!("not evaluable ({e})"),
                };
                EquivalenceVerdict::Unknown(format!(
                    "(C) fails at {cex} (monitor {}, post {}), which does not decide the lemma",
                    shown(mon),
                    shown(post)
                ))
            }
        }
    }

    fn right_side_holds(
        &self,
        vals: &BTreeMap<String, logic::Rational>,
        oracle: &dyn ArithOracle,
        opts: &QueryOptions,
    ) -> bool {
        let fixed: BTreeMap<String, Term> = vals
            .iter()
            .filter(|(k, _)| !self.quantified.contains(k))
            .map(|(k, v)| (k.clone(), Term::Number(v.clone())))
            .collect();
        let body = Formula::Imply(Box::new(self.inv.clone()), Box::new(self.mon.clone()));
        let mut fresh = Fresh::avoiding(fol::all_names(&body));
        let inst = fol::subst_formula(&body, &fixed, &mut fresh);
        let mut prover = CaseProver::new(oracle, opts.clone());
        matches!(prover.prove(vec![], inst), CaseVerdict::Valid { .. })
    }

    /// Tries bound terms of the invariant (`t <= q`, `q <= t`, `q = t`) as witnesses.
    fn find_witnesses(&self, prover: &mut CaseProver) -> Option<(BTreeMap<String, Term>, usize)> {
        let qs: BTreeSet<&String> = self.quantified.iter().collect();
        let mut candidates: Vec<Vec<Term>> = Vec::new();
        for q in self.quantified {
            let mut c = Vec::new();
            bound_terms(self.inv, q, &qs, &mut c);
            c.dedup();
            if c.is_empty() {
                return None;
            }
            candidates.push(c);
        }
        let mut idx = vec![0usize; candidates.len()];
        let mut tries = 0;
        loop {
            tries += 1;
            if tries > 64 {
                return None;
            }
            let w: BTreeMap<String, Term> = self
                .quantified
                .iter()
                .zip(&idx)
                .zip(&candidates)
                .map(|((q, &i), c)| (q.clone(), c[i].clone()))
                .collect();
            let mut fresh = Fresh::avoiding(fol::all_names(self.inv));
            let inst = fol::subst_formula(self.inv, &w, &mut fresh);
            if let CaseVerdict::Valid { leaves } =
                prover.prove(vec![self.ctx.clone(), self.pre.clone()], inst)
            {
                return Some((w, leaves));
            }
            // next combination
            let mut k = 0;
            loop {
                if k == idx.len() {
                    return None;
                }
                idx[k] += 1;
                if idx[k] < candidates[k].len() {
                    break;
                }
                idx[k] = 0;
                k += 1;
            }
        }
    }
}

fn bound_terms(f: &Formula, q: &str, qs: &BTreeSet<&String>, out: &mut Vec<Term>) {
    match f {
        Formula::Cmp(op, a, b) => {
            let other = match (a, b) {
                (Term::Var(x), t) | (t, Term::Var(x)) if x == q => t,
                _ => return,
            };
            let mut vs = BTreeSet::new();
            fol::term_vars(other, &mut vs);
            if vs.iter().any(|v| qs.contains(v)) {
                return;
            }
            if matches!(op, CmpOp::Le | CmpOp::Ge | CmpOp::Eq) && !out.contains(other) {
                out.push(other.clone());
            }
        }
        Formula::And(a, b) | Formula::Or(a, b) => {
            bound_terms(a, q, qs, out);
            bound_terms(b, q, qs, out);
        }
        _ => {}
    }
}
