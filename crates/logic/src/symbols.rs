//! Symbols: the one definition of what a name in a dL expression *is*, and of every set of names
//! built from it (static semantics, occurrences for freshness, the keys that valuations and the
//! SMT translation use).
//!
//! Every component that asks "which names does this mention", "which variables does this read or
//! write", "is this name fresh" or "what is this symbol called in SMT-LIB" asks this module: the
//! expander, substitution, the sort checker, evaluation, the SMT translation, ModelPlex, and the
//! prover's kernel and tactics. A review found false formulas proved because two components
//! disagreed about whether the constant `x()` and the variable `x` are the same thing; keeping a
//! single definition is the fix.
//!
//! # Kinds
//! [`Symbol`] has one variant per kind, and symbols of different kinds are different symbols even
//! when they share a name (as in KeYmaera X):
//! * variables `x` (state: written by programs, bound by quantifiers);
//! * differential symbols `x'` (state);
//! * function symbols `f(e1,..,en)`, including nullary constants `A()` (rigid: the same value in
//!   every state);
//! * predicate symbols `p(e1,..,en)`, including `p()` (rigid);
//! * predicationals: a bare predicate name `P` without parentheses (state-dependent: its truth may
//!   depend on every variable);
//! * program constants `a;` (may read and write every variable).
//!
//! # Static semantics
//! [`free_vars`], [`bound_vars`], [`must_bound_vars`] and [`program_free_vars`] are KeYmaera X's
//! `StaticSemantics` over the state symbols (variables and differential symbols). A
//! predicational or a program constant is uninterpreted state-dependent syntax, so a formula or
//! program that contains one reads (and, for programs, writes) *every* variable: its sets are
//! [`VarSet::top`]. Rules (with `x'` for differential symbols):
//! * `FV((e)') = FV(e) ∪ FV(e)'`; `FV(∀x P) = FV(P)\{x}`; `FV([a]P) = FV(a) ∪ (FV(P)\MBV(a))`.
//! * `x:=e`: FV = FV(e), BV = MBV = {x}. `x:=*`: FV = ∅, BV = MBV = {x}. `?Q`: FV = FV(Q), BV = ∅.
//! * `{x'=e & Q}`: FV = {x} ∪ FV(e) ∪ FV(Q), BV = MBV = {x, x'}.
//! * `a ++ b`: FV, BV unions, MBV intersection. `a; b`: FV = FV(a) ∪ (FV(b)\MBV(a)), BV union,
//!   MBV union. `{a}*`: FV(a), BV(a), MBV = ∅. `if (Q) {a} else {b}` is `?Q;a ++ ?!Q;b`.
//!
//! In a [`VarSet`] a variable is its name `x` and a differential symbol is `x'` ([`diff_name`]);
//! identifiers cannot contain `'`, so the two never collide.
//!
//! # Freshness
//! [`names_in_formula`] (and its siblings) collect the names of *every* symbol of every kind,
//! wherever it occurs (free, bound, in binders, programs and annotations). A name produced by
//! [`fresh_name`] or [`FreshNames`] from such a set is therefore new as a variable, as a function,
//! as a predicate and as a program, so a tactic's `x_0` can never be confused with a declared
//! constant `x_0()`.
//!
//! # Keys
//! Valuations ([`crate::eval::Valuation`]) and SMT-LIB scripts name the arithmetic symbols by
//! [`Symbol::key`]: `x` for the variable and `x()` for the nullary function, so the two are
//! different SMT constants and a quantifier over `x` cannot capture `x()`.

use crate::ast::{Annotation, Formula, OdeSystem, Program, Term};
use std::collections::BTreeSet;
use std::fmt;

/// A symbol: a name together with its kind.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Symbol {
    /// A variable `x` (also a constant declared `Real A;` and written without parentheses: the
    /// sort checker forbids binding those, so they behave as rigid names).
    Var(String),
    /// The differential symbol `x'`.
    DiffSym(String),
    /// A function symbol applied to `arity` arguments; `A()` has arity 0.
    Func(String, usize),
    /// A predicate symbol applied to `arity` arguments; `p()` has arity 0.
    Pred(String, usize),
    /// A bare predicate name `P` (no parentheses): state-dependent.
    Predicational(String),
    /// A program constant `a;`: reads and writes any variable.
    ProgramConst(String),
}

