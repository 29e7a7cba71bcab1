//! Syntactic operations the kernel relies on: first-order substitution and program shapes. Names,
//! free and bound variables and fresh names come from [`logic::symbols`], the one definition
//! every component shares (re-exported here for the kernel's convenience). This is trusted code
//! (the kernel's rules are only as sound as these functions), so it is kept small and
//! conservative: when in doubt, a substitution is refused rather than guessed.

use logic::ast::{Formula, OdeSystem, Program, Term};
use std::collections::{BTreeMap, BTreeSet};

pub type Names = BTreeSet<String>;

pub use logic::symbols::{fresh_name, VarSet};

/// The names of every symbol of every kind (variables, differential symbols, functions,
/// predicates, predicationals, program constants) occurring anywhere in the formulas: a name not
/// in this set clashes with nothing in them ([`logic::symbols::names_in_formulas`]).
pub fn names_of<'a>(fs: impl IntoIterator<Item = &'a Formula>) -> Names {
    logic::symbols::names_in_formulas(fs)
}

/// The names of every symbol occurring in a program ([`logic::symbols::names_in_program`]).
pub fn program_names(p: &Program) -> Names {
    logic::symbols::names_in_program(p)
}

/// Free variables of a formula: the state symbols its truth may depend on, `top` when it
/// contains a predicational or a program constant ([`logic::symbols::free_vars`]).
pub fn free_vars(f: &Formula) -> VarSet {
    logic::symbols::free_vars(f)
}

/// The variables a program may write (`top` for a program constant).
pub fn bound_vars(p: &Program) -> VarSet {
    logic::symbols::bound_vars(p)
}

/// The variables of a term (function symbols are rigid and not included).
pub fn term_free_vars(t: &Term) -> Names {
    logic::symbols::term_vars(t).names
}

/// Is the formula first-order real arithmetic (no modalities, predicates, differentials)?
pub fn is_first_order(f: &Formula) -> bool {
    match f {
        Formula::True | Formula::False => true,
        Formula::Cmp(_, a, b) => term_is_arith(a) && term_is_arith(b),
        Formula::Not(a) => is_first_order(a),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            is_first_order(a) && is_first_order(b)
        }
        Formula::Forall(_, a) | Formula::Exists(_, a) => is_first_order(a),
        _ => false,
    }
}

/// Is the term real arithmetic: numbers, variables, nullary constants, `-`, `+`, `*`, `/`, `^`
/// (no differentials, no function applications with arguments)?
pub fn term_is_arith(t: &Term) -> bool {
    match t {
        Term::Number(_) | Term::Var(_) => true,
        // Uninterpreted constants, and the library's `abs`/`min`/`max` (decided exactly by the
        // oracle's case translation); other interpreted symbols are not arithmetic here.
        Term::FuncApp(f, args) => match logic::symbols::interpreted(f) {
            None => args.is_empty(),
            Some(_) => {
                logic::symbols::interpreted_case(f, args).is_some()
                    && args.iter().all(term_is_arith)
            }
        },
        Term::Neg(a) => term_is_arith(a),
        Term::Add(a, b) | Term::Sub(a, b) | Term::Mul(a, b) | Term::Div(a, b) | Term::Pow(a, b) => {
            term_is_arith(a) && term_is_arith(b)
        }
        _ => false,
    }
}

/// Simultaneous substitution of terms for variables in a term.
pub fn subst_term(t: &Term, map: &BTreeMap<String, Term>) -> Term {
    t.rewrite(&mut |t| match t {
        Term::Var(x) => map.get(x).cloned(),
        _ => None,
    })
}

