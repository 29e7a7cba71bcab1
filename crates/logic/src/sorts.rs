//! Sort and arity check of an entry: every symbol is declared with the sort and arity it is used
//! at, terms are not used as formulas (nor formulas as terms), programs do not assign constant
//! symbols, and (when the entry declares `ProgramVariables`) every variable is declared.
//!
//! An entry without a `ProgramVariables` block gets its undeclared symbols inferred (bare names
//! are variables, applications are function/predicate symbols, `a;` a program constant), as
//! small KeYmaera X examples without declarations expect.
//! Errors point at the first offending occurrence of the name in the problem or definition.

use crate::archive::{DefBody, Definition, Entry, Sort};
use crate::ast::{Annotation, Formula, Program, Term};
use crate::diag::Diagnostic;
use crate::lexer::{tokenize, Tok};
use crate::symbols::Symbol;
use std::collections::HashMap;
use std::ops::Range;

/// What a symbol use needs to report.
struct Ctx<'e> {
    entry: &'e Entry,
    defs: HashMap<&'e str, &'e Definition>,
    strict: bool,
    /// Source region being checked (problem or definition) for locating names.
    region: Range<usize>,
    /// Variables bound by quantifiers or parameters in scope.
    scope: Vec<String>,
    /// Dot terms are allowed inside definitions only.
    dots_allowed: bool,
    /// Inside `@invariant(...)`, where KeYmaera X allows `old(e)` (the value before the ODE).
    in_annotation: bool,
    /// The kind each undeclared name was first used as (entries without `ProgramVariables`
    /// infer their symbols): one name may not be two symbols, e.g. the variable `x` and the
    /// constant `x()`, which KeYmaera X rejects too.
    inferred: HashMap<String, Symbol>,
}

type R = Result<(), Box<Diagnostic>>;

/// Which token sequence marks the offending occurrence.
#[derive(Clone, Copy)]
enum Occ {
    Any,
    Assigned,
    Applied,
    /// Not followed by `(`.
    Bare,
}

impl<'e> Ctx<'e> {
    fn err(&self, name: &str, occ: Occ, msg: String) -> Box<Diagnostic> {
        let span = self.locate(name, occ).unwrap_or(self.region.clone());
        Box::new(self.entry.source.diag(span, msg))
    }

    /// Finds the first occurrence of `name` in the region (by re-lexing it).
    fn locate(&self, name: &str, occ: Occ) -> Option<Range<usize>> {
        let src = self.entry.source.text();
        let region = src.get(self.region.clone())?;
        let toks = tokenize("", region).ok()?;
        let base = self.region.start;
        let mut fallback = None;
        for (i, t) in toks.iter().enumerate() {
            if t.tok == Tok::Ident && &region[t.span.clone()] == name {
                let next = toks.get(i + 1).map(|t| t.tok);
                let hit = match occ {
                    Occ::Any => true,
                    Occ::Assigned => matches!(next, Some(Tok::Assign | Tok::Prime)),
                    Occ::Applied => next == Some(Tok::LParen),
                    Occ::Bare => next != Some(Tok::LParen),
                };
                let span = (t.span.start + base)..(t.span.end + base);
                if hit {
                    return Some(span);
                }
                fallback.get_or_insert(span);
            }
        }
        fallback
    }

    fn in_scope(&self, x: &str) -> bool {
        self.scope.iter().any(|v| v == x)
    }

    /// Records that the undeclared name of `sym` is used as that symbol; an error when it was
    /// used as a symbol of another kind (or arity) before.
    fn infer(&mut self, sym: Symbol, occ: Occ) -> R {
        let name = sym.name().to_string();
        match self.inferred.get(&name) {
            Some(prev) if *prev != sym => Err(self.err(
                &name,
                occ,
                format!(
                    "`{name}` is used both as the {} `{prev}` and as the {} `{sym}`: one name \
                     may only stand for one symbol",
                    prev.kind_name(),
                    sym.kind_name()
                ),
            )),
            Some(_) => Ok(()),
            None => {
                self.inferred.insert(name, sym);
                Ok(())
            }
        }
    }