impl Symbol {
    /// The name, without kind.
    pub fn name(&self) -> &str {
        match self {
            Symbol::Var(n)
            | Symbol::DiffSym(n)
            | Symbol::Func(n, _)
            | Symbol::Pred(n, _)
            | Symbol::Predicational(n)
            | Symbol::ProgramConst(n) => n,
        }
    }

    /// The key of an arithmetic symbol in valuations and SMT-LIB scripts: `x` for a variable,
    /// `x()` for a nullary function symbol. Other kinds have no value and no key.
    pub fn key(&self) -> Option<String> {
        match self {
            Symbol::Var(n) => Some(n.clone()),
            Symbol::Func(n, 0) => Some(nullary_key(n)),
            _ => None,
        }
    }

    /// Is this a symbol whose meaning depends on the state (a variable, a differential symbol,
    /// a predicational or a program constant)?
    pub fn is_state_dependent(&self) -> bool {
        matches!(
            self,
            Symbol::Var(_)
                | Symbol::DiffSym(_)
                | Symbol::Predicational(_)
                | Symbol::ProgramConst(_)
        )
    }

    /// What kind of symbol this is, in words (for messages).
    pub fn kind_name(&self) -> &'static str {
        match self {
            Symbol::Var(_) => "variable",
            Symbol::DiffSym(_) => "differential symbol",
            Symbol::Func(_, 0) => "constant (nullary function) symbol",
            Symbol::Func(..) => "function symbol",
            Symbol::Pred(..) => "predicate symbol",
            Symbol::Predicational(_) => "predicational",
            Symbol::ProgramConst(_) => "program constant",
        }
    }
}

impl fmt::Display for Symbol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Symbol::Var(n) | Symbol::Predicational(n) => write!(f, "{n}"),
            Symbol::DiffSym(n) => write!(f, "{n}'"),
            Symbol::Func(n, k) | Symbol::Pred(n, k) => {
                let args = vec!["·"; *k].join(",");
                write!(f, "{n}({args})")
            }
            Symbol::ProgramConst(n) => write!(f, "{n};"),
        }
    }
}

/// The valuation and SMT-LIB key of the nullary function symbol `name()`.
pub fn nullary_key(name: &str) -> String {
    format!("{name}()")
}

/// The [`VarSet`] member that stands for the differential symbol `x'`.
pub fn diff_name(x: &str) -> String {
    format!("{x}'")
}

/// The symbol a term stands for when it is a single arithmetic symbol (`x` or `A()`). An
/// interpreted symbol (`kyx.math.pi()`) is not: it has a fixed meaning, so it must not be
/// valued or sent to SMT as a free constant.
pub fn arith_symbol(t: &Term) -> Option<Symbol> {
    match t {
        Term::Var(x) => Some(Symbol::Var(x.clone())),
        Term::FuncApp(f, args) if args.is_empty() && interpreted(f).is_none() => {
            Some(Symbol::Func(f.clone(), 0))
        }
        _ => None,
    }
}

// ------------------------------------------------------------------ interpreted symbols

/// What an interpreted function symbol means to the components that decide arithmetic.
///
/// After definition expansion ([`crate::expand`]), every use of a function with a fixed meaning
/// (an `import kyx.math...` symbol, a `Real f<< .. >>(..)` interpretation, an `implicit`
/// definition) is written with a qualified name that no `.kyx` identifier can spell:
/// `kyx.math.abs` for the library's own definitions, `interpreted.f` for any other. A plain
/// name is therefore always an uninterpreted symbol (true for every interpretation), and a
/// qualified name is never one: the two cannot be confused by any component.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpreted {
    /// `kyx.math.abs(x)`: `-x` if `x < 0`, else `x`.
    Abs,
    /// `kyx.math.min(x, y)`: `x` if `x < y`, else `y`.
    Min,
    /// `kyx.math.max(x, y)`: `y` if `x < y`, else `x`.
    Max,
    /// Anything else (`exp`, `sin`, `sqrt`, a user's interpretation): no decision procedure
    /// here; a decision that needs one is refused.
    Unsupported,
}

/// The qualifier of the library's symbols after expansion.
pub const LIBRARY_QUALIFIER: &str = "kyx.math.";
/// The qualifier of other interpreted or implicit symbols after expansion.
pub const INTERPRETED_QUALIFIER: &str = "interpreted.";

