//! Static semantics: free, bound and must-bound variables, as KeYmaera X's `StaticSemantics`.
//!
//! Names are variables (`x`) and differential symbols (written `x'`). A bare name `A` counts as a
//! variable even when it is a constant symbol declared in `Definitions`; callers filter those.
//! Function and predicate symbols (`f(x)`, `A()`) are not variables. A program constant `a;`
//! may read and write anything, so its free and bound sets are [`VarSet::top`].
//!
//! Rules (with `x'` for differential symbols):
//! * `FV((e)') = FV(e) ∪ FV(e)'`; `FV(∀x P) = FV(P)\{x}`; `FV([a]P) = FV(a) ∪ (FV(P)\MBV(a))`.
//! * `x:=e`: FV = FV(e), BV = MBV = {x}. `x:=*`: FV = ∅, BV = MBV = {x}. `?Q`: FV = FV(Q), BV = ∅.
//! * `{x'=e & Q}`: FV = {x} ∪ FV(e) ∪ FV(Q), BV = MBV = {x, x'}.
//! * `a ++ b`: FV, BV unions, MBV intersection. `a; b`: FV = FV(a) ∪ (FV(b)\MBV(a)), BV union,
//!   MBV union. `{a}*`: FV(a), BV(a), MBV = ∅. `if (Q) {a} else {b}` is `?Q;a ++ ?!Q;b`.

use crate::ast::{Formula, Program, Term};
use std::collections::BTreeSet;

/// A set of variable names, or "all variables" (`top`, from program constants).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct VarSet {
    pub names: BTreeSet<String>,
    /// Every variable (conservatively) belongs to the set.
    pub top: bool,
}

impl VarSet {
    pub fn new() -> Self {
        VarSet::default()
    }
    pub fn top() -> Self {
        VarSet {
            names: BTreeSet::new(),
            top: true,
        }
    }
    pub fn from_names<I: IntoIterator<Item = S>, S: Into<String>>(it: I) -> Self {
        VarSet {
            names: it.into_iter().map(Into::into).collect(),
            top: false,
        }
    }
    pub fn contains(&self, x: &str) -> bool {
        self.top || self.names.contains(x)
    }
    pub fn insert(&mut self, x: impl Into<String>) {
        self.names.insert(x.into());
    }
    pub fn union_with(&mut self, o: &VarSet) {
        self.top |= o.top;
        self.names.extend(o.names.iter().cloned());
    }
    /// `self \ o`; a top set stays top (over-approximation, sound for free variables).
    pub fn minus(&self, o: &VarSet) -> VarSet {
        if o.top {
            return VarSet {
                names: BTreeSet::new(),
                top: self.top,
            };
        }
        VarSet {
            names: self.names.difference(&o.names).cloned().collect(),
            top: self.top,
        }
    }
    pub fn intersect(&self, o: &VarSet) -> VarSet {
        match (self.top, o.top) {
            (true, true) => VarSet::top(),
            (true, false) => o.clone(),
            (false, true) => self.clone(),
            (false, false) => VarSet::from_names(self.names.intersection(&o.names).cloned()),
        }
    }
    pub fn is_empty(&self) -> bool {
        !self.top && self.names.is_empty()
    }
    /// The differential symbols `x'` of the plain variables in the set.
    fn primed(&self) -> VarSet {
        VarSet {
            names: self
                .names
                .iter()
                .filter(|n| !n.ends_with('\''))
                .map(|n| format!("{n}'"))
                .collect(),
            top: self.top,
        }
    }
}

pub fn term_vars(t: &Term) -> VarSet {
    let mut s = VarSet::new();
    add_term(&mut s, t);
    s
}

fn add_term(s: &mut VarSet, t: &Term) {
    match t {
        Term::Number(_) | Term::Dot(_) => {}
        Term::Var(x) => s.insert(x.clone()),
        Term::DiffSymbol(x) => s.insert(format!("{x}'")),
        Term::FuncApp(_, args) => args.iter().for_each(|a| add_term(s, a)),
        Term::Neg(a) => add_term(s, a),
        Term::Add(a, b)
        | Term::Sub(a, b)
        | Term::Mul(a, b)
        | Term::Div(a, b)
        | Term::Pow(a, b)
        | Term::Pair(a, b) => {
            add_term(s, a);
            add_term(s, b);
        }
        Term::Differential(e) => {
            let inner = term_vars(e);
            s.union_with(&inner.primed());
            s.union_with(&inner);
        }
    }
}

