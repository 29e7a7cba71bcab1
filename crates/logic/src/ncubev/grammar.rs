//! Recursive-descent parser for NCubeV formulas and terms (ncubev.md §3.2).
//!
//! Precedence, lowest first: `->`, `|`, `&` (all right-nested), prefix `!`, comparison atoms and
//! `isMax(...)`. Terms: `+ -` and `* /` left-associative, unary `-`, `^` right-associative
//! (so `-x^2` is `-(x^2)` and `x^(1/2)` keeps its fractional exponent as a term).
//! A `(` in formula position may open a parenthesised term (`(a + b) <= c`) or a formula;
//! the atom reading is tried first and the parser backtracks if it fails.

use super::lex::{Tok, Token};
use crate::ast::{CmpOp, Formula, Term};
use crate::diag::Diagnostic;
use std::ops::Range;

/// A name and where it occurs.
pub type Occurrence = (String, Range<usize>);

pub struct Parser<'a> {
    pub file: &'a str,
    pub src: &'a str,
    pub toks: Vec<Token>,
    pub pos: usize,
    /// Identifier occurrences in the order read (for locating later check errors).
    pub occurrences: Vec<Occurrence>,
    /// The source span of each comparison atom, in the order the atoms appear in the tree
    /// (an expanded `isMax` contributes its span once per generated atom).
    pub atom_spans: Vec<Range<usize>>,
    depth: usize,
}

/// Nesting deeper than this is rejected instead of overflowing the stack.
const MAX_DEPTH: usize = 100;

/// The most operands of one `&`/`|` chain (the artifact's specifications have about 60).
const MAX_CHAIN: usize = 1000;

/// The most operands of one sum or product (the artifact's have at most 5). Sums nest to the
/// left, and the polynomial passes recurse over them with large frames.
const MAX_TERM_CHAIN: usize = 200;

type PResult<T> = Result<T, Diagnostic>;

fn cmp_op(t: &Tok) -> Option<CmpOp> {
    Some(match t {
        Tok::Lt => CmpOp::Lt,
        Tok::Le => CmpOp::Le,
        Tok::Gt => CmpOp::Gt,
        Tok::Ge => CmpOp::Ge,
        Tok::Eq => CmpOp::Eq,
        Tok::Ne => CmpOp::Ne,
        _ => return None,
    })
}

/// Nests `[a, b, c]` as `op(a, op(b, c))` without recursion.
fn fold_right(mut parts: Vec<Formula>, op: fn(Box<Formula>, Box<Formula>) -> Formula) -> Formula {
    let mut acc = parts.pop().unwrap_or(Formula::True);
    while let Some(p) = parts.pop() {
        acc = op(Box::new(p), Box::new(acc));
    }
    acc
}

impl<'a> Parser<'a> {
    pub fn new(file: &'a str, src: &'a str, toks: Vec<Token>) -> Self {
        Parser {
            file,
            src,
            toks,
            pos: 0,
            occurrences: Vec::new(),
            atom_spans: Vec::new(),
            depth: 0,
        }
    }

    pub fn peek(&self) -> &Tok {
        &self.toks[self.pos.min(self.toks.len() - 1)].tok
    }

    pub fn span(&self) -> Range<usize> {
        self.toks[self.pos.min(self.toks.len() - 1)].span.clone()
    }

    pub fn bump(&mut self) -> Token {
        let t = self.toks[self.pos.min(self.toks.len() - 1)].clone();
        if self.pos < self.toks.len() - 1 {
            self.pos += 1;
        }
        t
    }

    pub fn error(&self, span: Range<usize>, msg: impl Into<String>) -> Diagnostic {
        Diagnostic::new(self.file, self.src, span, msg)
    }

    /// An error at the current token: "expected X, found Y".
    pub fn expected(&self, what: &str) -> Diagnostic {
        self.error(
            self.span(),
            format!("expected {what}, found {}", self.peek().describe()),
        )
        .with_label(format!("expected {what}"))
    }

    pub fn expect(&mut self, t: Tok, what: &str) -> PResult<Token> {
        if *self.peek() == t {
            Ok(self.bump())
        } else {
            Err(self.expected(what))
        }
    }

    pub fn expect_eof(&self) -> PResult<()> {
        if *self.peek() == Tok::Eof {
            Ok(())
        } else {
            Err(self.expected("an operator or the end of the input"))
        }
    }