/// Simultaneous capture-avoiding substitution in a first-order formula. Returns `None` when the
/// formula is not first-order or when a quantifier would capture a variable of a substituted term
/// (the caller must then rename or use an equational form instead).
pub fn subst_formula(f: &Formula, map: &BTreeMap<String, Term>) -> Option<Formula> {
    let r = |a: &Formula| subst_formula(a, map).map(Box::new);
    Some(match f {
        Formula::True | Formula::False => f.clone(),
        Formula::Cmp(op, a, b) => {
            if !term_is_arith(a) || !term_is_arith(b) {
                return None;
            }
            Formula::Cmp(*op, subst_term(a, map), subst_term(b, map))
        }
        Formula::Not(a) => Formula::Not(r(a)?),
        Formula::And(a, b) => Formula::And(r(a)?, r(b)?),
        Formula::Or(a, b) => Formula::Or(r(a)?, r(b)?),
        Formula::Imply(a, b) => Formula::Imply(r(a)?, r(b)?),
        Formula::Equiv(a, b) => Formula::Equiv(r(a)?, r(b)?),
        Formula::Forall(vs, a) | Formula::Exists(vs, a) => {
            let mut inner = map.clone();
            for v in vs {
                inner.remove(v);
            }
            let body_free = free_vars(a);
            for (x, t) in &inner {
                if body_free.contains(x) && term_free_vars(t).iter().any(|y| vs.contains(y)) {
                    return None;
                }
            }
            let body = Box::new(subst_formula(a, &inner)?);
            if matches!(f, Formula::Forall(..)) {
                Formula::Forall(vs.clone(), body)
            } else {
                Formula::Exists(vs.clone(), body)
            }
        }
        _ => return None,
    })
}

pub fn subst1(f: &Formula, x: &str, t: &Term) -> Option<Formula> {
    let mut m = BTreeMap::new();
    m.insert(x.to_string(), t.clone());
    subst_formula(f, &m)
}

/// `f` with the terms of its propositional structure (the atoms under `¬ ∧ ∨ → ↔`) rewritten by
/// `g` ([`Term::rewrite`]); quantified and modal subformulas are kept as they are. Meant for
/// quantifier-free first-order formulas, where no binder can capture a rewritten term.
pub fn rewrite_terms(f: &Formula, g: &mut dyn FnMut(&Term) -> Option<Term>) -> Formula {
    let mut r = |a: &Formula| Box::new(rewrite_terms(a, g));
    match f {
        Formula::Cmp(op, a, b) => {
            let a = a.rewrite(g);
            Formula::Cmp(*op, a, b.rewrite(g))
        }
        Formula::Not(a) => Formula::Not(r(a)),
        Formula::And(a, b) => {
            let a = r(a);
            Formula::And(a, r(b))
        }
        Formula::Or(a, b) => {
            let a = r(a);
            Formula::Or(a, r(b))
        }
        Formula::Imply(a, b) => {
            let a = r(a);
            Formula::Imply(a, r(b))
        }
        Formula::Equiv(a, b) => {
            let a = r(a);
            Formula::Equiv(a, r(b))
        }
        other => other.clone(),
    }
}

/// Conjunction of a list (True when empty).
pub fn conj(fs: impl IntoIterator<Item = Formula>) -> Formula {
    let mut it = fs.into_iter();
    match it.next() {
        None => Formula::True,
        Some(first) => it.fold(first, |acc, f| Formula::And(Box::new(acc), Box::new(f))),
    }
}

pub fn disj(fs: impl IntoIterator<Item = Formula>) -> Formula {
    let mut it = fs.into_iter();
    match it.next() {
        None => Formula::False,
        Some(first) => it.fold(first, |acc, f| Formula::Or(Box::new(acc), Box::new(f))),
    }
}

/// Flattens a sequential composition into its list of non-sequence parts.
pub fn flatten_seq(p: &Program) -> Vec<Program> {
    // One vector and an explicit stack: linear in the number of parts, whatever the nesting.
    let mut parts = Vec::new();
    let mut todo = vec![p];
    while let Some(p) = todo.pop() {
        match p {
            Program::Seq(a, b) => {
                todo.push(b);
                todo.push(a);
            }
            other => parts.push(other.clone()),
        }
    }
    parts
}

/// Right-nested sequential composition of a non-empty list.
pub fn seq_of(parts: &[Program]) -> Option<Program> {
    let (last, init) = parts.split_last()?;
    Some(init.iter().rev().fold(last.clone(), |acc, p| {
        Program::Seq(Box::new(p.clone()), Box::new(acc))
    }))
}

/// The ODE without annotations (they do not affect the semantics).
pub fn strip_ode(o: &OdeSystem) -> OdeSystem {
    OdeSystem {
        equations: o.equations.clone(),
        domain: o.domain.clone(),
        annotations: Vec::new(),
    }
}