    fn implicit_parameter(&self, x: &str) -> bool {
        self.entry.all_definitions().any(|d| {
            matches!(d.body, Some(DefBody::Implicit(_)))
                && d.params
                    .iter()
                    .flatten()
                    .any(|p| p.name.as_deref() == Some(x))
        })
    }

    fn variable(&mut self, x: &str, occ: Occ) -> R {
        // Parameters are local, and quantified names were inferred as variables at their binder.
        if self.in_scope(x) || self.entry.is_program_var(x) {
            return Ok(());
        }
        match self.defs.get(x) {
            Some(d) => match d.sort {
                Sort::Real if d.arity() == 0 => Ok(()),
                Sort::Real => Err(self.err(
                    x,
                    occ,
                    format!(
                        "function `{x}` takes {} argument(s) but is used without arguments",
                        d.arity()
                    ),
                )),
                Sort::Bool => Err(self.err(
                    x,
                    occ,
                    format!("predicate `{x}` used as a term (it is declared Bool)"),
                )),
                Sort::Program => Err(self.err(x, occ, format!("program `{x}` used as a term"))),
            },
            // KeYmaera X's own archives use the parameter of an implicit definition
            // (`implicit Real tanh(Real t) = {..}`) as a variable of the entry without
            // declaring it (examples/implicitdefinitions.kyx, which KeYmaera X proves); it is
            // an ordinary state variable there, inferred like the names of an entry without
            // declarations.
            None if self.strict && !self.implicit_parameter(x) => Err(self.err(
                x,
                occ,
                format!("undeclared variable `{x}`: declare it in ProgramVariables or Definitions"),
            )),
            None => self.infer(Symbol::Var(x.to_string()), occ),
        }
    }

    fn term(&mut self, t: &Term) -> R {
        match t {
            Term::Number(_) => Ok(()),
            Term::Var(x) => self.variable(x, Occ::Bare),
            Term::DiffSymbol(x) => {
                if self.defs.contains_key(x.as_str()) && !self.in_scope(x) {
                    return Err(self.err(
                        x,
                        Occ::Any,
                        format!(
                            "`{x}'`: `{x}` is a constant symbol, it has no differential symbol"
                        ),
                    ));
                }
                self.variable(x, Occ::Any)
            }
            Term::Dot(_) => {
                if self.dots_allowed {
                    Ok(())
                } else {
                    Err(Box::new(self.entry.source.diag(
                        self.region.clone(),
                        "dot terms `.`/`._i` may only appear in definitions",
                    )))
                }
            }
            Term::FuncApp(f, args) => {
                for a in args {
                    self.term(a)?;
                }
                if f == "old"
                    && args.len() == 1
                    && self.in_annotation
                    && !self.defs.contains_key("old")
                {
                    return Ok(());
                }
                match self.defs.get(f.as_str()) {
                    Some(d) if d.sort == Sort::Real => {
                        if d.arity() != args.len() {
                            Err(self.err(
                                f,
                                Occ::Applied,
                                format!(
                                    "wrong number of arguments: `{f}` takes {} but got {}",
                                    d.arity(),
                                    args.len()
                                ),
                            ))
                        } else {
                            Ok(())
                        }
                    }
                    Some(d) if d.sort == Sort::Bool => Err(self.err(
                        f,
                        Occ::Applied,
                        format!("predicate `{f}` used as a term (it is declared Bool)"),
                    )),
                    Some(_) => {
                        Err(self.err(f, Occ::Applied, format!("program `{f}` used as a term")))
                    }
                    None if self.entry.is_program_var(f) || self.in_scope(f) => Err(self.err(
                        f,
                        Occ::Applied,
                        format!("`{f}` is a variable, not a function: write `{f}` without `()`"),
                    )),
                    None if !self.strict => {
                        self.infer(Symbol::Func(f.clone(), args.len()), Occ::Applied)
                    }
                    None => Err(self.err(
                        f,
                        Occ::Applied,
                        format!("unknown function symbol `{f}`: declare it in Definitions"),
                    )),
                }
            }
            Term::Neg(a) | Term::Differential(a) => self.term(a),
            Term::Add(a, b)
            | Term::Sub(a, b)
            | Term::Mul(a, b)
            | Term::Div(a, b)
            | Term::Pow(a, b)
            | Term::Pair(a, b) => {
                self.term(a)?;
                self.term(b)
            }
        }
    }

