//! Syntactic operations the kernel relies on: variable sets, capture-avoiding substitution,
//! fresh names. This is trusted code (the kernel's rules are only as sound as these functions), so
//! it is kept small and conservative: when in doubt, a substitution is refused rather than guessed.

use logic::ast::{Annotation, Formula, OdeSystem, Program, Term};
use std::collections::{BTreeMap, BTreeSet};

pub type Names = BTreeSet<String>;

/// Every name that occurs in a term as a variable (free or not: terms have no binders).
/// Nullary constant symbols `A()` are not variables and are not included.
pub fn term_vars(t: &Term, out: &mut Names) {
    match t {
        Term::Number(_) | Term::Dot(_) => {}
        Term::Var(x) => {
            out.insert(x.clone());
        }
        Term::DiffSymbol(x) => {
            out.insert(format!("{x}'"));
        }
        Term::FuncApp(_, args) => args.iter().for_each(|a| term_vars(a, out)),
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

/// Every variable name occurring anywhere in a formula (free, bound, in programs, in binders).
/// Used for freshness: a name not in this set cannot clash with anything in the formula.
pub fn formula_names(f: &Formula, out: &mut Names) {
    match f {
        Formula::True | Formula::False => {}
        Formula::Cmp(_, a, b) => {
            term_vars(a, out);
            term_vars(b, out);
        }
        Formula::Not(a) | Formula::Differential(a) => formula_names(a, out),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            formula_names(a, out);
            formula_names(b, out);
        }
        Formula::Forall(vs, a) | Formula::Exists(vs, a) => {
            out.extend(vs.iter().cloned());
            formula_names(a, out);
        }
        Formula::Box(p, a) | Formula::Diamond(p, a) => {
            program_names(p, out);
            formula_names(a, out);
        }
        Formula::Pred(_, args) => {
            if let Some(args) = args {
                args.iter().for_each(|a| term_vars(a, out));
            }
        }
        Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
            program_names(a, out);
            program_names(b, out);
        }
    }
}

pub fn program_names(p: &Program, out: &mut Names) {
    match p {
        Program::Assign(x, e) => {
            out.insert(x.clone());
            term_vars(e, out);
        }
        Program::AssignAny(x) => {
            out.insert(x.clone());
        }
        Program::Test(q) => formula_names(q, out),
        Program::Ode(ode) => {
            for (x, e) in &ode.equations {
                out.insert(x.clone());
                out.insert(format!("{x}'"));
                term_vars(e, out);
            }
            if let Some(q) = &ode.domain {
                formula_names(q, out);
            }
            annotation_names(&ode.annotations, out);
        }
        Program::Choice(a, b) | Program::Seq(a, b) => {
            program_names(a, out);
            program_names(b, out);
        }
        Program::Loop(a, anns) => {
            program_names(a, out);
            annotation_names(anns, out);
        }
        Program::If(q, a, b) => {
            formula_names(q, out);
            program_names(a, out);
            if let Some(b) = b {
                program_names(b, out);
            }
        }
        // A program constant could stand for anything: the kernel refuses unexpanded constants
        // where it matters (see `bound_vars`).
        Program::Const(_) => {}
    }
}

fn annotation_names(anns: &[Annotation], out: &mut Names) {
    for a in anns {
        match a {
            Annotation::Invariant(fs) | Annotation::Variant(fs) => {
                fs.iter().for_each(|f| formula_names(f, out))
            }
        }
    }
}

/// Names occurring anywhere in a list of formulas.
pub fn names_of<'a>(fs: impl IntoIterator<Item = &'a Formula>) -> Names {
    let mut out = Names::new();
    for f in fs {
        formula_names(f, &mut out);
    }
    out
}

/// The variables a program may write (its bound variables). `None` for a program containing an
/// unexpanded program constant, whose effect is unknown.
pub fn bound_vars(p: &Program) -> Option<Names> {
    let mut out = Names::new();
    collect_bound(p, &mut out).then_some(out)
}

