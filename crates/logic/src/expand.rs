//! Definition expansion: replaces uses of defined functions, predicates, constants and programs
//! of an entry by their (recursively expanded) bodies, with capture-avoiding substitution of the
//! arguments for the parameters. Definitions may use each other in any order; cycles are
//! reported. Symbols that are only declared (`Real A;`, interpreted `<<...>>`, `implicit`) stay.
//!
//! Free names in a definition body other than its parameters refer to the program variables and
//! constants of the entry (KeYmaera X treats definitions as macros over the entry's state).

use crate::archive::{DefBody, Definition, Entry, SourceRef};
use crate::ast::{Annotation, Formula, OdeSystem, Program, Term};
use crate::diag::Diagnostic;
use crate::subst::{subst_formula, subst_term, Subst};
use crate::symbols::{interpreted, Interpreted, INTERPRETED_QUALIFIER, LIBRARY_QUALIFIER};
use std::collections::HashMap;

impl Entry {
    /// Does the entry define an interpreted or implicit symbol without a decision procedure
    /// here (anything but the library's `abs`, `min`, `max`: `exp`, `sin`, a user's
    /// `implicit Real tanh`)? Decisions that need one are refused.
    pub fn uses_unsupported_interpretation(&self) -> bool {
        self.all_definitions().any(|d| {
            expanded_name(d).is_some_and(|q| interpreted(&q) == Some(Interpreted::Unsupported))
        })
    }
}

/// The name a definition's symbol is written with after expansion: qualified when it has a
/// fixed meaning (see [`crate::symbols::Interpreted`]), `None` when it is uninterpreted or expanded away.
pub fn expanded_name(d: &Definition) -> Option<String> {
    let fixed = d.interpretation.is_some() || matches!(d.body, Some(DefBody::Implicit(_)));
    if !fixed {
        return None;
    }
    Some(if crate::archive::library::is_library_definition(d) {
        format!("{LIBRARY_QUALIFIER}{}", d.name)
    } else {
        format!("{INTERPRETED_QUALIFIER}{}", d.name)
    })
}

#[derive(Clone)]
enum Expanded {
    Term(Term),
    Formula(Formula),
    Program(Program),
}

/// Expands the definitions of one entry, memoising expanded bodies.
pub struct Expander<'e> {
    defs: HashMap<&'e str, &'e Definition>,
    /// Interpreted and implicit symbols: the qualified names their uses get
    /// ([`expanded_name`]) and their arities.
    fixed: HashMap<&'e str, (String, usize)>,
    done: HashMap<String, Expanded>,
    stack: Vec<String>,
    source: &'e SourceRef,
}

type R<T> = Result<T, Box<Diagnostic>>;

impl<'e> Expander<'e> {
    pub fn new(entry: &'e Entry) -> Self {
        let defs = entry
            .all_definitions()
            .filter(|d| {
                matches!(
                    d.body,
                    Some(DefBody::Term(_) | DefBody::Formula(_) | DefBody::Program(_))
                )
            })
            .map(|d| (d.name.as_str(), d))
            .collect();
        let fixed = entry
            .all_definitions()
            .filter_map(|d| expanded_name(d).map(|q| (d.name.as_str(), (q, d.arity()))))
            .collect();
        Expander {
            defs,
            fixed,
            done: HashMap::new(),
            stack: Vec::new(),
            source: &entry.source,
        }
    }

    fn body(&mut self, name: &str) -> R<Option<(Expanded, &'e Definition)>> {
        let Some(&def) = self.defs.get(name) else {
            return Ok(None);
        };
        if let Some(e) = self.done.get(name) {
            return Ok(Some((e.clone(), def)));
        }
        if let Some(i) = self.stack.iter().position(|n| n == name) {
            let mut cycle: Vec<&str> = self.stack[i..].iter().map(String::as_str).collect();
            cycle.push(name);
            return Err(Box::new(self.source.diag(
                def.span.0.clone(),
                format!("cyclic definition: {}", cycle.join(" -> ")),
            )));
        }
        self.stack.push(name.to_string());
        let e = match &def.body {
            Some(DefBody::Term(t)) => Expanded::Term(self.term(t)?),
            Some(DefBody::Formula(f)) => Expanded::Formula(self.formula(f)?),
            Some(DefBody::Program(p)) => Expanded::Program(self.program(p)?),
            _ => unreachable!("filtered in new()"),
        };
        self.stack.pop();
        self.done.insert(name.to_string(), e.clone());
        Ok(Some((e, def)))
    }

