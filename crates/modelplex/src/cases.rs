//! Validity of larger quantifier-free goals by propositional case splitting, with each leaf decided
//! by the arithmetic oracle after clearing denominators.
//!
//! Every step is a sound sequent rule (the goal is valid iff all produced subgoals are):
//! `Γ ⊢ a & b` splits into `Γ ⊢ a` and `Γ ⊢ b`; `Γ ⊢ a -> b` becomes `Γ, a ⊢ b`; `Γ ⊢ a | b`
//! becomes `Γ, !a ⊢ b`; `Γ ⊢ a <-> b` splits into both implications; a disjunctive hypothesis
//! `Γ, a | b ⊢ c` splits into `Γ, a ⊢ c` and `Γ, b ⊢ c`. Branches whose atomic hypotheses are
//! already inconsistent are closed by the oracle (an `unsat` answer), which keeps the search small.

use logic::ast::Formula;
use logic::poly::normalize_formula;
use smt::{ArithOracle, Counterexample, QueryOptions, Validity};

/// Outcome of a case-split proof attempt.
#[derive(Debug, Clone, PartialEq)]
pub enum CaseVerdict {
    /// Every leaf was proved valid.
    Valid { leaves: usize },
    /// A leaf is falsified by this state (a counterexample to the whole goal).
    Invalid(Counterexample),
    /// A leaf could not be decided (timeout, or too many cases).
    Unknown(String),
}

impl std::fmt::Display for CaseVerdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CaseVerdict::Valid { leaves } => write!(f, "valid ({leaves} cases)"),
            CaseVerdict::Invalid(c) => write!(f, "refuted at {c}"),
            CaseVerdict::Unknown(r) => write!(f, "undecided: {r}"),
        }
    }
}

pub struct CaseProver<'a> {
    pub oracle: &'a dyn ArithOracle,
    pub opts: QueryOptions,
    /// Upper bound on the number of leaves before giving up with `Unknown`.
    pub max_leaves: usize,
    /// Before splitting a node, the oracle gets the whole node with this (short) time limit;
    /// Z3's nlsat handles Boolean structure itself and often needs no splitting at all.
    pub attempt: std::time::Duration,
    leaves: usize,
}

enum Step {
    Done,
    Fail(CaseVerdict),
}

impl<'a> CaseProver<'a> {
    pub fn new(oracle: &'a dyn ArithOracle, opts: QueryOptions) -> Self {
        CaseProver {
            oracle,
            opts,
            max_leaves: 20_000,
            attempt: std::time::Duration::from_secs(2),
            leaves: 0,
        }
    }

    /// Proves `hyps ⊢ goal`.
    pub fn prove(&mut self, hyps: Vec<Formula>, goal: Formula) -> CaseVerdict {
        self.leaves = 0;
        match self.sequent(hyps, Vec::new(), goal) {
            Step::Done => CaseVerdict::Valid {
                leaves: self.leaves,
            },
            Step::Fail(v) => v,
        }
    }

