//! Recursive-descent parser for dL terms, formulas and hybrid programs, mirroring the ordered
//! alternatives of KeYmaera X's `DLParser` (a PEG): unambiguous formula atoms first, then
//! `term cmp term`, then program comparisons (`a <= b`, `a == b`), then the ambiguous atoms
//! (predicates and `( formula )`). Backtracking restores the token position; errors report the
//! furthest position any alternative reached, with everything expected there.
//!
//! Chains of binary operators are parsed iteratively, so thousands of conjuncts cost no stack;
//! real nesting (parentheses, unary operators, modalities) is limited to [`MAX_DEPTH`] levels
//! and reported as an error beyond that instead of overflowing the stack.
//!
//! Refinement disambiguation: a formula atom is read as a program comparison only when the atom
//! starts like a program (`{`, `?`, `if (`, `x :=` or a program constant `a;`) and the whole
//! program is followed by `<=` or `==`. So `a <= b` is always the real comparison, while
//! `a; <= b;` and `{x:=1;} <= {x:=*;}` are refinements. The left program ends at `<=` because
//! `<=` can never continue a program.

use crate::ast::{Annotation, CmpOp, Formula, OdeSystem, Program, Rational, Term};
use crate::diag::Diagnostic;
use crate::lexer::{tokenize, Tok, Token};
use num_bigint::BigInt;
use num_traits::{One, Zero};

/// Maximum nesting depth (a parenthesis level counts about two, `!`, `-` and modalities one).
/// 128 keeps every consumer of the tree (check, expansion, printer, derived `==`) within a
/// 2 MiB thread stack even in debug builds (tested), and is far beyond real models.
pub const MAX_DEPTH: usize = 128;

/// Maximum depth of a parsed tree. Chains (`a -> b -> ...`, `x := 1; x := 2; ...`,
/// `x + x + ...`) are read without recursion but build trees as deep as they are long, and the
/// passes over a tree (check, expansion, printing, the prover) recurse. Up to this depth they fit
/// the 1 GiB stack `dlguard` runs its commands on (measured in release builds: chains of 200,000
/// pass every command); deeper input is a located error, never a stack overflow. Library users
/// that process deep trees need a large stack too.
pub const MAX_TREE_DEPTH: usize = 100_000;

/// An error when `node` is deeper than [`MAX_TREE_DEPTH`].
pub(crate) fn check_tree_depth(node: crate::ast::Node) -> Result<(), String> {
    let d = crate::ast::tree_depth(node, MAX_TREE_DEPTH);
    if d > MAX_TREE_DEPTH {
        Err(format!(
            "this expression is nested more than {MAX_TREE_DEPTH} levels deep (long chains of `->`, `;`, `+` and the like count one level per link); split it into definitions"
        ))
    } else {
        Ok(())
    }
}

/// A parse failure. `Backtrack` lets an enclosing ordered choice try its next alternative; the
/// details live in the parser's furthest-failure record. `Fatal` aborts the whole parse.
#[derive(Debug)]
pub(crate) enum PErr {
    Backtrack,
    Fatal(Box<Diagnostic>),
}

pub(crate) type PResult<T> = Result<T, PErr>;

pub(crate) struct Parser<'a> {
    pub file: &'a str,
    pub src: &'a str,
    pub toks: Vec<Token>,
    pub pos: usize,
    depth: usize,
    furthest: usize,
    expected: Vec<&'static str>,
}

impl<'a> Parser<'a> {
    pub fn new(file: &'a str, src: &'a str) -> Result<Self, Diagnostic> {
        let toks = tokenize(file, src)?;
        Ok(Self::from_tokens(file, src, toks))
    }

    /// A parser over an already tokenized (possibly rewritten) token list ending in `Eof`.
    pub fn from_tokens(file: &'a str, src: &'a str, toks: Vec<Token>) -> Self {
        Parser {
            file,
            src,
            toks,
            pos: 0,
            depth: 0,
            furthest: 0,
            expected: Vec::new(),
        }
    }

    // ----- token helpers -------------------------------------------------------------------

    pub fn peek(&self) -> Tok {
        self.toks[self.pos].tok
    }