    fn fixed_constant(&self, x: &str) -> bool {
        self.fixed.get(x).is_some_and(|(_, arity)| *arity == 0)
    }

    /// Substitution of `args` for the parameters of `def`.
    fn param_subst(def: &Definition, args: &[Term]) -> Subst {
        let mut s = Subst::default();
        let params = def.params.as_deref().unwrap_or(&[]);
        for (i, (p, a)) in params.iter().zip(args).enumerate() {
            match &p.name {
                Some(n) => {
                    s.vars.insert(n.clone(), a.clone());
                }
                None => {
                    s.dots.insert(Some(i as u32), a.clone());
                    if params.len() == 1 {
                        s.dots.insert(None, a.clone());
                    }
                }
            }
        }
        s
    }

    fn arity_ok(&self, def: &Definition, n: usize) -> R<()> {
        if def.arity() != n {
            return Err(Box::new(self.source.diag(
                def.span.0.clone(),
                format!(
                    "`{}` takes {} argument(s) but is used with {n}",
                    def.name,
                    def.arity()
                ),
            )));
        }
        Ok(())
    }

    pub fn term(&mut self, t: &Term) -> R<Term> {
        let b = |s: &mut Self, x: &Term| -> R<Box<Term>> { Ok(Box::new(s.term(x)?)) };
        Ok(match t {
            Term::Number(_) | Term::DiffSymbol(_) | Term::Dot(_) => t.clone(),
            // A nullary interpreted constant written without parentheses (`pi`); the sort
            // check forbids binding or assigning a declared constant, so `x` is that constant.
            Term::Var(x) if self.fixed_constant(x) => {
                Term::FuncApp(self.fixed[x.as_str()].0.clone(), Vec::new())
            }
            Term::Var(x) => match self.body(x)? {
                Some((Expanded::Term(e), def)) if def.arity() == 0 => e,
                _ => t.clone(),
            },
            Term::FuncApp(f, args) => {
                let args: Vec<Term> = args.iter().map(|a| self.term(a)).collect::<R<_>>()?;
                if let Some((q, _)) = self.fixed.get(f.as_str()) {
                    return Ok(Term::FuncApp(q.clone(), args));
                }
                match self.body(f)? {
                    Some((Expanded::Term(e), def)) => {
                        self.arity_ok(def, args.len())?;
                        subst_term(&e, &Self::param_subst(def, &args))
                    }
                    _ => Term::FuncApp(f.clone(), args),
                }
            }
            Term::Neg(a) => Term::Neg(b(self, a)?),
            Term::Add(x, y) => Term::Add(b(self, x)?, b(self, y)?),
            Term::Sub(x, y) => Term::Sub(b(self, x)?, b(self, y)?),
            Term::Mul(x, y) => Term::Mul(b(self, x)?, b(self, y)?),
            Term::Div(x, y) => Term::Div(b(self, x)?, b(self, y)?),
            Term::Pow(x, y) => Term::Pow(b(self, x)?, b(self, y)?),
            Term::Pair(x, y) => Term::Pair(b(self, x)?, b(self, y)?),
            Term::Differential(x) => Term::Differential(b(self, x)?),
        })
    }