    fn formula(&mut self, f: &Formula) -> R {
        match f {
            Formula::True | Formula::False => Ok(()),
            Formula::Cmp(_, a, b) => {
                self.term(a)?;
                self.term(b)
            }
            Formula::Not(g) | Formula::Differential(g) => self.formula(g),
            Formula::And(..) | Formula::Or(..) | Formula::Imply(..) | Formula::Equiv(..) => {
                let mut cur = f;
                loop {
                    match cur {
                        Formula::And(a, b)
                        | Formula::Or(a, b)
                        | Formula::Imply(a, b)
                        | Formula::Equiv(a, b) => {
                            self.formula(a)?;
                            cur = b;
                        }
                        other => return self.formula(other),
                    }
                }
            }
            Formula::Forall(vs, g) | Formula::Exists(vs, g) => {
                for v in vs {
                    if self.defs.contains_key(v.as_str()) {
                        return Err(self.err(
                            v,
                            Occ::Any,
                            format!("cannot quantify over `{v}`: it is a symbol declared in Definitions"),
                        ));
                    }
                }
                for v in vs {
                    if !self.entry.is_program_var(v) {
                        self.infer(Symbol::Var(v.clone()), Occ::Any)?;
                    }
                }
                let n = self.scope.len();
                self.scope.extend(vs.iter().cloned());
                let r = self.formula(g);
                self.scope.truncate(n);
                r
            }
            Formula::Box(p, g) | Formula::Diamond(p, g) => {
                self.program(p)?;
                self.formula(g)
            }
            Formula::Pred(p, args) => {
                let n = args.as_ref().map_or(0, |a| a.len());
                for a in args.iter().flatten() {
                    self.term(a)?;
                }
                match self.defs.get(p.as_str()) {
                    Some(d) if d.sort == Sort::Bool => {
                        if d.arity() != n {
                            Err(self.err(
                                p,
                                Occ::Any,
                                format!(
                                    "wrong number of arguments: `{p}` takes {} but got {n}",
                                    d.arity()
                                ),
                            ))
                        } else {
                            Ok(())
                        }
                    }
                    Some(d) if d.sort == Sort::Real => Err(self.err(
                        p,
                        Occ::Any,
                        format!("term used as formula: `{p}` is declared Real, compare it (e.g. `{p} > 0`)"),
                    )),
                    Some(_) => Err(self.err(
                        p,
                        Occ::Any,
                        format!("program `{p}` used as a formula"),
                    )),
                    None if self.entry.is_program_var(p) || self.in_scope(p) => {
                        Err(self.err(
                            p,
                            Occ::Any,
                            format!("term used as formula: `{p}` is a variable, not a predicate"),
                        ))
                    }
                    None if !self.strict => {
                        let sym = match args {
                            Some(a) => Symbol::Pred(p.clone(), a.len()),
                            None => Symbol::Predicational(p.clone()),
                        };
                        self.infer(sym, Occ::Any)
                    }
                    None => Err(self.err(
                        p,
                        Occ::Any,
                        format!("unknown predicate symbol `{p}`: declare it in Definitions"),
                    )),
                }
            }
            Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
                self.program(a)?;
                self.program(b)
            }
        }
    }

    fn assigned(&mut self, x: &str) -> R {
        if let Some(d) = self.defs.get(x) {
            return Err(self.err(
                x,
                Occ::Assigned,
                format!(
                    "cannot assign to `{x}`: it is a {} symbol declared in Definitions, not a program variable",
                    match d.sort {
                        Sort::Real => "constant",
                        Sort::Bool => "predicate",
                        Sort::Program => "program",
                    }
                ),
            ));
        }
        self.variable(x, Occ::Assigned)
    }

    fn annotations(&mut self, ann: &[Annotation]) -> R {
        let outer = self.in_annotation;
        self.in_annotation = true;
        let r = ann.iter().try_for_each(|a| {
            let (Annotation::Invariant(fs) | Annotation::Variant(fs)) = a;
            fs.iter().try_for_each(|f| self.formula(f))
        });
        self.in_annotation = outer;
        r
    }

    fn program(&mut self, p: &Program) -> R {
        match p {
            Program::Assign(x, e) => {
                self.assigned(x)?;
                self.term(e)
            }
            Program::AssignAny(x) => self.assigned(x),
            Program::Test(q) => self.formula(q),
            Program::Ode(ode) => {
                for (x, e) in &ode.equations {
                    self.assigned(x)?;
                    self.term(e)?;
                }
                if let Some(q) = &ode.domain {
                    self.formula(q)?;
                }
                self.annotations(&ode.annotations)
            }
            Program::Choice(a, b) | Program::Seq(a, b) => {
                self.program(a)?;
                self.program(b)
            }
            Program::Loop(a, ann) => {
                self.program(a)?;
                self.annotations(ann)
            }
            Program::If(q, a, b) => {
                self.formula(q)?;
                self.program(a)?;
                if let Some(b) = b {
                    self.program(b)?;
                }
                Ok(())
            }
            Program::Const(a) => match self.defs.get(a.as_str()) {
                Some(d) if d.sort == Sort::Program => Ok(()),
                Some(_) => Err(self.err(
                    a,
                    Occ::Any,
                    format!("`{a}` is not a program (it is declared as a function or predicate)"),
                )),
                None if !self.strict => self.infer(Symbol::ProgramConst(a.clone()), Occ::Any),
                None => Err(self.err(
                    a,
                    Occ::Any,
                    format!("unknown program `{a}`: define it with `HP {a} ::= {{ ... }};`"),
                )),
            },
        }
    }
}