    pub fn peek_at(&self, k: usize) -> Tok {
        self.toks[(self.pos + k).min(self.toks.len() - 1)].tok
    }

    pub fn text(&self, idx: usize) -> &'a str {
        &self.src[self.toks[idx].span.clone()]
    }

    pub fn cur_text(&self) -> &'a str {
        self.text(self.pos)
    }

    pub fn bump(&mut self) -> usize {
        let i = self.pos;
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        i
    }

    pub fn eat(&mut self, t: Tok) -> bool {
        if self.peek() == t {
            self.bump();
            true
        } else {
            false
        }
    }

    /// Records that `what` was expected at the current position and backtracks.
    pub fn fail<T>(&mut self, what: &'static str) -> PResult<T> {
        if self.pos > self.furthest {
            self.furthest = self.pos;
            self.expected.clear();
        }
        if self.pos == self.furthest && !self.expected.contains(&what) {
            self.expected.push(what);
        }
        Err(PErr::Backtrack)
    }

    pub fn expect(&mut self, t: Tok) -> PResult<usize> {
        if self.peek() == t {
            Ok(self.bump())
        } else {
            self.fail(t.describe())
        }
    }

    pub fn ident(&mut self) -> PResult<String> {
        if self.peek() == Tok::Ident {
            let i = self.bump();
            Ok(self.text(i).to_string())
        } else {
            self.fail("an identifier")
        }
    }

    pub fn fatal<T>(&self, span: std::ops::Range<usize>, msg: impl Into<String>) -> PResult<T> {
        Err(PErr::Fatal(Box::new(Diagnostic::new(
            self.file, self.src, span, msg,
        ))))
    }

    fn enter(&mut self) -> PResult<()> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            let span = self.toks[self.pos].span.clone();
            return self.fatal(
                span,
                format!("nesting too deep: more than {MAX_DEPTH} levels of parentheses, operators or modalities"),
            );
        }
        Ok(())
    }

    fn leave(&mut self) {
        self.depth -= 1;
    }

    /// Runs `f`, restoring the position if it backtracks.
    fn attempt<T>(&mut self, f: impl FnOnce(&mut Self) -> PResult<T>) -> PResult<Option<T>> {
        let save = self.pos;
        let depth = self.depth;
        match f(self) {
            Ok(v) => Ok(Some(v)),
            Err(PErr::Backtrack) => {
                self.pos = save;
                self.depth = depth;
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    /// Converts the furthest failure into a diagnostic.
    pub fn error_at_furthest(&self) -> Diagnostic {
        let tok = &self.toks[self.furthest];
        let found = if tok.tok == Tok::Eof {
            "end of input".to_string()
        } else if tok.tok == Tok::Placeholder {
            Tok::Placeholder.describe().to_string()
        } else {
            format!("`{}`", &self.src[tok.span.clone()])
        };
        let mut exp: Vec<&str> = self.expected.clone();
        exp.truncate(8);
        let list = match exp.len() {
            0 => "something else".to_string(),
            1 => exp[0].to_string(),
            n => format!("{} or {}", exp[..n - 1].join(", "), exp[n - 1]),
        };
        Diagnostic::new(
            self.file,
            self.src,
            tok.span.clone(),
            format!("expected {list}, found {found}"),
        )
        .with_label(format!("expected {list}"))
    }

    pub fn to_diag(&self, e: PErr) -> Diagnostic {
        match e {
            PErr::Backtrack => self.error_at_furthest(),
            PErr::Fatal(d) => *d,
        }
    }

    /// Requires the end of input after a complete parse.
    pub fn finish(&mut self) -> PResult<()> {
        if self.peek() == Tok::Eof {
            Ok(())
        } else {
            self.fail("end of input")
        }
    }

    // ----- terms ---------------------------------------------------------------------------

    pub fn term(&mut self) -> PResult<Term> {
        self.enter()?;
        let mut lhs = self.signed(Self::summand)?;
        loop {
            match self.peek() {
                Tok::Plus => {
                    self.bump();
                    let r = self.signed(Self::summand)?;
                    lhs = Term::Add(Box::new(lhs), Box::new(r));
                }
                Tok::Minus => {
                    self.bump();
                    let r = self.signed(Self::summand)?;
                    lhs = Term::Sub(Box::new(lhs), Box::new(r));
                }
                _ => break,
            }
        }
        self.leave();
        Ok(lhs)
    }

    /// `"-" signed(p) | p`: unary minus binds like binary minus (`-x*y` is `-(x*y)`).
    fn signed(&mut self, p: fn(&mut Self) -> PResult<Term>) -> PResult<Term> {
        let mut negs = 0usize;
        while self.peek() == Tok::Minus {
            self.bump();
            negs += 1;
            if negs > MAX_DEPTH {
                let span = self.toks[self.pos].span.clone();
                return self.fatal(span, "too many consecutive minus signs");
            }
        }
        let mut t = p(self)?;
        for _ in 0..negs {
            t = Term::Neg(Box::new(t));
        }
        Ok(t)
    }

    fn summand(&mut self) -> PResult<Term> {
        let mut lhs = self.factor()?;
        loop {
            match self.peek() {
                Tok::Star => {
                    self.bump();
                    let r = self.signed(Self::factor)?;
                    lhs = Term::Mul(Box::new(lhs), Box::new(r));
                }
                Tok::Slash => {
                    self.bump();
                    let r = self.signed(Self::factor)?;
                    lhs = Term::Div(Box::new(lhs), Box::new(r));
                }
                _ => break,
            }
        }
        Ok(lhs)
    }

    /// `base ("^" signed(factor))?`: right-associative power.
    fn factor(&mut self) -> PResult<Term> {
        self.enter()?;
        let b = self.base()?;
        let r = if self.eat(Tok::Caret) {
            let e = self.signed(Self::factor)?;
            Term::Pow(Box::new(b), Box::new(e))
        } else {
            b
        };
        self.leave();
        Ok(r)
    }

    fn base(&mut self) -> PResult<Term> {
        match self.peek() {
            Tok::Number => {
                let i = self.bump();
                Ok(Term::Number(parse_decimal(self.text(i))))
            }
            Tok::LParen => {
                // `(-5)` is the negative literal; `-5` elsewhere is Neg(5).
                if self.peek_at(1) == Tok::Minus
                    && self.peek_at(2) == Tok::Number
                    && self.peek_at(3) == Tok::RParen
                {
                    self.bump();
                    self.bump();
                    let i = self.bump();
                    self.bump();
                    let n = -parse_decimal(self.text(i));
                    return Ok(self.postfix_prime(Term::Number(n)));
                }
                self.bump();
                let mut items = vec![self.term()?];
                while self.eat(Tok::Comma) {
                    items.push(self.term()?);
                }
                self.expect(Tok::RParen)?;
                let mut t = items.pop().expect("at least one term");
                while let Some(l) = items.pop() {
                    t = Term::Pair(Box::new(l), Box::new(t));
                }
                Ok(self.postfix_prime(t))
            }
            Tok::Ident => {
                let name = self.ident()?;
                if self.peek() == Tok::LParen {
                    let args = self.args()?;
                    Ok(self.postfix_prime(Term::FuncApp(name, args)))
                } else if self.eat(Tok::Prime) {
                    Ok(Term::DiffSymbol(name))
                } else {
                    Ok(Term::Var(name))
                }
            }
            Tok::Dot => {
                self.bump();
                Ok(Term::Dot(None))
            }
            Tok::DotIndex => {
                let i = self.bump();
                let digits = &self.text(i)[2..];
                match digits.parse::<u32>() {
                    Ok(n) => Ok(Term::Dot(Some(n))),
                    Err(_) => {
                        let span = self.toks[i].span.clone();
                        self.fatal(span, "dot term index too large")
                    }
                }
            }
            _ => self.fail("a term"),
        }
    }

    fn postfix_prime(&mut self, t: Term) -> Term {
        if self.eat(Tok::Prime) {
            Term::Differential(Box::new(t))
        } else {
            t
        }
    }

    /// `( term, ... )` or `()`.
    fn args(&mut self) -> PResult<Vec<Term>> {
        self.expect(Tok::LParen)?;
        let mut args = Vec::new();
        if self.eat(Tok::RParen) {
            return Ok(args);
        }
        args.push(self.term()?);
        while self.eat(Tok::Comma) {
            args.push(self.term()?);
        }
        self.expect(Tok::RParen)?;
        Ok(args)
    }

    // ----- formulas ------------------------------------------------------------------------

    /// `backimp ("<->" backimp)?`; `<->` is not associative.
    pub fn formula(&mut self) -> PResult<Formula> {
        self.enter()?;
        let l = self.backimp()?;
        let r = if self.peek() == Tok::Equiv {
            self.bump();
            let r = self.backimp()?;
            if self.peek() == Tok::Equiv {
                let span = self.toks[self.pos].span.clone();
                return self.fatal(
                    span,
                    "`<->` is not associative: add parentheses, e.g. `(A <-> B) <-> C`",
                );
            }
            Formula::Equiv(Box::new(l), Box::new(r))
        } else {
            l
        };
        self.leave();
        Ok(r)
    }

    /// `implic ("<-" implic)*`, left-associative; `A <- B` is `B -> A`.
    fn backimp(&mut self) -> PResult<Formula> {
        let mut l = self.implic()?;
        while self.eat(Tok::BackImply) {
            let r = self.implic()?;
            l = Formula::Imply(Box::new(r), Box::new(l));
        }
        Ok(l)
    }

    fn implic(&mut self) -> PResult<Formula> {
        let mut parts = vec![self.disj()?];
        while self.eat(Tok::Imply) {
            parts.push(self.disj()?);
        }
        Ok(fold_right(parts, |a, b| {
            Formula::Imply(Box::new(a), Box::new(b))
        }))
    }

    fn disj(&mut self) -> PResult<Formula> {
        let mut parts = vec![self.conj()?];
        while self.eat(Tok::Or) {
            parts.push(self.conj()?);
        }
        Ok(fold_right(parts, |a, b| {
            Formula::Or(Box::new(a), Box::new(b))
        }))
    }

    fn conj(&mut self) -> PResult<Formula> {
        let mut parts = vec![self.basef()?];
        while self.eat(Tok::And) {
            parts.push(self.basef()?);
        }
        Ok(fold_right(parts, |a, b| {
            Formula::And(Box::new(a), Box::new(b))
        }))
    }

    fn basef(&mut self) -> PResult<Formula> {
        self.enter()?;
        let f = self.basef_inner()?;
        self.leave();
        Ok(f)
    }

    fn basef_inner(&mut self) -> PResult<Formula> {
        match self.peek() {
            Tok::True => {
                self.bump();
                return Ok(Formula::True);
            }
            Tok::False => {
                self.bump();
                return Ok(Formula::False);
            }
            Tok::Forall | Tok::Exists => {
                let q = self.bump();
                let mut vars = vec![self.ident()?];
                while self.eat(Tok::Comma) {
                    vars.push(self.ident()?);
                }
                let body = Box::new(self.basef()?);
                return Ok(if self.toks[q].tok == Tok::Forall {
                    Formula::Forall(vars, body)
                } else {
                    Formula::Exists(vars, body)
                });
            }
            Tok::LBracket => {
                self.bump();
                let p = self.program()?;
                self.expect(Tok::RBracket)?;
                let f = self.basef()?;
                return Ok(Formula::Box(Box::new(p), Box::new(f)));
            }
            Tok::Lt => {
                self.bump();
                let p = self.program()?;
                self.expect(Tok::Gt)?;
                let f = self.basef()?;
                return Ok(Formula::Diamond(Box::new(p), Box::new(f)));
            }
            Tok::Not => {
                self.bump();
                let f = self.basef()?;
                return Ok(Formula::Not(Box::new(f)));
            }
            _ => {}
        }
        // `term cmp term` is tried before the ambiguous atoms.
        if let Some(f) = self.attempt(Self::comparison)? {
            return Ok(f);
        }
        if self.starts_program() {
            if let Some(f) = self.attempt(Self::program_comparison)? {
                return Ok(f);
            }
        }
        match self.peek() {
            Tok::Ident => {
                let name = self.ident()?;
                if self.peek() == Tok::LParen {
                    let args = self.args()?;
                    Ok(Formula::Pred(name, Some(args)))
                } else {
                    Ok(Formula::Pred(name, None))
                }
            }
            Tok::LParen => {
                self.bump();
                let f = self.formula()?;
                self.expect(Tok::RParen)?;
                if self.eat(Tok::Prime) {
                    Ok(Formula::Differential(Box::new(f)))
                } else {
                    Ok(f)
                }
            }
            _ => self.fail("a formula"),
        }
    }

    fn comparison(&mut self) -> PResult<Formula> {
        let l = self.term()?;
        let op = match self.peek() {
            Tok::Eq => CmpOp::Eq,
            Tok::Ne => CmpOp::Ne,
            Tok::Lt => CmpOp::Lt,
            Tok::Le => CmpOp::Le,
            Tok::Gt => CmpOp::Gt,
            Tok::Ge => CmpOp::Ge,
            _ => return self.fail("a comparison operator"),
        };
        self.bump();
        let r = self.term()?;
        Ok(Formula::Cmp(op, l, r))
    }

    fn starts_program(&self) -> bool {
        match self.peek() {
            Tok::LBrace | Tok::Question => true,
            Tok::Ident => {
                matches!(self.peek_at(1), Tok::Assign | Tok::Semi)
                    || (self.cur_text() == "if" && self.peek_at(1) == Tok::LParen)
            }
            _ => false,
        }
    }

    fn program_comparison(&mut self) -> PResult<Formula> {
        let l = self.program()?;
        match self.peek() {
            Tok::Le => {
                self.bump();
                let r = self.program()?;
                Ok(Formula::Refines(Box::new(l), Box::new(r)))
            }
            Tok::EqEq => {
                self.bump();
                let r = self.program()?;
                Ok(Formula::ProgEq(Box::new(l), Box::new(r)))
            }
            _ => self.fail("`<=` or `==` (program comparison)"),
        }
    }

    // ----- programs ------------------------------------------------------------------------

    /// `seq ("++" seq)*`, right-associative choice.
    pub fn program(&mut self) -> PResult<Program> {
        self.enter()?;
        let mut parts = vec![self.seq()?];
        while self.eat(Tok::Choice) {
            parts.push(self.seq()?);
        }
        self.leave();
        Ok(fold_right(parts, |a, b| {
            Program::Choice(Box::new(a), Box::new(b))
        }))
    }

    fn seq(&mut self) -> PResult<Program> {
        let mut parts = Vec::new();
        loop {
            if !self.starts_atomic() {
                if parts.is_empty() {
                    return self.fail("a program");
                }
                break;
            }
            parts.push(self.atomic()?);
            self.eat(Tok::Semi);
        }
        Ok(fold_right(parts, |a, b| {
            Program::Seq(Box::new(a), Box::new(b))
        }))
    }

    fn starts_atomic(&mut self) -> bool {
        match self.peek() {
            Tok::LBrace | Tok::Question => true,
            Tok::Ident => {
                if matches!(self.peek_at(1), Tok::Assign | Tok::Semi)
                    || (self.cur_text() == "if" && self.peek_at(1) == Tok::LParen)
                {
                    true
                } else {
                    // Record what a program continuation could have been, for error messages.
                    let _ = self.fail::<()>("`:=` or `;` after the identifier");
                    false
                }
            }
            _ => {
                let _ = self.fail::<()>("a program");
                false
            }
        }
    }

    fn atomic(&mut self) -> PResult<Program> {
        match self.peek() {
            Tok::Question => {
                self.bump();
                let f = self.formula()?;
                self.expect(Tok::Semi)?;
                Ok(Program::Test(f))
            }
            Tok::Ident if self.cur_text() == "if" && self.peek_at(1) == Tok::LParen => {
                self.bump();
                self.bump();
                let q = self.formula()?;
                self.expect(Tok::RParen)?;
                self.expect(Tok::LBrace)?;
                let a = self.program()?;
                self.expect(Tok::RBrace)?;
                let b = if self.peek() == Tok::Ident && self.cur_text() == "else" {
                    self.bump();
                    self.expect(Tok::LBrace)?;
                    let b = self.program()?;
                    self.expect(Tok::RBrace)?;
                    Some(Box::new(b))
                } else {
                    None
                };
                Ok(Program::If(q, Box::new(a), b))
            }
            Tok::Ident => {
                let name = self.ident()?;
                if self.eat(Tok::Assign) {
                    if self.eat(Tok::Star) {
                        self.expect(Tok::Semi)?;
                        Ok(Program::AssignAny(name))
                    } else {
                        let t = self.term()?;
                        self.expect(Tok::Semi)?;
                        Ok(Program::Assign(name, t))
                    }
                } else {
                    self.expect(Tok::Semi)?;
                    Ok(Program::Const(name))
                }
            }
            Tok::LBrace => {
                self.bump();
                let inner = if self.peek() == Tok::Ident
                    && self.peek_at(1) == Tok::Prime
                    && self.peek_at(2) == Tok::Eq
                {
                    let ode = self.ode_body()?;
                    self.expect(Tok::RBrace)?;
                    let annotations = self.annotations()?;
                    Program::Ode(OdeSystem {
                        equations: ode.0,
                        domain: ode.1,
                        annotations,
                    })
                } else {
                    let p = self.program()?;
                    self.expect(Tok::RBrace)?;
                    p
                };
                if self.eat(Tok::Star) {
                    let ann = self.annotations()?;
                    Ok(Program::Loop(Box::new(inner), ann))
                } else {
                    Ok(inner)
                }
            }
            _ => self.fail("a program"),
        }
    }

    /// An ODE `x'=e, ... & Q` whose braces belong to the caller (`HP a ::= { x'=e };`).
    pub(crate) fn bare_ode(&mut self) -> PResult<Program> {
        let (equations, domain) = self.ode_body()?;
        Ok(Program::Ode(OdeSystem {
            equations,
            domain,
            annotations: Vec::new(),
        }))
    }

    /// Does an ODE `x' = ...` start here?
    pub(crate) fn at_ode(&self) -> bool {
        self.peek() == Tok::Ident && self.peek_at(1) == Tok::Prime && self.peek_at(2) == Tok::Eq
    }

    #[allow(clippy::type_complexity)]
    fn ode_body(&mut self) -> PResult<(Vec<(String, Term)>, Option<Formula>)> {
        let mut eqs: Vec<(String, Term)> = Vec::new();
        loop {
            let at = self.toks[self.pos].span.clone();
            let x = self.ident()?;
            if eqs.iter().any(|(y, _)| *y == x) {
                // KeYmaera X rejects an ODE that writes a variable twice: `{x'=1, x'=-1}` has no
                // meaning (summing the right-hand sides would be wrong).
                return self.fatal(
                    at,
                    format!("`{x}'` appears twice in one ODE: each variable may have one equation"),
                );
            }
            self.expect(Tok::Prime)?;
            if matches!(self.peek(), Tok::Le | Tok::Lt | Tok::Ge | Tok::Gt | Tok::Ne) {
                let at = self.toks[self.pos].span.clone();
                return self.fatal(
                    at,
                    format!(
                        "differential inequality `{x}' {}` in an ODE: dlguard, like KeYmaera \
                         X's parser, reads only equations `x'=e` in ODEs",
                        self.cur_text()
                    ),
                );
            }
            self.expect(Tok::Eq)?;
            let e = self.term()?;
            eqs.push((x, e));
            if !self.eat(Tok::Comma) {
                break;
            }
        }
        let dom = if self.eat(Tok::And) {
            Some(self.formula()?)
        } else {
            None
        };
        Ok((eqs, dom))
    }

    fn annotations(&mut self) -> PResult<Vec<Annotation>> {
        let mut out = Vec::new();
        loop {
            let inv = match self.peek() {
                Tok::AtInvariant => true,
                Tok::AtVariant => false,
                _ => break,
            };
            self.bump();
            self.expect(Tok::LParen)?;
            let mut fs = vec![self.formula()?];
            while self.eat(Tok::Comma) {
                fs.push(self.formula()?);
            }
            self.expect(Tok::RParen)?;
            out.push(if inv {
                Annotation::Invariant(fs)
            } else {
                Annotation::Variant(fs)
            });
        }
        Ok(out)
    }
}

fn fold_right<T>(mut parts: Vec<T>, f: impl Fn(T, T) -> T) -> T {
    let mut acc = parts.pop().expect("non-empty chain");
    while let Some(l) = parts.pop() {
        acc = f(l, acc);
    }
    acc
}

/// Exact value of a decimal literal `digits(.digits)?` (already validated by the lexer).
pub fn parse_decimal(s: &str) -> Rational {
    let (int, frac) = match s.split_once('.') {
        Some((i, f)) => (i, f),
        None => (s, ""),
    };
    // Fast path: up to 18 digits fit a u64; reduce there and build the BigInts once.
    if int.len() + frac.len() <= 18 {
        let mut n: u64 = 0;
        for b in int.bytes().chain(frac.bytes()) {
            n = n * 10 + u64::from(b - b'0');
        }
        let d = 10u64.pow(frac.len() as u32);
        let g = num_integer::gcd(n, d);
        return Rational::new_raw(BigInt::from(n / g), BigInt::from(d / g));
    }
    let digits = format!("{int}{frac}");
    let num = BigInt::parse_bytes(digits.as_bytes(), 10).unwrap_or_else(BigInt::zero);
    let mut den = BigInt::one();
    for _ in 0..frac.len() {
        den *= 10;
    }
    Rational::new(num, den)
}

/// Stack for parser threads. Recursive descent needs several frames per nesting level, and
/// debug builds have large frames; [`MAX_DEPTH`] keeps the use well below this.
const PARSER_STACK: usize = 64 << 20;

/// Runs `f` on a thread with a large stack (falling back to the current thread if none can be
/// spawned), so that nesting up to [`MAX_DEPTH`] never overflows the caller's stack.
pub(crate) fn on_big_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    let cell = std::sync::Mutex::new(Some(f));
    let take = || cell.lock().ok().and_then(|mut g| g.take());
    let spawned = std::thread::scope(|scope| {
        let handle = std::thread::Builder::new()
            .name("dl-parser".into())
            .stack_size(PARSER_STACK)
            .spawn_scoped(scope, || take().map(|f| f()));
        match handle {
            Ok(h) => match h.join() {
                Ok(v) => v,
                Err(panic) => std::panic::resume_unwind(panic),
            },
            Err(_) => None,
        }
    });
    match spawned {
        Some(v) => v,
        None => (take().expect("closure runs exactly once"))(),
    }
}

fn parse_whole<T: Send>(
    file: &str,
    src: &str,
    f: impl FnOnce(&mut Parser) -> PResult<T> + Send,
) -> Result<T, Diagnostic> {
    on_big_stack(move || {
        let mut p = Parser::new(file, src)?;
        let r = f(&mut p).and_then(|v| p.finish().map(|_| v));
        r.map_err(|e| p.to_diag(e))
    })
}

/// [`parse_whole`] for a tree, with the depth limit.
fn parse_tree<T: Send>(
    file: &str,
    src: &str,
    f: impl FnOnce(&mut Parser) -> PResult<T> + Send,
    node: impl FnOnce(&T) -> crate::ast::Node<'_>,
) -> Result<T, Diagnostic> {
    let v = parse_whole(file, src, f)?;
    check_tree_depth(node(&v)).map_err(|m| Diagnostic::new(file, src, 0..src.len().min(1), m))?;
    Ok(v)
}

/// Parses a formula; a whole `Problem ... End.` block is accepted too.
pub fn parse_formula(src: &str) -> Result<Formula, Diagnostic> {
    parse_formula_in("<input>", src)
}

/// [`parse_formula`] with a file name for diagnostics.
pub fn parse_formula_in(file: &str, src: &str) -> Result<Formula, Diagnostic> {
    parse_tree(
        file,
        src,
        |p| {
            if p.peek() == Tok::Problem {
                p.bump();
                let f = p.formula()?;
                p.expect(Tok::End)?;
                p.expect(Tok::Dot)?;
                Ok(f)
            } else {
                p.formula()
            }
        },
        |f| crate::ast::Node::Formula(f),
    )
}

pub fn parse_term(src: &str) -> Result<Term, Diagnostic> {
    parse_tree("<input>", src, |p| p.term(), |t| crate::ast::Node::Term(t))
}

pub fn parse_program(src: &str) -> Result<Program, Diagnostic> {
    parse_tree(
        "<input>",
        src,
        |p| p.program(),
        |q| crate::ast::Node::Program(q),
    )
}
