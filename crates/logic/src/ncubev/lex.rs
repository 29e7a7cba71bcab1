//! Tokens of the NCubeV formula, `fixed` and `mapping` files.

use crate::ast::Rational;
use crate::diag::Diagnostic;
use num_bigint::BigInt;
use num_traits::Zero;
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
                    let (r, len) = number(&src[i..end])
                        .ok_or_else(|| err(i..i + 1, "malformed number".into()))?;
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

/// Reads a decimal literal `12`, `1.5`, `.5`, `2.`, `1e-3` exactly; returns it and its length.
pub fn number(s: &str) -> Option<(Rational, usize)> {
    let b = s.as_bytes();
    let mut i = 0;
    let mut mantissa = BigInt::zero();
    let mut digits = 0;
    let mut frac_digits: i64 = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        mantissa = mantissa * 10 + (b[i] - b'0');
        i += 1;
        digits += 1;
    }
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            mantissa = mantissa * 10 + (b[i] - b'0');
            i += 1;
            digits += 1;
            frac_digits += 1;
        }
    }
    if digits == 0 {
        return None;
    }
    let mut exp: i64 = 0;
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        let negative = j < b.len() && b[j] == b'-';
        if j < b.len() && (b[j] == b'-' || b[j] == b'+') {
            j += 1;
        }
        let start = j;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        if j == start {
            return None;
        }
        // Exponents beyond this are not written in specifications and would explode BigInts.
        let e: i64 = s[start..j].parse().ok().filter(|e: &i64| *e <= 10_000)?;
        exp = if negative { -e } else { e };
        i = j;
    }
    if i < b.len() && (b[i].is_ascii_alphabetic() || b[i] == b'_') {
        return None; // `1x` is not a number
    }
    let scale = exp - frac_digits;
    let ten = BigInt::from(10);
    let r = if scale >= 0 {
        Rational::from_integer(mantissa * ten.pow(scale as u32))
    } else {
        Rational::new(mantissa, ten.pow((-scale) as u32))
    };
    Some((r, i))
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
        assert!(number("1x").is_none());
        assert!(number(".").is_none());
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