    fn enter(&mut self) -> PResult<()> {
        if self.depth >= MAX_DEPTH {
            return Err(self.error(
                self.span(),
                format!("nesting deeper than {MAX_DEPTH} levels"),
            ));
        }
        self.depth += 1;
        Ok(())
    }

    /// Right-nested chains become deep trees, and every later pass (and `Drop`) recurses over
    /// them: refuse chains longer than [`MAX_CHAIN`] instead of risking a stack overflow.
    fn chain_limit(&self, len: usize) -> PResult<()> {
        self.operand_limit(len, MAX_CHAIN, "operands in one `&`/`|` chain")
    }

    fn operand_limit(&self, len: usize, max: usize, what: &str) -> PResult<()> {
        if len >= max {
            return Err(self.error(self.span(), format!("more than {max} {what}")));
        }
        Ok(())
    }

    pub fn formula(&mut self) -> PResult<Formula> {
        self.enter()?;
        let f = self.implication();
        self.depth -= 1;
        f
    }

    fn implication(&mut self) -> PResult<Formula> {
        let lhs = self.disjunction()?;
        if *self.peek() == Tok::Imply {
            self.bump();
            let rhs = self.formula()?;
            return Ok(Formula::Imply(Box::new(lhs), Box::new(rhs)));
        }
        Ok(lhs)
    }

    /// `a | b | c` is right-nested, `a | (b | c)`, as in KeYmaera X (associativity does not change
    /// the meaning; matching KeYmaera X keeps the trees of both parsers identical).
    fn disjunction(&mut self) -> PResult<Formula> {
        let mut parts = vec![self.conjunction()?];
        while *self.peek() == Tok::Or {
            self.chain_limit(parts.len())?;
            self.bump();
            parts.push(self.conjunction()?);
        }
        Ok(fold_right(parts, Formula::Or))
    }

    /// `a & b & c` is right-nested, like `|`.
    fn conjunction(&mut self) -> PResult<Formula> {
        let mut parts = vec![self.negation()?];
        while *self.peek() == Tok::And {
            self.chain_limit(parts.len())?;
            self.bump();
            parts.push(self.negation()?);
        }
        Ok(fold_right(parts, Formula::And))
    }

    fn negation(&mut self) -> PResult<Formula> {
        if *self.peek() == Tok::Not {
            self.bump();
            self.enter()?;
            let f = self.negation();
            self.depth -= 1;
            return Ok(Formula::Not(Box::new(f?)));
        }
        self.primary_formula()
    }

    fn primary_formula(&mut self) -> PResult<Formula> {
        if let Tok::Ident(name) = self.peek() {
            if name == "isMax" {
                return self.is_max();
            }
        }
        if *self.peek() == Tok::LParen {
            // Try `term cmp term` first (`(a + b) <= c`), then `( formula )`.
            let save = (self.pos, self.occurrences.len(), self.atom_spans.len());
            let atom_err = match self.atom() {
                Ok(f) => return Ok(f),
                Err(e) => e,
            };
            self.pos = save.0;
            self.occurrences.truncate(save.1);
            self.atom_spans.truncate(save.2);
            self.bump();
            let inner = self.formula().and_then(|f| {
                self.expect(Tok::RParen, "`)`")?;
                Ok(f)
            });
            return match inner {
                Ok(f) => Ok(f),
                // Report whichever reading got further into the input.
                Err(e) if e.span.start >= atom_err.span.start => Err(e),
                Err(_) => Err(atom_err),
            };
        }
        self.atom()
    }

    fn atom(&mut self) -> PResult<Formula> {
        let start = self.span().start;
        let lhs = self.term()?;
        let Some(op) = cmp_op(self.peek()) else {
            return Err(self.expected("a comparison (`<`, `<=`, `>`, `>=`, `=`, `!=`)"));
        };
        self.bump();
        let rhs = self.term()?;
        if cmp_op(self.peek()).is_some() {
            return Err(self.error(
                self.span(),
                "chained comparisons are not supported; write `a <= b & b <= c`",
            ));
        }
        let end = self.toks[self.pos.saturating_sub(1)].span.end;
        self.atom_spans.push(start..end.max(start));
        Ok(Formula::Cmp(op, lhs, rhs))
    }