/// The meaning of function name `f` after expansion: `None` for an uninterpreted symbol.
pub fn interpreted(f: &str) -> Option<Interpreted> {
    if let Some(short) = f.strip_prefix(LIBRARY_QUALIFIER) {
        return Some(match short {
            "abs" => Interpreted::Abs,
            "min" => Interpreted::Min,
            "max" => Interpreted::Max,
            _ => Interpreted::Unsupported,
        });
    }
    f.contains('.').then_some(Interpreted::Unsupported)
}

/// The case definition of a supported interpreted application `f(args)`: `(a, b, x, y)`
/// meaning `if a < b then x else y` (the `kyx.math` interpretations: `abs(t)` is
/// `t < 0 ? -t : t`, `min(s,t)` is `s < t ? s : t`, `max(s,t)` is `s < t ? t : s`). The one
/// definition that exact and interval evaluation, the SMT translation and the prover's case
/// split all use.
pub fn interpreted_case(f: &str, args: &[Term]) -> Option<(Term, Term, Term, Term)> {
    match (interpreted(f)?, args) {
        (Interpreted::Abs, [t]) => Some((
            t.clone(),
            Term::Number(crate::ast::Rational::from_integer(0.into())),
            Term::Neg(Box::new(t.clone())),
            t.clone(),
        )),
        (Interpreted::Min, [s, t]) => Some((s.clone(), t.clone(), s.clone(), t.clone())),
        (Interpreted::Max, [s, t]) => Some((s.clone(), t.clone(), t.clone(), s.clone())),
        _ => None,
    }
}

/// The short name of a qualified symbol, for messages (`kyx.math.exp` gives `exp`).
pub fn short_name(f: &str) -> &str {
    f.rsplit('.').next().unwrap_or(f)
}

// ------------------------------------------------------------------ occurrences (all kinds)

/// Every symbol occurring in a term.
pub fn term_symbols(t: &Term, out: &mut BTreeSet<Symbol>) {
    match t {
        Term::Var(x) => {
            out.insert(Symbol::Var(x.clone()));
        }
        Term::DiffSymbol(x) => {
            out.insert(Symbol::DiffSym(x.clone()));
        }
        Term::FuncApp(f, args) => {
            out.insert(Symbol::Func(f.clone(), args.len()));
        }
        _ => {}
    }
    t.for_each_child(|a| term_symbols(a, out));
}

/// Every symbol occurring anywhere in a formula: free or bound, in binders, programs and
/// annotations.
pub fn formula_symbols(f: &Formula, out: &mut BTreeSet<Symbol>) {
    // Iterative along right-nested connective chains, to spare the stack on long conjunctions.
    let mut cur = f;
    loop {
        match cur {
            Formula::True | Formula::False => return,
            Formula::Cmp(_, a, b) => {
                term_symbols(a, out);
                term_symbols(b, out);
                return;
            }
            Formula::Not(a) | Formula::Differential(a) => cur = a,
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Imply(a, b)
            | Formula::Equiv(a, b) => {
                formula_symbols(a, out);
                cur = b;
            }
            Formula::Forall(vs, a) | Formula::Exists(vs, a) => {
                out.extend(vs.iter().map(|v| Symbol::Var(v.clone())));
                cur = a;
            }
            Formula::Box(p, a) | Formula::Diamond(p, a) => {
                program_symbols(p, out);
                cur = a;
            }
            Formula::Pred(p, None) => {
                out.insert(Symbol::Predicational(p.clone()));
                return;
            }
            Formula::Pred(p, Some(args)) => {
                out.insert(Symbol::Pred(p.clone(), args.len()));
                args.iter().for_each(|a| term_symbols(a, out));
                return;
            }
            Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
                program_symbols(a, out);
                program_symbols(b, out);
                return;
            }
        }
    }
}

