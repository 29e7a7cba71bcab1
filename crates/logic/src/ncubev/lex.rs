//! Tokens of the NCubeV formula, `fixed` and `mapping` files.

use crate::ast::Rational;
use crate::diag::Diagnostic;
use std::ops::Range;

#[derive(Clone, Debug, PartialEq)]
pub enum Tok {
    Num(Rational),
    Ident(String),
    /// A string literal's contents; the token span covers the quotes.
    Str(String),
    LParen,
    RParen,
    Comma,
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    Not,
    And,
    Or,
    Imply,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    FatArrow,
    Eof,
}

impl Tok {
    pub fn describe(&self) -> String {
        match self {
            Tok::Num(_) => "a number".into(),
            Tok::Ident(x) => format!("`{x}`"),
            Tok::Str(_) => "a string".into(),
            Tok::Eof => "the end of the input".into(),
            t => format!("`{}`", t.symbol()),
        }
    }
    fn symbol(&self) -> &'static str {
        match self {
            Tok::LParen => "(",
            Tok::RParen => ")",
            Tok::Comma => ",",
            Tok::Plus => "+",
            Tok::Minus => "-",
            Tok::Star => "*",
            Tok::Slash => "/",
            Tok::Caret => "^",
            Tok::Not => "!",
            Tok::And => "&",
            Tok::Or => "|",
            Tok::Imply => "->",
            Tok::Lt => "<",
            Tok::Le => "<=",
            Tok::Gt => ">",
            Tok::Ge => ">=",
            Tok::Eq => "=",
            Tok::Ne => "!=",
            Tok::FatArrow => "=>",
            _ => "",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    pub tok: Tok,
    pub span: Range<usize>,
}

/// Splits `src[range]` into tokens; spans are offsets into the whole `src`, so diagnostics point
/// into the file even when lexing the inside of a string literal. `#` starts a line comment
/// (Julia syntax, which the `fixed` and `mapping` files are written in).
pub fn lex(file: &str, src: &str, range: Range<usize>) -> Result<Vec<Token>, Diagnostic> {
    let bytes = src.as_bytes();
    let mut i = range.start;
    let end = range.end;
    let mut out = Vec::new();
    let err = |span: Range<usize>, msg: String| Diagnostic::new(file, src, span, msg);
    while i < end {
        let c = bytes[i];
        let start = i;
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        if c == b'#' {
            while i < end && bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        // Two-byte operators are ASCII; `get` is `None` inside a multi-byte character.
        let two = if i + 1 < end {
            src.get(i..i + 2).unwrap_or("")
        } else {
            ""
        };
        let (tok, len) = match two {
            "->" => (Tok::Imply, 2),
            "<=" => (Tok::Le, 2),
            ">=" => (Tok::Ge, 2),
            "!=" => (Tok::Ne, 2),
            "=>" => (Tok::FatArrow, 2),
            "==" => (Tok::Eq, 2),
            _ => match c {
                b'(' => (Tok::LParen, 1),
                b')' => (Tok::RParen, 1),
                b',' => (Tok::Comma, 1),
                b'+' => (Tok::Plus, 1),
                b'-' => (Tok::Minus, 1),
                b'*' => (Tok::Star, 1),
                b'/' => (Tok::Slash, 1),
                b'^' => (Tok::Caret, 1),
                b'!' => (Tok::Not, 1),
                b'&' => (Tok::And, 1),
                b'|' => (Tok::Or, 1),
                b'<' => (Tok::Lt, 1),
                b'>' => (Tok::Gt, 1),
                b'=' => (Tok::Eq, 1),
                b'"' => {
                    let close = src[i + 1..end]
                        .find('"')
                        .map(|k| i + 1 + k)
                        .ok_or_else(|| err(i..end, "unterminated string literal".into()))?;
                    out.push(Token {
                        tok: Tok::Str(src[i + 1..close].to_string()),
                        span: i..close + 1,
                    });
                    i = close + 1;
                    continue;
                }
                b'0'..=b'9' | b'.' => {
                    let (r, len) = number(&src[i..end]).map_err(|e| {
                        // Point at the whole literal where it can be delimited.
                        let stop = src[i..end]
                            .find(|c: char| !(c.is_ascii_alphanumeric() || "._+-".contains(c)))
                            .map_or(end, |k| i + k.max(1));
                        err(i..stop, e.to_string())
                    })?;
                    (Tok::Num(r), len)
                }
                c if c.is_ascii_alphabetic() || c == b'_' => {
                    let mut j = i;
                    while j < end && (bytes[j].is_ascii_alphanumeric() || bytes[j] == b'_') {
                        j += 1;
                    }
                    (Tok::Ident(src[i..j].to_string()), j - i)
                }
                _ => {
                    let ch = src[i..].chars().next().unwrap_or('?');
                    return Err(err(
                        i..i + ch.len_utf8(),
                        format!("unexpected character `{ch}`"),
                    ));
                }
            },
        };
        out.push(Token {
            tok,
            span: start..start + len,
        });
        i += len;
    }
    out.push(Token {
        tok: Tok::Eof,
        span: end..end,
    });
    Ok(out)
}

/// Reads a decimal literal `12`, `1.5`, `.5`, `2.`, `1e-3` exactly; returns it and its length
/// ([`crate::decimal::read`], the rule every specification reader shares).
pub fn number(s: &str) -> Result<(Rational, usize), crate::decimal::DecimalError> {
    crate::decimal::read(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimals_are_exact() {
        let (r, n) = number("0.1 ").unwrap();
        assert_eq!(r, Rational::new(1.into(), 10.into()));
        assert_eq!(n, 3);
        assert_eq!(
            number("1e-3").unwrap().0,
            Rational::new(1.into(), 1000.into())
        );
        assert_eq!(
            number("2.5E2").unwrap().0,
            Rational::from_integer(250.into())
        );
        assert!(number("1x").is_err());
        assert!(number(".").is_err());
    }

    #[test]
    fn two_character_operators() {
        let src = "a<=b->c!=d";
        let toks: Vec<Tok> = lex("f", src, 0..src.len())
            .unwrap()
            .into_iter()
            .map(|t| t.tok)
            .collect();
        assert_eq!(toks[1], Tok::Le);
        assert_eq!(toks[3], Tok::Imply);
        assert_eq!(toks[5], Tok::Ne);
    }
}