    /// `isMax(a, b1, ..., bn)`: `a` is the (unique) maximum of the `bi`. The first argument must
    /// be one of the options; the predicate is expanded to `bk > bj` for all `j != k`, where
    /// `bk` is the option equal to `a` (NCubeV also assumes a unique maximum).
    fn is_max(&mut self) -> PResult<Formula> {
        let start = self.bump().span.start;
        self.expect(Tok::LParen, "`(` after `isMax`")?;
        let mut args = vec![self.term()?];
        while *self.peek() == Tok::Comma {
            self.bump();
            args.push(self.term()?);
        }
        let close = self.expect(Tok::RParen, "`,` or `)`")?;
        let span = start..close.span.end;
        if args.len() < 2 {
            return Err(self.error(span, "`isMax` needs the maximum and at least one option"));
        }
        let chosen = &args[0];
        let options = &args[1..];
        let Some(k) = options.iter().position(|o| o == chosen) else {
            return Err(self.error(
                span,
                "the first argument of `isMax` must be one of the options that follow it",
            ));
        };
        let mut f: Option<Formula> = None;
        for (j, o) in options.iter().enumerate() {
            if j == k {
                continue;
            }
            let a = Formula::Cmp(CmpOp::Gt, options[k].clone(), o.clone());
            self.atom_spans.push(span.clone());
            f = Some(match f {
                None => a,
                Some(g) => Formula::And(Box::new(g), Box::new(a)),
            });
        }
        Ok(f.unwrap_or(Formula::True))
    }

    pub fn term(&mut self) -> PResult<Term> {
        self.enter()?;
        let t = self.sum();
        self.depth -= 1;
        t
    }

    fn sum(&mut self) -> PResult<Term> {
        let mut t = self.product()?;
        for operands in 1.. {
            let op = self.peek().clone();
            if !matches!(op, Tok::Plus | Tok::Minus) {
                break;
            }
            self.operand_limit(operands, MAX_TERM_CHAIN, "terms in one sum")?;
            self.bump();
            let rhs = Box::new(self.product()?);
            t = if op == Tok::Plus {
                Term::Add(Box::new(t), rhs)
            } else {
                Term::Sub(Box::new(t), rhs)
            };
        }
        Ok(t)
    }

    fn product(&mut self) -> PResult<Term> {
        let mut t = self.unary()?;
        for operands in 1.. {
            let op = self.peek().clone();
            if !matches!(op, Tok::Star | Tok::Slash) {
                break;
            }
            self.operand_limit(operands, MAX_TERM_CHAIN, "factors in one product")?;
            self.bump();
            let rhs = Box::new(self.unary()?);
            t = if op == Tok::Star {
                Term::Mul(Box::new(t), rhs)
            } else {
                Term::Div(Box::new(t), rhs)
            };
        }
        Ok(t)
    }

    fn unary(&mut self) -> PResult<Term> {
        match self.peek() {
            Tok::Minus => {
                self.bump();
                self.enter()?;
                let t = self.unary();
                self.depth -= 1;
                Ok(Term::Neg(Box::new(t?)))
            }
            Tok::Plus => {
                self.bump();
                self.enter()?;
                let t = self.unary();
                self.depth -= 1;
                t
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> PResult<Term> {
        let base = self.primary_term()?;
        if *self.peek() == Tok::Caret {
            self.bump();
            // The exponent is a factor, possibly negated: `x^2`, `x^(1/2)`, `x^-1`, `x^y^z`.
            let exponent = self.unary()?;
            return Ok(Term::Pow(Box::new(base), Box::new(exponent)));
        }
        Ok(base)
    }

    fn primary_term(&mut self) -> PResult<Term> {
        match self.peek().clone() {
            Tok::Num(r) => {
                self.bump();
                Ok(Term::Number(r))
            }
            Tok::Ident(name) => {
                let tok = self.bump();
                if *self.peek() == Tok::LParen {
                    return Err(self.error(
                        tok.span.start..self.span().end,
                        format!(
                            "unknown function `{name}` (only `isMax` is supported, as a formula)"
                        ),
                    ));
                }
                self.occurrences.push((name.clone(), tok.span));
                Ok(Term::Var(name))
            }
            Tok::LParen => {
                self.bump();
                let t = self.term()?;
                self.expect(Tok::RParen, "`)`")?;
                Ok(t)
            }
            _ => Err(self.expected("a term")),
        }
    }
}