    pub fn formula(&mut self, f: &Formula) -> R<Formula> {
        let b = |s: &mut Self, x: &Formula| -> R<Box<Formula>> { Ok(Box::new(s.formula(x)?)) };
        Ok(match f {
            Formula::True | Formula::False => f.clone(),
            Formula::Cmp(op, x, y) => Formula::Cmp(*op, self.term(x)?, self.term(y)?),
            Formula::Not(g) => Formula::Not(b(self, g)?),
            Formula::And(..) | Formula::Or(..) => map_chain(f, |g| self.formula(g))?,
            Formula::Imply(x, y) => Formula::Imply(b(self, x)?, b(self, y)?),
            Formula::Equiv(x, y) => Formula::Equiv(b(self, x)?, b(self, y)?),
            Formula::Forall(vs, g) => Formula::Forall(vs.clone(), b(self, g)?),
            Formula::Exists(vs, g) => Formula::Exists(vs.clone(), b(self, g)?),
            Formula::Box(p, g) => Formula::Box(Box::new(self.program(p)?), b(self, g)?),
            Formula::Diamond(p, g) => Formula::Diamond(Box::new(self.program(p)?), b(self, g)?),
            Formula::Pred(name, args) => {
                let args: Option<Vec<Term>> = args
                    .as_ref()
                    .map(|a| a.iter().map(|t| self.term(t)).collect::<R<_>>())
                    .transpose()?;
                match self.body(name)? {
                    Some((Expanded::Formula(body), def)) => {
                        let a = args.as_deref().unwrap_or(&[]);
                        self.arity_ok(def, a.len())?;
                        subst_formula(&body, &Self::param_subst(def, a)).map_err(|c| {
                            Box::new(self.source.diag(
                                def.span.0.clone(),
                                format!(
                                    "cannot expand `{name}`: the argument's variable `{}` would be captured by a program in the definition",
                                    c.var
                                ),
                            ))
                        })?
                    }
                    _ => Formula::Pred(name.clone(), args),
                }
            }
            Formula::Refines(x, y) => {
                Formula::Refines(Box::new(self.program(x)?), Box::new(self.program(y)?))
            }
            Formula::ProgEq(x, y) => {
                Formula::ProgEq(Box::new(self.program(x)?), Box::new(self.program(y)?))
            }
            Formula::Differential(g) => Formula::Differential(b(self, g)?),
        })
    }

    fn annotations(&mut self, ann: &[Annotation]) -> R<Vec<Annotation>> {
        ann.iter()
            .map(|a| {
                Ok(match a {
                    Annotation::Invariant(fs) => {
                        Annotation::Invariant(fs.iter().map(|f| self.formula(f)).collect::<R<_>>()?)
                    }
                    Annotation::Variant(fs) => {
                        Annotation::Variant(fs.iter().map(|f| self.formula(f)).collect::<R<_>>()?)
                    }
                })
            })
            .collect()
    }

    pub fn program(&mut self, p: &Program) -> R<Program> {
        let b = |s: &mut Self, x: &Program| -> R<Box<Program>> { Ok(Box::new(s.program(x)?)) };
        Ok(match p {
            Program::Assign(x, e) => Program::Assign(x.clone(), self.term(e)?),
            Program::AssignAny(_) => p.clone(),
            Program::Test(q) => Program::Test(self.formula(q)?),
            Program::Ode(ode) => Program::Ode(OdeSystem {
                equations: ode
                    .equations
                    .iter()
                    .map(|(x, e)| Ok((x.clone(), self.term(e)?)))
                    .collect::<R<_>>()?,
                domain: ode.domain.as_ref().map(|q| self.formula(q)).transpose()?,
                annotations: self.annotations(&ode.annotations)?,
            }),
            Program::Choice(x, y) => Program::Choice(b(self, x)?, b(self, y)?),
            Program::Seq(x, y) => Program::Seq(b(self, x)?, b(self, y)?),
            Program::Loop(x, ann) => Program::Loop(b(self, x)?, self.annotations(ann)?),
            Program::If(q, x, y) => Program::If(
                self.formula(q)?,
                b(self, x)?,
                y.as_ref().map(|y| b(self, y)).transpose()?,
            ),
            Program::Const(a) => match self.body(a)? {
                Some((Expanded::Program(body), _)) => body,
                _ => p.clone(),
            },
        })
    }
}

impl Entry {
    /// The problem with all definitions expanded (after the sort check).
    pub fn expanded_problem(&self) -> Result<Formula, Diagnostic> {
        self.check()?;
        self.expand_formula(&self.problem)
    }

    /// Expands the entry's definitions in any formula (e.g. a predicate body or an invariant).
    pub fn expand_formula(&self, f: &Formula) -> Result<Formula, Diagnostic> {
        let e = Expander::new(self).formula(f).map_err(|d| *d)?;
        Ok(self.constants().formula(&e))
    }

