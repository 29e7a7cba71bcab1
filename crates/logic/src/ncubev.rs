//! The NCubeV specification format (the paper's artifact; ncubev.md §3.2–3.4): a formula file,
//! a `fixed` file of `"name" => value | "expression"` pairs, and a `mapping` file of
//! `"var" => (Input|Output, i)` pairs (1-based). All three parse into the shared AST.
//!
//! `isMax(a, b1, ..., bn)` is expanded while parsing into `bk > bj` for all `j != k`, where `bk` is
//! the option equal to `a` (NCubeV assumes a unique maximum), so a [`Spec`] formula is
//! plain real arithmetic.

mod grammar;
mod lex;
mod spec;

pub use grammar::Occurrence;
pub use spec::{Source, Spec, Warning};

use crate::ast::{Formula, Term};
use crate::diag::Diagnostic;
use grammar::Parser;
use lex::{lex, Tok};
use std::ops::Range;

/// A parsed formula file, with the places where each identifier occurs.
#[derive(Clone, Debug)]
pub struct FormulaFile {
    pub formula: Formula,
    pub occurrences: Vec<Occurrence>,
    /// The source span of each comparison atom, in tree order.
    pub atom_spans: Vec<Range<usize>>,
}

/// Parses an NCubeV formula (the whole file).
pub fn parse_formula(file: &str, src: &str) -> Result<FormulaFile, Diagnostic> {
    let toks = lex(file, src, 0..src.len())?;
    let mut p = Parser::new(file, src, toks);
    if *p.peek() == Tok::Eof {
        return Err(p.error(0..0, "the formula file is empty"));
    }
    let formula = p.formula()?;
    p.expect_eof()?;
    Ok(FormulaFile {
        formula,
        occurrences: p.occurrences,
        atom_spans: p.atom_spans,
    })
}

/// Parses a term written in NCubeV syntax.
pub fn parse_term(file: &str, src: &str) -> Result<Term, Diagnostic> {
    let toks = lex(file, src, 0..src.len())?;
    let mut p = Parser::new(file, src, toks);
    let t = p.term()?;
    p.expect_eof()?;
    Ok(t)
}

/// One `"name" => value` pair of a `fixed` file.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedEntry {
    pub name: String,
    /// The span of the quoted name.
    pub name_span: Range<usize>,
    pub value: Term,
    pub value_span: Range<usize>,
    /// Identifiers in the value, with their spans in the file.
    pub occurrences: Vec<Occurrence>,
}

/// Whether `name` can be a variable name of the formula syntax.
fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Reads `entry (, entry)* ,?` with a per-entry parser.
fn pairs<T>(
    p: &mut Parser,
    mut entry: impl FnMut(&mut Parser) -> Result<T, Diagnostic>,
) -> Result<Vec<T>, Diagnostic> {
    let mut out = Vec::new();
    while *p.peek() != Tok::Eof {
        out.push(entry(p)?);
        match p.peek() {
            Tok::Comma => {
                p.bump();
            }
            Tok::Eof => {}
            _ => return Err(p.expected("`,` between entries")),
        }
    }
    Ok(out)
}

/// Reads `"name" =>` and returns the name and its span.
fn quoted_name(p: &mut Parser) -> Result<(String, Range<usize>), Diagnostic> {
    let Tok::Str(name) = p.peek().clone() else {
        return Err(p.expected("a quoted name such as `\"T\"`"));
    };
    let tok = p.bump();
    if !is_identifier(&name) {
        return Err(p.error(tok.span, format!("`{name}` is not a variable name")));
    }
    p.expect(Tok::FatArrow, "`=>`")?;
    Ok((name, tok.span))
}

/// Parses a `fixed` file. A value is a number, a term, or a string holding a term.
pub fn parse_fixed(file: &str, src: &str) -> Result<Vec<FixedEntry>, Diagnostic> {
    let toks = lex(file, src, 0..src.len())?;
    let mut p = Parser::new(file, src, toks);
    pairs(&mut p, |p| {
        let (name, name_span) = quoted_name(p)?;
        let start = p.span().start;
        if let Tok::Str(_) = p.peek() {
            let tok = p.bump();
            let inner = tok.span.start + 1..tok.span.end - 1;
            let mut q = Parser::new(file, src, lex(file, src, inner)?);
            if *q.peek() == Tok::Eof {
                return Err(p.error(tok.span, "empty expression"));
            }
            let value = q.term()?;
            q.expect_eof()?;
            return Ok(FixedEntry {
                name,
                name_span,
                value,
                value_span: tok.span,
                occurrences: q.occurrences,
            });
        }
        let before = p.occurrences.len();
        let value = p.term()?;
        let end = p.toks[p.pos.saturating_sub(1)].span.end;
        let occurrences = p.occurrences.split_off(before);
        Ok(FixedEntry {
            name,
            name_span,
            value,
            value_span: start..end.max(start),
            occurrences,
        })
    })
}