impl Entry {
    /// Sort/arity check of the problem and of every definition body.
    pub fn check(&self) -> Result<(), Diagnostic> {
        let defs = self
            .all_definitions()
            .map(|d| (d.name.as_str(), d))
            .collect();
        let mut ctx = Ctx {
            entry: self,
            defs,
            strict: !self.program_vars.is_empty(),
            region: 0..0,
            scope: Vec::new(),
            dots_allowed: true,
            in_annotation: false,
            inferred: HashMap::new(),
        };
        for d in self.all_definitions() {
            ctx.region = d.span.0.clone();
            ctx.scope = d
                .params
                .iter()
                .flatten()
                .filter_map(|p| p.name.clone())
                .collect();
            ctx.dots_allowed = true;
            if let Some(i) = &d.interpretation {
                ctx.formula(i).map_err(|e| *e)?;
            }
            match &d.body {
                Some(DefBody::Term(t)) => ctx.term(t),
                Some(DefBody::Formula(f)) => ctx.formula(f),
                Some(DefBody::Program(p)) => ctx.program(p),
                // Implicit definitions assign to the function symbols they define.
                Some(DefBody::Implicit(_)) | None => Ok(()),
            }
            .map_err(|e| *e)?;
        }
        ctx.region = self.problem_span.0.clone();
        ctx.scope.clear();
        ctx.dots_allowed = false;
        ctx.formula(&self.problem).map_err(|e| *e)?;
        Ok(())
    }
}