fn collect_bound(p: &Program, out: &mut Names) -> bool {
    match p {
        Program::Assign(x, _) | Program::AssignAny(x) => {
            out.insert(x.clone());
            true
        }
        Program::Test(_) => true,
        Program::Ode(ode) => {
            for (x, _) in &ode.equations {
                out.insert(x.clone());
                out.insert(format!("{x}'"));
            }
            true
        }
        Program::Choice(a, b) | Program::Seq(a, b) => {
            collect_bound(a, out) && collect_bound(b, out)
        }
        Program::Loop(a, _) => collect_bound(a, out),
        Program::If(_, a, b) => {
            collect_bound(a, out) && b.as_ref().is_none_or(|b| collect_bound(b, out))
        }
        Program::Const(_) => false,
    }
}

/// Free variables of a formula, over-approximated for modal formulas (every name in a program
/// counts as free). Over-approximation is the safe direction for every use in the kernel
/// (keeping a context fact across a loop, freshness).
pub fn free_vars(f: &Formula) -> Names {
    let mut out = Names::new();
    collect_free(f, &mut out);
    out
}

fn collect_free(f: &Formula, out: &mut Names) {
    match f {
        Formula::Forall(vs, a) | Formula::Exists(vs, a) => {
            let mut inner = Names::new();
            collect_free(a, &mut inner);
            for v in vs {
                inner.remove(v);
            }
            out.extend(inner);
        }
        Formula::Not(a) | Formula::Differential(a) => collect_free(a, out),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            collect_free(a, out);
            collect_free(b, out);
        }
        other => formula_names(other, out),
    }
}

pub fn term_free_vars(t: &Term) -> Names {
    let mut out = Names::new();
    term_vars(t, &mut out);
    out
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

fn term_is_arith(t: &Term) -> bool {
    match t {
        Term::Number(_) | Term::Var(_) => true,
        Term::FuncApp(_, args) => args.is_empty(),
        Term::Neg(a) => term_is_arith(a),
        Term::Add(a, b) | Term::Sub(a, b) | Term::Mul(a, b) | Term::Div(a, b) | Term::Pow(a, b) => {
            term_is_arith(a) && term_is_arith(b)
        }
        _ => false,
    }
}

/// Simultaneous substitution of terms for variables in a term.
pub fn subst_term(t: &Term, map: &BTreeMap<String, Term>) -> Term {
    let r = |a: &Term| Box::new(subst_term(a, map));
    match t {
        Term::Var(x) => map.get(x).cloned().unwrap_or_else(|| t.clone()),
        Term::Number(_) | Term::Dot(_) | Term::DiffSymbol(_) => t.clone(),
        Term::FuncApp(f, args) => {
            Term::FuncApp(f.clone(), args.iter().map(|a| subst_term(a, map)).collect())
        }
        Term::Neg(a) => Term::Neg(r(a)),
        Term::Differential(a) => Term::Differential(r(a)),
        Term::Add(a, b) => Term::Add(r(a), r(b)),
        Term::Sub(a, b) => Term::Sub(r(a), r(b)),
        Term::Mul(a, b) => Term::Mul(r(a), r(b)),
        Term::Div(a, b) => Term::Div(r(a), r(b)),
        Term::Pow(a, b) => Term::Pow(r(a), r(b)),
        Term::Pair(a, b) => Term::Pair(r(a), r(b)),
    }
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

/// A name based on `base` that occurs in none of `taken`.
pub fn fresh_name(base: &str, taken: &Names) -> String {
    let stem = base.trim_end_matches(|c: char| c.is_ascii_digit() || c == '_');
    let stem = if stem.is_empty() { "v" } else { stem };
    (0..)
        .map(|i| format!("{stem}_{i}"))
        .find(|n| !taken.contains(n))
        .expect("infinitely many candidates")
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
    match p {
        Program::Seq(a, b) => {
            let mut v = flatten_seq(a);
            v.extend(flatten_seq(b));
            v
        }
        other => vec![other.clone()],
    }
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
