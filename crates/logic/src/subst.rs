//! Capture-avoiding simultaneous substitution of terms for variables (definition parameters)
//! and for dot terms (`.`, `._i`, the unnamed parameters).
//!
//! Quantified variables that would capture a variable of a substituted term are renamed to a
//! fresh `base_k`. Variables bound by a program inside a modality cannot be renamed soundly in
//! general (a loop or ODE writes them), so there a would-be capture is reported as a [`Clash`].

use crate::ast::{Annotation, Formula, OdeSystem, Program, Term};
use crate::symbols::{
    bound_vars, free_vars, fresh_name, names_in_formula, names_in_term, term_vars, VarSet,
};
use std::collections::{BTreeSet, HashMap};

/// Maps variables and dot terms to replacement terms.
#[derive(Clone, Debug, Default)]
pub struct Subst {
    pub vars: HashMap<String, Term>,
    pub dots: HashMap<Option<u32>, Term>,
}

/// A substitution that would capture a variable under a modality.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Clash {
    /// The captured variable.
    pub var: String,
}

impl Subst {
    pub fn is_empty(&self) -> bool {
        self.vars.is_empty() && self.dots.is_empty()
    }

    /// Variables of all replacement terms.
    fn range_vars(&self) -> VarSet {
        let mut s = VarSet::new();
        for t in self.vars.values().chain(self.dots.values()) {
            s.union_with(&term_vars(t));
        }
        s
    }

    fn without(&self, vs: &[String]) -> Subst {
        let mut s = self.clone();
        for v in vs {
            s.vars.remove(v);
        }
        s
    }
}

pub fn subst_term(t: &Term, s: &Subst) -> Term {
    if s.is_empty() {
        return t.clone();
    }
    t.rewrite(&mut |t| match t {
        Term::Var(x) => s.vars.get(x).cloned(),
        Term::DiffSymbol(x) => match s.vars.get(x) {
            // Substituting e for x turns x' into the differential (e)'.
            Some(Term::Var(y)) => Some(Term::DiffSymbol(y.clone())),
            Some(e) => Some(Term::Differential(Box::new(e.clone()))),
            None => None,
        },
        Term::Dot(d) => s.dots.get(d).cloned(),
        _ => None,
    })
}

pub fn subst_formula(f: &Formula, s: &Subst) -> Result<Formula, Clash> {
    if s.is_empty() {
        return Ok(f.clone());
    }
    let bx = |g: &Formula| -> Result<Box<Formula>, Clash> { Ok(Box::new(subst_formula(g, s)?)) };
    Ok(match f {
        Formula::True | Formula::False => f.clone(),
        Formula::Cmp(op, a, b) => Formula::Cmp(*op, subst_term(a, s), subst_term(b, s)),
        Formula::Not(g) => Formula::Not(bx(g)?),
        Formula::And(a, b) => Formula::And(bx(a)?, bx(b)?),
        Formula::Or(a, b) => Formula::Or(bx(a)?, bx(b)?),
        Formula::Imply(a, b) => Formula::Imply(bx(a)?, bx(b)?),
        Formula::Equiv(a, b) => Formula::Equiv(bx(a)?, bx(b)?),
        Formula::Forall(vs, g) | Formula::Exists(vs, g) => {
            let inner = s.without(vs);
            let fv_body = free_vars(g);
            // Only replacements for variables that actually occur matter for capture.
            let mut relevant = Subst::default();
            for (k, v) in &inner.vars {
                if fv_body.contains(k) {
                    relevant.vars.insert(k.clone(), v.clone());
                }
            }
            relevant.dots = inner.dots.clone();
            let danger = relevant.range_vars();
            // Fresh against every symbol of every kind in the body and the replacements.
            let mut avoid: BTreeSet<String> = names_in_formula(g);
            for t in relevant.vars.values().chain(relevant.dots.values()) {
                avoid.extend(names_in_term(t));
            }
            avoid.extend(vs.iter().cloned());
            avoid.extend(inner.vars.keys().cloned());
            let mut renaming = Subst::default();
            let mut new_vs = Vec::with_capacity(vs.len());
            for v in vs {
                if danger.contains(v) {
                    let n = fresh_name(v, &avoid);
                    avoid.insert(n.clone());
                    renaming.vars.insert(v.clone(), Term::Var(n.clone()));
                    new_vs.push(n);
                } else {
                    new_vs.push(v.clone());
                }
            }
            let body = subst_formula(g, &renaming)?;
            let body = Box::new(subst_formula(&body, &relevant)?);
            if matches!(f, Formula::Forall(..)) {
                Formula::Forall(new_vs, body)
            } else {
                Formula::Exists(new_vs, body)
            }
        }
        Formula::Box(p, g) | Formula::Diamond(p, g) => {
            check_program_binding(p, s)?;
            let p2 = Box::new(subst_program(p, s)?);
            if matches!(f, Formula::Box(..)) {
                Formula::Box(p2, bx(g)?)
            } else {
                Formula::Diamond(p2, bx(g)?)
            }
        }
        Formula::Pred(name, args) => Formula::Pred(
            name.clone(),
            args.as_ref()
                .map(|a| a.iter().map(|t| subst_term(t, s)).collect()),
        ),
        Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
            check_program_binding(a, s)?;
            check_program_binding(b, s)?;
            let (a2, b2) = (
                Box::new(subst_program(a, s)?),
                Box::new(subst_program(b, s)?),
            );
            if matches!(f, Formula::Refines(..)) {
                Formula::Refines(a2, b2)
            } else {
                Formula::ProgEq(a2, b2)
            }
        }
        Formula::Differential(g) => Formula::Differential(bx(g)?),
    })
}