/// Every symbol occurring anywhere in a program (written variables and their differential
/// symbols included).
pub fn program_symbols(p: &Program, out: &mut BTreeSet<Symbol>) {
    match p {
        Program::Assign(x, e) => {
            out.insert(Symbol::Var(x.clone()));
            term_symbols(e, out);
        }
        Program::AssignAny(x) => {
            out.insert(Symbol::Var(x.clone()));
        }
        Program::Test(q) => formula_symbols(q, out),
        Program::Ode(ode) => {
            for (x, e) in &ode.equations {
                out.insert(Symbol::Var(x.clone()));
                out.insert(Symbol::DiffSym(x.clone()));
                term_symbols(e, out);
            }
            if let Some(q) = &ode.domain {
                formula_symbols(q, out);
            }
            annotation_symbols(&ode.annotations, out);
        }
        Program::Choice(a, b) | Program::Seq(a, b) => {
            program_symbols(a, out);
            program_symbols(b, out);
        }
        Program::Loop(a, anns) => {
            program_symbols(a, out);
            annotation_symbols(anns, out);
        }
        Program::If(q, a, b) => {
            formula_symbols(q, out);
            program_symbols(a, out);
            if let Some(b) = b {
                program_symbols(b, out);
            }
        }
        Program::Const(a) => {
            out.insert(Symbol::ProgramConst(a.clone()));
        }
    }
}

fn annotation_symbols(anns: &[Annotation], out: &mut BTreeSet<Symbol>) {
    for a in anns {
        let (Annotation::Invariant(fs) | Annotation::Variant(fs)) = a;
        fs.iter().for_each(|f| formula_symbols(f, out));
    }
}

/// The names of every symbol (of every kind) occurring in the formulas: a name not in this set
/// clashes with nothing in them.
pub fn names_in_formulas<'a>(fs: impl IntoIterator<Item = &'a Formula>) -> BTreeSet<String> {
    let mut syms = BTreeSet::new();
    for f in fs {
        formula_symbols(f, &mut syms);
    }
    syms.into_iter().map(|s| s.name().to_string()).collect()
}

/// The names of every symbol occurring in a formula (see [`names_in_formulas`]).
pub fn names_in_formula(f: &Formula) -> BTreeSet<String> {
    names_in_formulas([f])
}

/// The names of every symbol occurring in a program.
pub fn names_in_program(p: &Program) -> BTreeSet<String> {
    let mut syms = BTreeSet::new();
    program_symbols(p, &mut syms);
    syms.into_iter().map(|s| s.name().to_string()).collect()
}

/// The names of every symbol occurring in a term.
pub fn names_in_term(t: &Term) -> BTreeSet<String> {
    let mut syms = BTreeSet::new();
    term_symbols(t, &mut syms);
    syms.into_iter().map(|s| s.name().to_string()).collect()
}

/// The arithmetic symbols (variables and nullary functions) of a term, in order of first
/// occurrence, by [`Symbol::key`].
pub fn arith_keys_in_order(t: &Term, out: &mut Vec<String>) {
    if let Some(k) = arith_symbol(t).and_then(|s| s.key()) {
        if !out.contains(&k) {
            out.push(k);
        }
    }
    t.for_each_child(|a| arith_keys_in_order(a, out));
}

/// The keys a valuation must assign to evaluate the comparison atoms of a formula (quantified
/// variables included): [`Symbol::key`] of every variable and nullary function in them.
pub fn arith_keys(f: &Formula) -> BTreeSet<String> {
    let mut syms = BTreeSet::new();
    formula_symbols(f, &mut syms);
    syms.iter().filter_map(Symbol::key).collect()
}

// ------------------------------------------------------------------ fresh names

/// A name based on `base` that is not in `taken`: `stem_0`, `stem_1`, ... (KeYmaera X's indexed
/// names), where `stem` is `base` without an index suffix `_k` and without underscores, so that
/// the result is a valid KeYmaera X identifier (underscores may only appear as `x_`, `x_1`,
/// `x__1`): `x_at` gives `xat_0`. `taken` must hold the names of every symbol of every kind that
/// the new name must not clash with (see [`names_in_formula`]).
pub fn fresh_name(base: &str, taken: &BTreeSet<String>) -> String {
    first_free(&fresh_stem(base), 0, taken).1
}

/// The first `stem_i` with `i >= start` not in `taken`, and its index.
fn first_free(stem: &str, start: usize, taken: &BTreeSet<String>) -> (usize, String) {
    (start..)
        .map(|i| (i, format!("{stem}_{i}")))
        .find(|(_, n)| !taken.contains(n))
        .expect("infinitely many candidates")
}