    /// `pending` are hypotheses not yet decomposed; `atoms` are decomposed (literal) hypotheses.
    fn sequent(
        &mut self,
        mut pending: Vec<Formula>,
        mut atoms: Vec<Formula>,
        goal: Formula,
    ) -> Step {
        // Decompose the goal first: right rules never branch on hypotheses.
        match goal {
            Formula::True => return Step::Done,
            Formula::And(a, b) => {
                if let f @ Step::Fail(_) = self.sequent(pending.clone(), atoms.clone(), *a) {
                    return f;
                }
                return self.sequent(pending, atoms, *b);
            }
            Formula::Imply(a, b) => {
                pending.push(*a);
                return self.sequent(pending, atoms, *b);
            }
            Formula::Equiv(a, b) => {
                let fwd = Formula::Imply(a.clone(), b.clone());
                let bwd = Formula::Imply(b, a);
                if let f @ Step::Fail(_) = self.sequent(pending.clone(), atoms.clone(), fwd) {
                    return f;
                }
                return self.sequent(pending, atoms, bwd);
            }
            Formula::Or(a, b) => {
                pending.push(Formula::Not(a));
                return self.sequent(pending, atoms, *b);
            }
            Formula::Not(a) => {
                pending.push(*a);
                return self.sequent(pending, atoms, Formula::False);
            }
            _ => {}
        }
        // Decompose non-branching hypotheses.
        let mut branching = Vec::new();
        while let Some(h) = pending.pop() {
            match h {
                Formula::True => {}
                Formula::False => return Step::Done,
                Formula::And(a, b) => {
                    pending.push(*a);
                    pending.push(*b);
                }
                Formula::Not(inner) => match *inner {
                    Formula::Not(x) => pending.push(*x),
                    Formula::Or(a, b) => {
                        pending.push(Formula::Not(a));
                        pending.push(Formula::Not(b));
                    }
                    Formula::Imply(a, b) => {
                        pending.push(*a);
                        pending.push(Formula::Not(b));
                    }
                    Formula::And(a, b) => branching.push(Formula::Or(
                        Box::new(Formula::Not(a)),
                        Box::new(Formula::Not(b)),
                    )),
                    Formula::True => return Step::Done,
                    Formula::False => {}
                    other => atoms.push(Formula::Not(Box::new(other))),
                },
                Formula::Or(..) => branching.push(h),
                Formula::Imply(a, b) => {
                    branching.push(Formula::Or(Box::new(Formula::Not(a)), b));
                }
                Formula::Equiv(a, b) => {
                    pending.push(Formula::Imply(a.clone(), b.clone()));
                    pending.push(Formula::Imply(b, a));
                }
                other => atoms.push(other),
            }
        }
        if branching.is_empty() {
            return self.leaf(&atoms, &goal);
        }
        // Try the whole node first; split only if the oracle cannot decide it quickly.
        let mut node: Vec<Formula> = atoms.clone();
        node.extend(branching.iter().cloned());
        let quick = QueryOptions {
            timeout: Some(self.attempt),
        };
        match self.ask_with(&node, &goal, &quick) {
            Ok(Validity::Valid) => {
                self.leaves += 1;
                return Step::Done;
            }
            Ok(Validity::Invalid(c)) => return Step::Fail(CaseVerdict::Invalid(c)),
            _ => {}
        }
        // Close the branch early when the literal hypotheses are already inconsistent.
        if !atoms.is_empty() {
            if let Ok(Validity::Valid) = self.ask(&atoms, &Formula::False) {
                self.leaves += 1;
                return Step::Done;
            }
        }
        let split = branching.remove(0);
        let Formula::Or(a, b) = split else {
            unreachable!()
        };
        for case in [*a, *b] {
            let mut p = branching.clone();
            p.push(case);
            if let f @ Step::Fail(_) = self.sequent(p, atoms.clone(), goal.clone()) {
                return f;
            }
        }
        Step::Done
    }

    fn ask(&self, atoms: &[Formula], goal: &Formula) -> Result<Validity, String> {
        self.ask_with(atoms, goal, &self.opts)
    }

    fn ask_with(
        &self,
        atoms: &[Formula],
        goal: &Formula,
        opts: &QueryOptions,
    ) -> Result<Validity, String> {
        let hyp = atoms
            .iter()
            .cloned()
            .reduce(|a, b| Formula::And(Box::new(a), Box::new(b)))
            .unwrap_or(Formula::True);
        let f = Formula::Imply(Box::new(hyp), Box::new(goal.clone()));
        let f = normalize_formula(&f).map_err(|e| e.to_string())?;
        self.oracle.valid(&f, opts).map_err(|e| e.to_string())
    }

    fn leaf(&mut self, atoms: &[Formula], goal: &Formula) -> Step {
        self.leaves += 1;
        if self.leaves > self.max_leaves {
            return Step::Fail(CaseVerdict::Unknown(format!(
                "more than {} cases",
                self.max_leaves
            )));
        }
        match self.ask(atoms, goal) {
            Ok(Validity::Valid) => Step::Done,
            Ok(Validity::Invalid(c)) => Step::Fail(CaseVerdict::Invalid(c)),
            Ok(Validity::Unknown(r)) => Step::Fail(CaseVerdict::Unknown(r)),
            Err(e) => Step::Fail(CaseVerdict::Unknown(e)),
        }
    }
}