    pub fn expand_term(&self, t: &Term) -> Result<Term, Diagnostic> {
        let e = Expander::new(self).term(t).map_err(|d| *d)?;
        Ok(self.constants().term(&e))
    }

    pub fn expand_program(&self, p: &Program) -> Result<Program, Diagnostic> {
        let e = Expander::new(self).program(p).map_err(|d| *d)?;
        Ok(self.constants().program(&e))
    }

    /// The declared, undefined nullary constants (`Real A;`, `Real A();`).
    fn constants(&self) -> UnifyConstants {
        UnifyConstants(
            self.all_definitions()
                .filter(|d| {
                    d.sort == crate::archive::Sort::Real
                        && d.arity() == 0
                        && d.body.is_none()
                        && d.interpretation.is_none()
                })
                .map(|d| d.name.clone())
                .collect(),
        )
    }

    /// The fully expanded body of predicate `name` applied to `args`.
    pub fn expand_predicate(&self, name: &str, args: &[Term]) -> Result<Formula, Diagnostic> {
        if self.predicate(name).is_none() {
            return Err(self.source.diag(
                self.span.0.clone(),
                format!("entry `{}` has no predicate definition `{name}`", self.name),
            ));
        }
        let call = match self.definition(name).and_then(|d| d.params.as_ref()) {
            None => Formula::Pred(name.to_string(), None),
            Some(_) => Formula::Pred(name.to_string(), Some(args.to_vec())),
        };
        self.expand_formula(&call)
    }
}

/// One spelling for each declared constant: a constant declared `Real A;` may be written `A` or
/// `A()`, and both mean the same symbol (as in KeYmaera X), so after expansion every `A()` is
/// written `A`. Applied to fully expanded expressions only, where no definition parameter is
/// left that could capture the name; the sort check forbids quantifying over, assigning or
/// differentiating a declared constant, so `A` is never bound and stays rigid.
struct UnifyConstants(std::collections::HashSet<String>);

impl UnifyConstants {
    fn term(&self, t: &Term) -> Term {
        t.rewrite(&mut |t| match t {
            Term::FuncApp(f, args) if args.is_empty() && self.0.contains(f) => {
                Some(Term::Var(f.clone()))
            }
            _ => None,
        })
    }

    fn formula(&self, f: &Formula) -> Formula {
        if self.0.is_empty() {
            return f.clone();
        }
        let b = |x: &Formula| Box::new(self.formula(x));
        match f {
            Formula::True | Formula::False => f.clone(),
            Formula::Cmp(op, x, y) => Formula::Cmp(*op, self.term(x), self.term(y)),
            Formula::Not(g) => Formula::Not(b(g)),
            Formula::And(..) | Formula::Or(..) => {
                let ok = |g: &Formula| Ok::<_, std::convert::Infallible>(self.formula(g));
                map_chain(f, ok).unwrap_or_else(|never| match never {})
            }
            Formula::Imply(x, y) => Formula::Imply(b(x), b(y)),
            Formula::Equiv(x, y) => Formula::Equiv(b(x), b(y)),
            Formula::Forall(vs, g) => Formula::Forall(vs.clone(), b(g)),
            Formula::Exists(vs, g) => Formula::Exists(vs.clone(), b(g)),
            Formula::Box(p, g) => Formula::Box(Box::new(self.program(p)), b(g)),
            Formula::Diamond(p, g) => Formula::Diamond(Box::new(self.program(p)), b(g)),
            Formula::Pred(n, args) => Formula::Pred(
                n.clone(),
                args.as_ref()
                    .map(|a| a.iter().map(|t| self.term(t)).collect()),
            ),
            Formula::Refines(x, y) => {
                Formula::Refines(Box::new(self.program(x)), Box::new(self.program(y)))
            }
            Formula::ProgEq(x, y) => {
                Formula::ProgEq(Box::new(self.program(x)), Box::new(self.program(y)))
            }
            Formula::Differential(g) => Formula::Differential(b(g)),
        }
    }