/// The stem of the names [`fresh_name`] invents for `base`: a trailing `_k` and every
/// underscore removed (so the invented `stem_i` is a valid KeYmaera X identifier).
fn fresh_stem(base: &str) -> String {
    let stem = match base.rsplit_once('_') {
        Some((s, idx))
            if !s.is_empty() && !idx.is_empty() && idx.bytes().all(|b| b.is_ascii_digit()) =>
        {
            s
        }
        _ => base,
    };
    let stem: String = stem.chars().filter(|&c| c != '_').collect();
    if stem.is_empty() {
        "v".to_string()
    } else {
        stem
    }
}

/// A supply of names that clash with nothing taken so far; every name it hands out is taken
/// from then on.
#[derive(Default, Clone, Debug)]
pub struct FreshNames {
    taken: BTreeSet<String>,
    /// Per stem, the index below which every candidate is taken (taken names never become free
    /// again, so the search resumes there: handing out n names costs O(n log n), not O(n²)).
    next: std::collections::HashMap<String, usize>,
}

impl FreshNames {
    /// A supply avoiding `taken` (names of every kind, see [`names_in_formula`]).
    pub fn avoiding(taken: BTreeSet<String>) -> Self {
        FreshNames {
            taken,
            next: Default::default(),
        }
    }

    /// Marks a name as taken.
    pub fn reserve(&mut self, name: &str) {
        self.taken.insert(name.to_string());
    }

    /// Marks every name of the formula as taken.
    pub fn reserve_formula(&mut self, f: &Formula) {
        self.taken.extend(names_in_formula(f));
    }

    pub fn is_taken(&self, name: &str) -> bool {
        self.taken.contains(name)
    }

    /// A new name based on `base` (see [`fresh_name`]).
    pub fn name(&mut self, base: &str) -> String {
        let stem = fresh_stem(base);
        let start = self.next.get(&stem).copied().unwrap_or(0);
        let (i, n) = first_free(&stem, start, &self.taken);
        self.next.insert(stem, i + 1);
        self.taken.insert(n.clone());
        n
    }
}

// ------------------------------------------------------------------ static semantics

/// A set of state symbols (variables `x`, differential symbols `x'`), or "every state symbol"
/// (`top`: from predicationals and program constants).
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
    /// No state symbol is in both sets. Two sets of which one is top are disjoint only when the
    /// other is empty.
    pub fn is_disjoint(&self, o: &VarSet) -> bool {
        match (self.top, o.top) {
            (true, true) => false,
            (true, false) => o.names.is_empty(),
            (false, true) => self.names.is_empty(),
            (false, false) => self.names.is_disjoint(&o.names),
        }
    }
    /// Every member of `self` is in `o` (a top set is only a subset of a top set).
    pub fn is_subset(&self, o: &VarSet) -> bool {
        o.top || (!self.top && self.names.is_subset(&o.names))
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
                .map(|n| diff_name(n))
                .collect(),
            top: self.top,
        }
    }
}

/// The state symbols of a term (terms have no binders).
pub fn term_vars(t: &Term) -> VarSet {
    let mut s = VarSet::new();
    add_term(&mut s, t);
    s
}

fn add_term(s: &mut VarSet, t: &Term) {
    match t {
        Term::Var(x) => s.insert(x.clone()),
        Term::DiffSymbol(x) => s.insert(diff_name(x)),
        Term::Differential(e) => {
            let inner = term_vars(e);
            s.union_with(&inner.primed());
            s.union_with(&inner);
        }
        // Function symbols are rigid: only their arguments read the state.
        _ => t.for_each_child(|a| add_term(s, a)),
    }
}

/// Free variables of a formula (the state symbols its truth may depend on).
pub fn free_vars(f: &Formula) -> VarSet {
    let mut s = VarSet::new();
    add_free_vars(&mut s, f);
    s
}

