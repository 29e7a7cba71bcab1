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
    /// An exact number; JSON writes it as its exact text (`"0.5"`, `"1/3"`).
    Number(#[serde(with = "crate::decimal::serde_exact")] Rational),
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
    /// Does `c op 0` hold for the number `c`?
    pub fn holds_against_zero(self, c: &Rational) -> bool {
        use num_traits::{Signed, Zero};
        match self {
            CmpOp::Eq => c.is_zero(),
            CmpOp::Ne => !c.is_zero(),
            CmpOp::Lt => c.is_negative(),
            CmpOp::Le => !c.is_positive(),
            CmpOp::Gt => c.is_positive(),
            CmpOp::Ge => !c.is_negative(),
        }
    }

    /// The comparison with its sides swapped (`a op b` iff `b op' a`), which is also the
    /// comparison that holds of `-a ~ -b` when `a op b` holds.
    pub fn flipped(self) -> CmpOp {
        match self {
            CmpOp::Lt => CmpOp::Gt,
            CmpOp::Le => CmpOp::Ge,
            CmpOp::Gt => CmpOp::Lt,
            CmpOp::Ge => CmpOp::Le,
            o => o,
        }
    }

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

impl Formula {
    /// Does a quantifier occur in the formula's propositional structure (outside modalities:
    /// the first-order question the arithmetic back ends ask)?
    pub fn has_quantifier(&self) -> bool {
        match self {
            Formula::Forall(..) | Formula::Exists(..) => true,
            Formula::Not(a) => a.has_quantifier(),
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Imply(a, b)
            | Formula::Equiv(a, b) => a.has_quantifier() || b.has_quantifier(),
            _ => false,
        }
    }
}

impl Term {
    /// Calls `f` on each direct subterm (function arguments, operands).
    pub fn for_each_child<'a>(&'a self, mut f: impl FnMut(&'a Term)) {
        match self {
            Term::Number(_) | Term::Var(_) | Term::DiffSymbol(_) | Term::Dot(_) => {}
            Term::FuncApp(_, args) => args.iter().for_each(f),
            Term::Neg(a) | Term::Differential(a) => f(a),
            Term::Add(a, b)
            | Term::Sub(a, b)
            | Term::Mul(a, b)
            | Term::Div(a, b)
            | Term::Pow(a, b)
            | Term::Pair(a, b) => {
                f(a);
                f(b);
            }
        }
    }

    /// The term rewritten top-down: where `f` gives a replacement for a subterm, that
    /// replacement is taken as it is (not rewritten further); elsewhere the subterms are.
    pub fn rewrite(&self, f: &mut dyn FnMut(&Term) -> Option<Term>) -> Term {
        if let Some(r) = f(self) {
            return r;
        }
        let mut b = |x: &Term| Box::new(x.rewrite(f));
        match self {
            Term::Number(_) | Term::Var(_) | Term::DiffSymbol(_) | Term::Dot(_) => self.clone(),
            Term::FuncApp(g, args) => {
                Term::FuncApp(g.clone(), args.iter().map(|a| a.rewrite(f)).collect())
            }
            Term::Neg(a) => Term::Neg(b(a)),
            Term::Differential(a) => Term::Differential(b(a)),
            Term::Add(x, y) => Term::Add(b(x), b(y)),
            Term::Sub(x, y) => Term::Sub(b(x), b(y)),
            Term::Mul(x, y) => Term::Mul(b(x), b(y)),
            Term::Div(x, y) => Term::Div(b(x), b(y)),
            Term::Pow(x, y) => Term::Pow(b(x), b(y)),
            Term::Pair(x, y) => Term::Pair(b(x), b(y)),
        }
    }

    pub fn int(n: i64) -> Term {
        Term::Number(Rational::from_integer(BigInt::from(n)))
    }
    pub fn var(name: &str) -> Term {
        Term::Var(name.to_string())
    }
}

/// A node of any of the three syntactic categories, for walks over whole trees.
#[derive(Clone, Copy)]
pub enum Node<'a> {
    Term(&'a Term),
    Formula(&'a Formula),
    Program(&'a Program),
}

/// The depth of a tree (nodes on the longest root-to-leaf path), computed with an explicit stack
/// so that it works on trees too deep for recursion; counting stops once `limit` is exceeded.
pub fn tree_depth<'a>(root: Node<'a>, limit: usize) -> usize {
    let mut deepest = 0;
    let mut stack: Vec<(Node<'a>, usize)> = vec![(root, 1usize)];
    while let Some((node, d)) = stack.pop() {
        deepest = deepest.max(d);
        if deepest > limit {
            return deepest;
        }
        let mut push = |n: Node<'a>| stack.push((n, d + 1));
        match node {
            Node::Term(t) => t.for_each_child(|c| push(Node::Term(c))),
            Node::Formula(f) => match f {
                Formula::True | Formula::False => {}
                Formula::Cmp(_, a, b) => {
                    push(Node::Term(a));
                    push(Node::Term(b));
                }
                Formula::Not(a) | Formula::Differential(a) => push(Node::Formula(a)),
                Formula::And(a, b)
                | Formula::Or(a, b)
                | Formula::Imply(a, b)
                | Formula::Equiv(a, b) => {
                    push(Node::Formula(a));
                    push(Node::Formula(b));
                }
                Formula::Forall(_, a) | Formula::Exists(_, a) => push(Node::Formula(a)),
                Formula::Box(p, a) | Formula::Diamond(p, a) => {
                    push(Node::Program(p));
                    push(Node::Formula(a));
                }
                Formula::Pred(_, args) => args.iter().flatten().for_each(|t| push(Node::Term(t))),
                Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
                    push(Node::Program(a));
                    push(Node::Program(b));
                }
            },
            Node::Program(p) => {
                let anns: &[Annotation] = match p {
                    Program::Assign(_, e) => {
                        push(Node::Term(e));
                        &[]
                    }
                    Program::AssignAny(_) | Program::Const(_) => &[],
                    Program::Test(q) => {
                        push(Node::Formula(q));
                        &[]
                    }
                    Program::Ode(ode) => {
                        ode.equations.iter().for_each(|(_, e)| push(Node::Term(e)));
                        if let Some(q) = &ode.domain {
                            push(Node::Formula(q));
                        }
                        &ode.annotations
                    }
                    Program::Choice(a, b) | Program::Seq(a, b) => {
                        push(Node::Program(a));
                        push(Node::Program(b));
                        &[]
                    }
                    Program::Loop(a, anns) => {
                        push(Node::Program(a));
                        anns
                    }
                    Program::If(q, a, b) => {
                        push(Node::Formula(q));
                        push(Node::Program(a));
                        if let Some(b) = b {
                            push(Node::Program(b));
                        }
                        &[]
                    }
                };
                for a in anns {
                    let (Annotation::Invariant(fs) | Annotation::Variant(fs)) = a;
                    fs.iter().for_each(|f| push(Node::Formula(f)));
                }
            }
        }
    }
    deepest
}