/// Whether a mapped variable is an NN input or output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub enum Role {
    Input,
    Output,
}

/// One `"var" => (Input|Output, i)` pair of a `mapping` file.
#[derive(Clone, Debug, PartialEq)]
pub struct MappingEntry {
    pub name: String,
    pub role: Role,
    /// 1-based position among the inputs or outputs.
    pub index: usize,
    pub span: Range<usize>,
}

/// Parses a `mapping` file.
pub fn parse_mapping(file: &str, src: &str) -> Result<Vec<MappingEntry>, Diagnostic> {
    let toks = lex(file, src, 0..src.len())?;
    let mut p = Parser::new(file, src, toks);
    pairs(&mut p, |p| {
        let (name, name_span) = quoted_name(p)?;
        p.expect(Tok::LParen, "`(` starting `(Input, i)` or `(Output, j)`")?;
        let role = match p.peek().clone() {
            Tok::Ident(r) if r == "Input" => Role::Input,
            Tok::Ident(r) if r == "Output" => Role::Output,
            _ => return Err(p.expected("`Input` or `Output`")),
        };
        p.bump();
        p.expect(Tok::Comma, "`,`")?;
        let index_span = p.span();
        let index = match p.peek().clone() {
            Tok::Num(r) if r.is_integer() => {
                use num_traits::ToPrimitive;
                r.to_integer().to_usize().filter(|i| *i >= 1)
            }
            Tok::Num(_) => None,
            _ => return Err(p.expected("a position (1, 2, ...)")),
        }
        .ok_or_else(|| {
            p.error(
                index_span.clone(),
                "positions are whole numbers starting at 1",
            )
        })?;
        p.bump();
        let close = p.expect(Tok::RParen, "`)`")?;
        Ok(MappingEntry {
            name,
            role,
            index,
            span: name_span.start..close.span.end,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ast::CmpOp;

    #[test]
    fn implication_is_right_nested_and_lowest() {
        let f = parse_formula("f", "a > 0 -> b > 0 | c > 0 -> d > 0")
            .unwrap()
            .formula;
        let Formula::Imply(lhs, rhs) = f else {
            panic!()
        };
        assert!(matches!(*lhs, Formula::Cmp(CmpOp::Gt, ..)));
        let Formula::Imply(mid, _) = *rhs else {
            panic!()
        };
        assert!(matches!(*mid, Formula::Or(..)));
    }

    #[test]
    fn parenthesised_term_before_comparison() {
        let f = parse_formula("f", "(a + b) * 2 <= c").unwrap().formula;
        assert!(matches!(
            f,
            Formula::Cmp(CmpOp::Le, Term::Mul(..), Term::Var(_))
        ));
        let f = parse_formula("f", "(a = 0 | a = 1)").unwrap().formula;
        assert!(matches!(f, Formula::Or(..)));
    }

    #[test]
    fn is_max_expands_to_strict_comparisons() {
        let f = parse_formula("f", "isMax(y2, y1, y2, y3)").unwrap().formula;
        let expected = Formula::And(
            Box::new(Formula::Cmp(CmpOp::Gt, Term::var("y2"), Term::var("y1"))),
            Box::new(Formula::Cmp(CmpOp::Gt, Term::var("y2"), Term::var("y3"))),
        );
        assert_eq!(f, expected);
        assert!(parse_formula("f", "isMax(y4, y1, y2)").is_err());
    }

    #[test]
    fn fixed_values_numbers_and_strings() {
        let src = "\"Bmin\"=>3.0,\n\"xf\" => \"5*40*xfNet\",\n\"c\" => -2.5";
        let entries = parse_fixed("fixed", src).unwrap();
        assert_eq!(entries.len(), 3);
        assert_eq!(
            entries[0].value,
            Term::Number(crate::ast::Rational::from_integer(3.into()))
        );
        assert_eq!(entries[1].occurrences[0].0, "xfNet");
        let span = entries[1].occurrences[0].1.clone();
        assert_eq!(&src[span], "xfNet");
    }

    #[test]
    fn mapping_entries() {
        let m = parse_mapping("m", "\"x\" => (Input,1),\n\"y\" => (Output, 1)").unwrap();
        assert_eq!(m[1].role, Role::Output);
        let e = parse_mapping("m", "\"x\" => (Input,0)").unwrap_err();
        assert_eq!(e.line_col(), (1, 15));
    }
}