/// Adds the free variables of `f` to `s`. Connectives go through an explicit stack into the one
/// set: long chains of either nesting (a conjunction of 10,000 facts is left-nested) cost neither
/// stack depth nor a copy of the set per level.
fn add_free_vars(s: &mut VarSet, f: &Formula) {
    let mut todo = vec![f];
    while let Some(f) = todo.pop() {
        match f {
            Formula::True | Formula::False => {}
            Formula::Cmp(_, a, b) => {
                add_term(s, a);
                add_term(s, b);
            }
            Formula::Not(g) => todo.push(g),
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Imply(a, b)
            | Formula::Equiv(a, b) => {
                todo.push(b);
                todo.push(a);
            }
            Formula::Forall(vs, g) | Formula::Exists(vs, g) => {
                s.union_with(&free_vars(g).minus(&VarSet::from_names(vs.iter().cloned())));
            }
            Formula::Box(p, g) | Formula::Diamond(p, g) => {
                s.union_with(&program_free_vars(p));
                s.union_with(&free_vars(g).minus(&must_bound_vars(p)));
            }
            // A predicational may depend on the whole state.
            Formula::Pred(_, None) => s.union_with(&VarSet::top()),
            // A predicate symbol is rigid: only its arguments read the state.
            Formula::Pred(_, Some(args)) => {
                for a in args {
                    add_term(s, a);
                }
            }
            Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
                s.union_with(&program_free_vars(a));
                s.union_with(&program_free_vars(b));
            }
            Formula::Differential(g) => {
                let inner = free_vars(g);
                s.union_with(&inner.primed());
                s.union_with(&inner);
            }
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

fn ode_bound(ode: &OdeSystem) -> VarSet {
    let mut s = VarSet::new();
    for (x, _) in &ode.equations {
        s.insert(x.clone());
        s.insert(diff_name(x));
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

/// The first variable an ODE writes twice (`{x'=1, x'=-1}`), if any. KeYmaera X rejects such
/// systems; the parser and the prover's kernel do too.
pub fn ode_duplicate(ode: &OdeSystem) -> Option<&str> {
    let mut seen = BTreeSet::new();
    ode.equations
        .iter()
        .map(|(x, _)| x.as_str())
        .find(|x| !seen.insert(*x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parser::{parse_formula, parse_program};

    #[test]
    fn kinds_are_distinct_symbols_with_distinct_keys() {
        let f = parse_formula("x() = x & f(x) > f & p() & P").unwrap();
        let mut s = BTreeSet::new();
        formula_symbols(&f, &mut s);
        assert!(s.contains(&Symbol::Var("x".into())));
        assert!(s.contains(&Symbol::Func("x".into(), 0)));
        assert!(s.contains(&Symbol::Func("f".into(), 1)));
        assert!(s.contains(&Symbol::Var("f".into())));
        assert!(s.contains(&Symbol::Pred("p".into(), 0)));
        assert!(s.contains(&Symbol::Predicational("P".into())));
        assert_eq!(Symbol::Var("x".into()).key().unwrap(), "x");
        assert_eq!(Symbol::Func("x".into(), 0).key().unwrap(), "x()");
        assert_eq!(
            arith_keys(&f),
            BTreeSet::from(["x".into(), "x()".into(), "f".into()])
        );
    }

    #[test]
    fn uninterpreted_state_syntax_reads_and_writes_everything() {
        let f = parse_formula("[a;]false").unwrap();
        assert!(free_vars(&f).top);
        let p = parse_program("{x := x + 1; a;}*").unwrap();
        assert!(bound_vars(&p).top && program_free_vars(&p).top);
        assert!(free_vars(&parse_formula("P").unwrap()).top);
        // Rigid symbols read only their arguments.
        assert!(free_vars(&parse_formula("p(y) & x() > 0").unwrap()) == VarSet::from_names(["y"]));
    }

    #[test]
    fn fresh_names_avoid_every_kind() {
        let f = parse_formula("x_0() > 0 & [x_1;]true & x_2(y) > 0 & x_3() & x_4' = 0").unwrap();
        let taken = names_in_formula(&f);
        assert_eq!(fresh_name("x", &taken), "x_5");
        assert_eq!(fresh_name("x_3", &taken), "x_5");
        let mut supply = FreshNames::avoiding(taken);
        assert_eq!(supply.name("p"), "p_0");
        assert_eq!(supply.name("p_0"), "p_1");
        // Invented names are valid KeYmaera X identifiers.
        assert_eq!(supply.name("x_at"), "xat_0");
        assert_eq!(supply.name("t_"), "t_0");
        for n in ["xat_0", "t_0", "x_5"] {
            crate::parser::parse_term(n).unwrap();
        }
    }

    #[test]
    fn disjointness_with_top() {
        let top = VarSet::top();
        assert!(top.is_disjoint(&VarSet::new()));
        assert!(!top.is_disjoint(&VarSet::from_names(["x"])));
        assert!(!top.is_disjoint(&top));
        assert!(!VarSet::from_names(["x"]).is_subset(&VarSet::from_names(["y"])));
        assert!(!top.is_subset(&VarSet::from_names(["y"])));
    }
}
