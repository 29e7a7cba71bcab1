//! Abstract syntax of dL terms, formulas and hybrid programs.
//!
//! Numbers are exact rationals: a decimal literal such as `0.1` is stored as `1/10`,
//! never rounded through `f64`. The tree keeps the distinctions the concrete syntax makes
//! (`A` vs `A()`, `-5` as `Neg(5)` vs the literal `(-5)`), so that printing and parsing again
//! gives back the same tree.

use num_bigint::BigInt;
use serde::{Deserialize, Serialize};

/// Exact rational numbers.
pub type Rational = num_rational::BigRational;

/// A real-valued term.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Term {
    /// An exact number literal. Negative values only arise from `(-5)` literals or from
    /// transformations; the parser reads `-5` as `Neg(Number(5))`, as KeYmaera X does.
    Number(Rational),
    /// A name without parentheses: a program variable, or a constant symbol declared `Real A;`.
    Var(String),
    /// The differential symbol `x'`.
    DiffSymbol(String),
    /// A function application `f(e1, ..., en)`; `A()` is `FuncApp("A", [])`.
    FuncApp(String, Vec<Term>),
    /// The dot term `.` (`None`) or `._n` (`Some(n)`), used in definitions.
    Dot(Option<u32>),
    Neg(Box<Term>),
    Add(Box<Term>, Box<Term>),
    Sub(Box<Term>, Box<Term>),
    Mul(Box<Term>, Box<Term>),
    Div(Box<Term>, Box<Term>),
    Pow(Box<Term>, Box<Term>),
    /// The differential `(e)'`.
    Differential(Box<Term>),
    /// A pair `(e1, e2)`, used for argument tuples.
    Pair(Box<Term>, Box<Term>),
}

/// Comparison operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CmpOp {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl CmpOp {
    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Eq => "=",
            CmpOp::Ne => "!=",
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
        }
    }
}

/// A dL formula (including differential refinement logic's program comparisons).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Formula {
    True,
    False,
    Cmp(CmpOp, Term, Term),
    Not(Box<Formula>),
    And(Box<Formula>, Box<Formula>),
    Or(Box<Formula>, Box<Formula>),
    /// `A -> B`. The concrete `B <- A` is parsed into `Imply(A, B)`.
    Imply(Box<Formula>, Box<Formula>),
    Equiv(Box<Formula>, Box<Formula>),
    /// `\forall x,y P` keeps its variable list as written.
    Forall(Vec<String>, Box<Formula>),
    Exists(Vec<String>, Box<Formula>),
    /// `[a]P`
    Box(Box<Program>, Box<Formula>),
    /// `<a>P`
    Diamond(Box<Program>, Box<Formula>),
    /// A predicate application `p(e1,..)`; `args == None` for the bare name `p`.
    Pred(String, Option<Vec<Term>>),
    /// Refinement `a <= b`: every run of `a` is a run of `b`.
    Refines(Box<Program>, Box<Program>),
    /// Program equivalence `a == b`.
    ProgEq(Box<Program>, Box<Program>),
    /// The differential formula `(F)'`.
    Differential(Box<Formula>),
}

/// A loop or ODE annotation.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Annotation {
    Invariant(Vec<Formula>),
    Variant(Vec<Formula>),
}

/// An ODE system `{x'=e, y'=f & Q}`.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct OdeSystem {
    /// `(x, e)` for each `x'=e`, in source order.
    pub equations: Vec<(String, Term)>,
    /// The evolution domain; `None` when the source has no `&` part (domain `true`).
    pub domain: Option<Formula>,
    pub annotations: Vec<Annotation>,
}

/// A hybrid program.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Program {
    /// `x := e;`
    Assign(String, Term),
    /// `x := *;`
    AssignAny(String),
    /// `?Q;`
    Test(Formula),
    Ode(OdeSystem),
    /// `a ++ b`
    Choice(Box<Program>, Box<Program>),
    /// `a; b` (juxtaposition)
    Seq(Box<Program>, Box<Program>),
    /// `{a}*` with its `@invariant(...)` annotations kept on the loop.
    Loop(Box<Program>, Vec<Annotation>),
    /// `if (Q) {a} else {b}`; `else` is optional.
    If(Formula, Box<Program>, Option<Box<Program>>),
    /// A program constant `a;` (e.g. defined by `HP a ::= {...};`).
    Const(String),
}

impl Term {
    pub fn int(n: i64) -> Term {
        Term::Number(Rational::from_integer(BigInt::from(n)))
    }
    pub fn var(name: &str) -> Term {
        Term::Var(name.to_string())
    }
}