/// A program may bind neither a substituted variable nor a variable of a replacement term.
fn check_program_binding(p: &Program, s: &Subst) -> Result<(), Clash> {
    let bv = bound_vars(p);
    for k in s.vars.keys() {
        if bv.contains(k) {
            return Err(Clash { var: k.clone() });
        }
    }
    let rv = s.range_vars();
    if bv.top && !rv.is_empty() {
        let var = rv.names.iter().next().cloned().unwrap_or_default();
        return Err(Clash { var });
    }
    if let Some(v) = rv.names.iter().find(|v| bv.contains(v)) {
        return Err(Clash { var: v.clone() });
    }
    Ok(())
}

/// Substitutes inside a program's terms and tests. Callers have checked (via
/// `check_program_binding`) that the program binds no variable involved in the substitution.
pub fn subst_program(p: &Program, s: &Subst) -> Result<Program, Clash> {
    if s.is_empty() {
        return Ok(p.clone());
    }
    let bx = |q: &Program| -> Result<Box<Program>, Clash> { Ok(Box::new(subst_program(q, s)?)) };
    Ok(match p {
        Program::Assign(x, e) => Program::Assign(x.clone(), subst_term(e, s)),
        Program::AssignAny(_) | Program::Const(_) => p.clone(),
        Program::Test(q) => Program::Test(subst_formula(q, s)?),
        Program::Ode(ode) => Program::Ode(OdeSystem {
            equations: ode
                .equations
                .iter()
                .map(|(x, e)| (x.clone(), subst_term(e, s)))
                .collect(),
            domain: ode
                .domain
                .as_ref()
                .map(|q| subst_formula(q, s))
                .transpose()?,
            annotations: subst_annotations(&ode.annotations, s)?,
        }),
        Program::Choice(a, b) => Program::Choice(bx(a)?, bx(b)?),
        Program::Seq(a, b) => Program::Seq(bx(a)?, bx(b)?),
        Program::Loop(a, ann) => Program::Loop(bx(a)?, subst_annotations(ann, s)?),
        Program::If(q, a, b) => Program::If(
            subst_formula(q, s)?,
            bx(a)?,
            b.as_ref().map(|b| bx(b)).transpose()?,
        ),
    })
}

fn subst_annotations(ann: &[Annotation], s: &Subst) -> Result<Vec<Annotation>, Clash> {
    ann.iter()
        .map(|a| {
            Ok(match a {
                Annotation::Invariant(fs) => Annotation::Invariant(
                    fs.iter()
                        .map(|f| subst_formula(f, s))
                        .collect::<Result<_, _>>()?,
                ),
                Annotation::Variant(fs) => Annotation::Variant(
                    fs.iter()
                        .map(|f| subst_formula(f, s))
                        .collect::<Result<_, _>>()?,
                ),
            })
        })
        .collect()
}