/// Free variables of a formula.
pub fn free_vars(f: &Formula) -> VarSet {
    match f {
        Formula::True | Formula::False => VarSet::new(),
        Formula::Cmp(_, a, b) => {
            let mut s = term_vars(a);
            s.union_with(&term_vars(b));
            s
        }
        Formula::Not(g) => free_vars(g),
        Formula::And(..) | Formula::Or(..) | Formula::Imply(..) | Formula::Equiv(..) => {
            // Iterate along right-nested chains to spare the stack.
            let mut s = VarSet::new();
            let mut cur = f;
            loop {
                match cur {
                    Formula::And(a, b)
                    | Formula::Or(a, b)
                    | Formula::Imply(a, b)
                    | Formula::Equiv(a, b) => {
                        s.union_with(&free_vars(a));
                        cur = b;
                    }
                    other => {
                        s.union_with(&free_vars(other));
                        break;
                    }
                }
            }
            s
        }
        Formula::Forall(vs, g) | Formula::Exists(vs, g) => {
            free_vars(g).minus(&VarSet::from_names(vs.iter().cloned()))
        }
        Formula::Box(p, g) | Formula::Diamond(p, g) => {
            let mut s = program_free_vars(p);
            s.union_with(&free_vars(g).minus(&must_bound_vars(p)));
            s
        }
        Formula::Pred(_, args) => {
            let mut s = VarSet::new();
            for a in args.iter().flatten() {
                add_term(&mut s, a);
            }
            s
        }
        Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
            let mut s = program_free_vars(a);
            s.union_with(&program_free_vars(b));
            s
        }
        Formula::Differential(g) => {
            let inner = free_vars(g);
            let mut s = inner.primed();
            s.union_with(&inner);
            s
        }
    }
}

/// Variables bound in a formula (by quantifiers and modalities).
pub fn formula_bound_vars(f: &Formula) -> VarSet {
    match f {
        Formula::True | Formula::False | Formula::Cmp(..) | Formula::Pred(..) => VarSet::new(),
        Formula::Not(g) | Formula::Differential(g) => formula_bound_vars(g),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            let mut s = formula_bound_vars(a);
            s.union_with(&formula_bound_vars(b));
            s
        }
        Formula::Forall(vs, g) | Formula::Exists(vs, g) => {
            let mut s = formula_bound_vars(g);
            vs.iter().for_each(|v| s.insert(v.clone()));
            s
        }
        Formula::Box(p, g) | Formula::Diamond(p, g) => {
            let mut s = bound_vars(p);
            s.union_with(&formula_bound_vars(g));
            s
        }
        Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
            let mut s = bound_vars(a);
            s.union_with(&bound_vars(b));
            s
        }
    }
}

/// Free variables of a program (read before they are surely written).
pub fn program_free_vars(p: &Program) -> VarSet {
    match p {
        Program::Assign(_, e) => term_vars(e),
        Program::AssignAny(_) => VarSet::new(),
        Program::Test(q) => free_vars(q),
        Program::Ode(ode) => {
            let mut s = VarSet::new();
            for (x, e) in &ode.equations {
                s.insert(x.clone());
                add_term(&mut s, e);
            }
            if let Some(q) = &ode.domain {
                s.union_with(&free_vars(q));
            }
            s
        }
        Program::Choice(a, b) => {
            let mut s = program_free_vars(a);
            s.union_with(&program_free_vars(b));
            s
        }
        Program::Seq(a, b) => {
            let mut s = program_free_vars(a);
            s.union_with(&program_free_vars(b).minus(&must_bound_vars(a)));
            s
        }
        Program::Loop(a, _) => program_free_vars(a),
        Program::If(q, a, b) => {
            let mut s = free_vars(q);
            s.union_with(&program_free_vars(a));
            if let Some(b) = b {
                s.union_with(&program_free_vars(b));
            }
            s
        }
        Program::Const(_) => VarSet::top(),
    }
}

/// Variables a program may write (for an ODE: each `x` and `x'`).
pub fn bound_vars(p: &Program) -> VarSet {
    match p {
        Program::Assign(x, _) | Program::AssignAny(x) => VarSet::from_names([x.clone()]),
        Program::Test(_) => VarSet::new(),
        Program::Ode(ode) => ode_bound(ode),
        Program::Choice(a, b) | Program::Seq(a, b) => {
            let mut s = bound_vars(a);
            s.union_with(&bound_vars(b));
            s
        }
        Program::Loop(a, _) => bound_vars(a),
        Program::If(_, a, b) => {
            let mut s = bound_vars(a);
            if let Some(b) = b {
                s.union_with(&bound_vars(b));
            }
            s
        }
        Program::Const(_) => VarSet::top(),
    }
}

fn ode_bound(ode: &crate::ast::OdeSystem) -> VarSet {
    let mut s = VarSet::new();
    for (x, _) in &ode.equations {
        s.insert(x.clone());
        s.insert(format!("{x}'"));
    }
    s
}

/// Variables every run of the program writes.
pub fn must_bound_vars(p: &Program) -> VarSet {
    match p {
        Program::Assign(x, _) | Program::AssignAny(x) => VarSet::from_names([x.clone()]),
        Program::Test(_) | Program::Loop(..) | Program::Const(_) => VarSet::new(),
        Program::Ode(ode) => ode_bound(ode),
        Program::Choice(a, b) => must_bound_vars(a).intersect(&must_bound_vars(b)),
        Program::Seq(a, b) => {
            let mut s = must_bound_vars(a);
            s.union_with(&must_bound_vars(b));
            s
        }
        Program::If(_, a, b) => match b {
            Some(b) => must_bound_vars(a).intersect(&must_bound_vars(b)),
            None => VarSet::new(),
        },
    }
}