    fn annotations(&self, ann: &[Annotation]) -> Vec<Annotation> {
        ann.iter()
            .map(|a| match a {
                Annotation::Invariant(fs) => {
                    Annotation::Invariant(fs.iter().map(|f| self.formula(f)).collect())
                }
                Annotation::Variant(fs) => {
                    Annotation::Variant(fs.iter().map(|f| self.formula(f)).collect())
                }
            })
            .collect()
    }

    fn program(&self, p: &Program) -> Program {
        if self.0.is_empty() {
            return p.clone();
        }
        let b = |x: &Program| Box::new(self.program(x));
        match p {
            Program::Assign(x, e) => Program::Assign(x.clone(), self.term(e)),
            Program::AssignAny(_) | Program::Const(_) => p.clone(),
            Program::Test(q) => Program::Test(self.formula(q)),
            Program::Ode(ode) => Program::Ode(OdeSystem {
                equations: ode
                    .equations
                    .iter()
                    .map(|(x, e)| (x.clone(), self.term(e)))
                    .collect(),
                domain: ode.domain.as_ref().map(|q| self.formula(q)),
                annotations: self.annotations(&ode.annotations),
            }),
            Program::Choice(x, y) => Program::Choice(b(x), b(y)),
            Program::Seq(x, y) => Program::Seq(b(x), b(y)),
            Program::Loop(x, ann) => Program::Loop(b(x), self.annotations(ann)),
            Program::If(q, x, y) => Program::If(self.formula(q), b(x), y.as_ref().map(|y| b(y))),
        }
    }
}

/// The `@invariant(...)` formulas on the loops and ODEs of a formula, in source order.
pub fn collect_invariants(f: &Formula) -> Vec<Formula> {
    let mut out = Vec::new();
    inv_formula(f, &mut out);
    out
}

fn inv_formula(f: &Formula, out: &mut Vec<Formula>) {
    match f {
        Formula::True | Formula::False | Formula::Cmp(..) | Formula::Pred(..) => {}
        Formula::Not(g)
        | Formula::Differential(g)
        | Formula::Forall(_, g)
        | Formula::Exists(_, g) => inv_formula(g, out),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            inv_formula(a, out);
            inv_formula(b, out);
        }
        Formula::Box(p, g) | Formula::Diamond(p, g) => {
            inv_program(p, out);
            inv_formula(g, out);
        }
        Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
            inv_program(a, out);
            inv_program(b, out);
        }
    }
}

fn inv_annotations(ann: &[Annotation], out: &mut Vec<Formula>) {
    for a in ann {
        if let Annotation::Invariant(fs) = a {
            out.extend(fs.iter().cloned());
        }
    }
}

fn inv_program(p: &Program, out: &mut Vec<Formula>) {
    match p {
        Program::Assign(..) | Program::AssignAny(_) | Program::Const(_) => {}
        Program::Test(q) => inv_formula(q, out),
        Program::Ode(ode) => inv_annotations(&ode.annotations, out),
        Program::Choice(a, b) | Program::Seq(a, b) => {
            inv_program(a, out);
            inv_program(b, out);
        }
        Program::Loop(a, ann) => {
            inv_program(a, out);
            inv_annotations(ann, out);
        }
        Program::If(q, a, b) => {
            inv_formula(q, out);
            inv_program(a, out);
            if let Some(b) = b {
                inv_program(b, out);
            }
        }
    }
}

/// `f`, a chain of `∧` (or of `∨`), with `g` applied to each link that is not itself of the
/// chain's connective; right-nested chains are walked iteratively (generated archives have
/// thousands of conjuncts, which recursion would overflow).
fn map_chain<E>(
    f: &Formula,
    mut g: impl FnMut(&Formula) -> Result<Formula, E>,
) -> Result<Formula, E> {
    let is_and = matches!(f, Formula::And(..));
    let mut parts = Vec::new();
    let mut cur = f;
    while let (Formula::And(l, r), true) | (Formula::Or(l, r), false) = (cur, is_and) {
        parts.push(g(l)?);
        cur = r;
    }
    let mut acc = g(cur)?;
    while let Some(l) = parts.pop() {
        acc = if is_and {
            Formula::And(Box::new(l), Box::new(acc))
        } else {
            Formula::Or(Box::new(l), Box::new(acc))
        };
    }
    Ok(acc)
}
