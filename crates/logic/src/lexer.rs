//! Tokens of the KeYmaera X concrete syntax (logos), plus the raw scanning of `Tactic` bodies.
//!
//! Longest match settles the classic KeYmaera X ambiguities at the token level:
//! `->` is always an implication (binary minus may not be followed by `>`), `<-` is always a
//! backward implication (the comparison `<` may not be followed by `-`, so `x<-1` is not
//! `x < -1`), `<->` is an equivalence. Identifiers are lexed generously and validated
//! afterwards so that `x_y` gets a clear "disallowed identifier" error instead of two tokens.

use crate::diag::Diagnostic;
use logos::Logos;
use std::ops::Range;

#[derive(Logos, Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[logos(skip r"[ \t\r\n\f]+")]
#[logos(skip r"/\*([^*]|\*+[^*/])*\*+/")]
pub enum Tok {
    #[token("/*")]
    UnterminatedComment,
    #[regex(r"[a-zA-Z][a-zA-Z0-9_]*")]
    Ident,
    #[regex(r"[0-9]+(\.[0-9]+)?")]
    Number,
    /// `1e308`: KeYmaera X has no exponent notation; lexed only to be refused with that reason
    /// (instead of "expected `End`, found `e308`").
    #[regex(r"[0-9]+(\.[0-9]+)?[eE][+-]?[0-9]+")]
    ExponentNumber,
    #[regex(r#""([^"\\]|\\.)*""#)]
    Str,
    #[token("\"")]
    UnterminatedStr,
    #[regex(r"\._[0-9]+")]
    DotIndex,

    #[token("true")]
    True,
    #[token("false")]
    False,
    #[token("\\forall")]
    #[token("∀")]
    Forall,
    #[token("\\exists")]
    #[token("∃")]
    Exists,
    #[token("Real")]
    Real,
    #[token("Bool")]
    Bool,
    #[token("HP")]
    #[token("HG")]
    Hp,
    #[token("End")]
    End,
    #[token("Problem")]
    Problem,
    #[token("Definitions")]
    Definitions,
    #[token("ProgramVariables")]
    ProgramVariables,
    #[token("Tactic")]
    Tactic,
    #[token("ArchiveEntry")]
    ArchiveEntry,
    #[token("Lemma")]
    Lemma,
    #[token("Theorem")]
    Theorem,
    #[token("Exercise")]
    Exercise,
    #[token("implicit")]
    Implicit,

    #[token("(")]
    LParen,
    #[token(")")]
    RParen,
    #[token("[")]
    LBracket,
    #[token("]")]
    RBracket,
    #[token("{")]
    LBrace,
    #[token("}")]
    RBrace,
    #[token(",")]
    Comma,
    #[token(";")]
    Semi,
    #[token(".")]
    Dot,
    /// The blank `__________` of an `Exercise` entry (three or more underscores).
    #[regex("___+")]
    Placeholder,
    #[token(":")]
    Colon,
    #[token("'")]
    Prime,
    #[token("?")]
    Question,
    #[token("*")]
    Star,
    #[token("/")]
    Slash,
    #[token("^")]
    Caret,
    #[token("+")]
    Plus,
    #[token("-")]
    Minus,
    #[token("++")]
    #[token("∪")]
    Choice,
    #[token(":=")]
    Assign,
    #[token("::=")]
    Defines,
    #[token("=")]
    Eq,
    #[token("==")]
    EqEq,
    #[token("!=")]
    #[token("≠")]
    Ne,
    #[token("<")]
    Lt,
    #[token("<=")]
    #[token("≤")]
    Le,
    #[token(">")]
    Gt,
    #[token(">=")]
    #[token("≥")]
    Ge,
    #[token("!")]
    #[token("¬")]
    Not,
    #[token("&")]
    #[token("∧")]
    And,
    #[token("|")]
    #[token("∨")]
    Or,
    #[token("->")]
    #[token("→")]
    Imply,
    #[token("<-")]
    #[token("←")]
    BackImply,
    #[token("<->")]
    #[token("↔")]
    Equiv,
    #[token("<<")]
    InterpOpen,
    #[token(">>")]
    InterpClose,
    #[token("@invariant")]
    AtInvariant,
    #[token("@variant")]
    AtVariant,

    /// Opaque text of a `Tactic` block (synthesised by [`tokenize`], never by logos).
    TacticText,
    Eof,
}

impl Tok {
    /// How the token is named in "expected ..., found ..." messages.
    pub fn describe(self) -> &'static str {
        use Tok::*;
        match self {
            UnterminatedComment => "an unterminated comment",
            Ident => "an identifier",
            Number => "a number",
            ExponentNumber => "a number with an exponent",
            Str | UnterminatedStr => "a string",
            DotIndex => "a dot term",
            True => "`true`",
            False => "`false`",
            Forall => "`\\forall`",
            Exists => "`\\exists`",
            Real => "`Real`",
            Bool => "`Bool`",
            Hp => "`HP`",
            End => "`End`",
            Problem => "`Problem`",
            Definitions => "`Definitions`",
            ProgramVariables => "`ProgramVariables`",
            Tactic => "`Tactic`",
            ArchiveEntry => "`ArchiveEntry`",
            Lemma => "`Lemma`",
            Theorem => "`Theorem`",
            Exercise => "`Exercise`",
            Implicit => "`implicit`",
            LParen => "`(`",
            RParen => "`)`",
            LBracket => "`[`",
            RBracket => "`]`",
            LBrace => "`{`",
            RBrace => "`}`",
            Comma => "`,`",
            Semi => "`;`",
            Dot => "`.`",
            Placeholder => "an exercise placeholder `__________` (only allowed in an `Exercise` entry's Problem)",
            Colon => "`:`",
            Prime => "`'`",
            Question => "`?`",
            Star => "`*`",
            Slash => "`/`",
            Caret => "`^`",
            Plus => "`+`",
            Minus => "`-`",
            Choice => "`++`",
            Assign => "`:=`",
            Defines => "`::=`",
            Eq => "`=`",
            EqEq => "`==`",
            Ne => "`!=`",
            Lt => "`<`",
            Le => "`<=`",
            Gt => "`>`",
            Ge => "`>=`",
            Not => "`!`",
            And => "`&`",
            Or => "`|`",
            Imply => "`->`",
            BackImply => "`<-`",
            Equiv => "`<->`",
            InterpOpen => "`<<`",
            InterpClose => "`>>`",
            AtInvariant => "`@invariant`",
            AtVariant => "`@variant`",
            TacticText => "tactic text",
            Eof => "end of input",
        }
    }
}

/// A token with its byte span in the source.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Token {
    pub tok: Tok,
    pub span: Range<usize>,
}

/// Checks KeYmaera X's identifier shape: `base`, `base_`, `base_N` or `base__N`, where `base`
/// is a letter followed by letters and digits. Inner (`x_y`) and doubled (`ax__`) underscores
/// are rejected.
pub fn valid_identifier(s: &str) -> bool {
    let bytes = s.as_bytes();
    if bytes.is_empty() || !bytes[0].is_ascii_alphabetic() {
        return false;
    }
    let base_end = bytes.iter().position(|b| *b == b'_').unwrap_or(bytes.len());
    if !bytes[..base_end].iter().all(|b| b.is_ascii_alphanumeric()) {
        return false;
    }
    let rest = &s[base_end..];
    let is_index = |r: &str| !r.is_empty() && r.bytes().all(|b| b.is_ascii_digit());
    match rest {
        "" | "_" => true,
        _ => {
            if let Some(r) = rest.strip_prefix("__") {
                is_index(r)
            } else {
                is_index(&rest[1..])
            }
        }
    }
}

/// Tokenizes a whole source text. `Tactic` bodies become a single [`Tok::TacticText`] token
/// (up to, not including, the `End.` that closes them). A final [`Tok::Eof`] is appended.
pub fn tokenize(file: &str, src: &str) -> Result<Vec<Token>, Diagnostic> {
    let mut out = Vec::new();
    let mut offset = 0;
    'outer: loop {
        let mut lex = Tok::lexer(&src[offset..]);
        while let Some(res) = lex.next() {
            let span = (lex.span().start + offset)..(lex.span().end + offset);
            let tok = match res {
                Ok(t) => t,
                Err(()) => {
                    let ch = src[span.start..].chars().next().unwrap_or(' ');
                    let end = span.start + ch.len_utf8();
                    return Err(Diagnostic::new(
                        file,
                        src,
                        span.start..end,
                        format!("unexpected character `{ch}`"),
                    ));
                }
            };
            match tok {
                Tok::UnterminatedComment => {
                    return Err(Diagnostic::new(
                        file,
                        src,
                        span,
                        "unterminated comment: `/*` without `*/`",
                    ))
                }
                Tok::Number if span.len() > crate::decimal::MAX_DIGITS + 1 => {
                    return Err(Diagnostic::new(
                        file,
                        src,
                        span.start..span.start + 1,
                        format!(
                            "number with more than {} digits (the limit of every dlguard reader)",
                            crate::decimal::MAX_DIGITS
                        ),
                    ))
                }
                Tok::ExponentNumber => {
                    return Err(Diagnostic::new(
                        file,
                        src,
                        span.clone(),
                        format!(
                            "`{}`: KeYmaera X numbers have no exponent; write the digits or a power such as `10^308`",
                            &src[span]
                        ),
                    ))
                }
                Tok::UnterminatedStr => {
                    return Err(Diagnostic::new(
                        file,
                        src,
                        span,
                        "unterminated string: `\"` without closing `\"`",
                    ))
                }
                Tok::Ident if !valid_identifier(&src[span.clone()]) => {
                    return Err(Diagnostic::new(
                        file,
                        src,
                        span.clone(),
                        format!(
                            "disallowed identifier `{}`: underscores may only appear as `x_`, `x_1` or `x__1`",
                            &src[span]
                        ),
                    ))
                }
                Tok::Tactic => {
                    let tactic_start = span.start;
                    out.push(Token { tok, span });
                    let (name, body, next) = scan_tactic(file, src, lex.span().end + offset, tactic_start)?;
                    if let Some(n) = name {
                        out.push(Token { tok: Tok::Str, span: n });
                    }
                    out.push(Token {
                        tok: Tok::TacticText,
                        span: body,
                    });
                    offset = next;
                    continue 'outer;
                }
                _ => out.push(Token { tok, span }),
            }
        }
        break;
    }
    out.push(Token {
        tok: Tok::Eof,
        span: src.len()..src.len(),
    });
    Ok(out)
}

/// Rewrites legacy (KeYmaera X 4) archive tokens into the current syntax: block headers lose
/// their `.`, `Functions` becomes `Definitions`, sorts `R`/`B` become `Real`/`Bool`, and a `.`
/// ending a declaration (outside parentheses and braces) becomes `;`.
pub fn legacy_to_current(src: &str, toks: Vec<Token>) -> Vec<Token> {
    let text = |t: &Token| &src[t.span.clone()];
    let mut out: Vec<Token> = Vec::with_capacity(toks.len());
    let mut in_block = false;
    let mut depth = 0i32;
    let mut i = 0;
    let kind_at = |k: usize| toks.get(k).map_or(Tok::Eof, |t| t.tok);
    while i < toks.len() {
        let mut t = toks[i].clone();
        let next = kind_at(i + 1);
        let header = matches!(
            t.tok,
            Tok::ProgramVariables | Tok::Definitions | Tok::Problem
        ) || (t.tok == Tok::Ident && text(&t) == "Functions");
        if header && next == Tok::Dot {
            if t.tok == Tok::Ident {
                t.tok = Tok::Definitions;
            }
            in_block = t.tok != Tok::Problem;
            out.push(t);
            i += 2;
            continue;
        }
        match t.tok {
            Tok::Str
                if next == Tok::Dot
                    && out.last().is_some_and(|p| {
                        matches!(
                            p.tok,
                            Tok::ArchiveEntry
                                | Tok::Lemma
                                | Tok::Theorem
                                | Tok::Exercise
                                | Tok::Colon
                        )
                    }) =>
            {
                // `ArchiveEntry "name".`
                out.push(t);
                i += 2;
                continue;
            }
            Tok::TacticText => {
                let body = &src[t.span.clone()];
                if let Some(rest) = body.strip_prefix('.') {
                    let lead = body.len() - rest.trim_start().len();
                    t.span = (t.span.start + lead)..t.span.end;
                }
            }
            Tok::End if next == Tok::Dot => {
                in_block = false;
                out.push(t);
                out.push(toks[i + 1].clone());
                i += 2;
                continue;
            }
            Tok::LParen | Tok::LBrace => depth += 1,
            Tok::RParen | Tok::RBrace => depth -= 1,
            Tok::Dot if in_block && depth == 0 => t.tok = Tok::Semi,
            Tok::Ident if in_block && matches!(text(&t), "R" | "B") => {
                let prev = out.last().map_or(Tok::Semi, |p| p.tok);
                let sort_pos = matches!(
                    prev,
                    Tok::Semi | Tok::Definitions | Tok::ProgramVariables | Tok::LParen | Tok::Comma
                ) && matches!(next, Tok::Ident | Tok::Comma | Tok::RParen);
                if sort_pos {
                    t.tok = if text(&t) == "R" {
                        Tok::Real
                    } else {
                        Tok::Bool
                    };
                }
            }
            _ => {}
        }
        out.push(t);
        i += 1;
    }
    out
}

fn is_ident_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// Skips whitespace and `/* */` comments from `pos`.
fn skip_trivia(src: &str, mut pos: usize) -> usize {
    let b = src.as_bytes();
    loop {
        while pos < b.len() && b[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if src[pos..].starts_with("/*") {
            match src[pos + 2..].find("*/") {
                Some(e) => pos = pos + 2 + e + 2,
                None => return src.len(),
            }
        } else {
            return pos;
        }
    }
}

/// Scans a tactic block after the `Tactic` keyword: an optional name string, then the opaque
/// body up to the `End` (followed by `.`) that is outside strings and comments. Returns the name
/// span, the (trimmed) body span and the offset of that `End`.
#[allow(clippy::type_complexity)]
fn scan_tactic(
    file: &str,
    src: &str,
    after_kw: usize,
    tactic_start: usize,
) -> Result<(Option<Range<usize>>, Range<usize>, usize), Diagnostic> {
    let b = src.as_bytes();
    let mut pos = skip_trivia(src, after_kw);
    let mut name = None;
    if pos < b.len() && b[pos] == b'"' {
        let end = scan_string(src, pos).ok_or_else(|| {
            Diagnostic::new(
                file,
                src,
                pos..pos + 1,
                "unterminated string in tactic name",
            )
        })?;
        name = Some(pos..end);
        pos = end;
    }
    let body_start = pos;
    while pos < b.len() {
        match b[pos] {
            b'"' => {
                pos = scan_string(src, pos).ok_or_else(|| {
                    Diagnostic::new(file, src, pos..pos + 1, "unterminated string in tactic")
                })?;
            }
            b'/' if src[pos..].starts_with("/*") => match src[pos + 2..].find("*/") {
                Some(e) => pos = pos + 2 + e + 2,
                None => {
                    return Err(Diagnostic::new(
                        file,
                        src,
                        pos..pos + 2,
                        "unterminated comment in tactic",
                    ))
                }
            },
            b'E' if src[pos..].starts_with("End")
                && (pos == 0 || !is_ident_byte(b[pos - 1]))
                && !b.get(pos + 3).is_some_and(|c| is_ident_byte(*c)) =>
            {
                let after = skip_trivia(src, pos + 3);
                if b.get(after) == Some(&b'.') {
                    let text = &src[body_start..pos];
                    let lead = text.len() - text.trim_start().len();
                    let trimmed = text.trim();
                    let s = body_start + lead;
                    return Ok((name, s..s + trimmed.len(), pos));
                }
                pos += 3;
            }
            _ => pos += 1,
        }
    }
    Err(Diagnostic::new(
        file,
        src,
        tactic_start..tactic_start + "Tactic".len(),
        "unterminated Tactic block: expected `End.`",
    ))
}

/// Given `src[pos] == '"'`, returns the offset just past the closing quote.
fn scan_string(src: &str, pos: usize) -> Option<usize> {
    let b = src.as_bytes();
    let mut i = pos + 1;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return Some(i + 1),
            _ => i += 1,
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(s: &str) -> Vec<Tok> {
        tokenize("t", s)
            .unwrap()
            .into_iter()
            .map(|t| t.tok)
            .collect()
    }

    #[test]
    fn longest_match_operators() {
        use Tok::*;
        assert_eq!(kinds("x<-1"), vec![Ident, BackImply, Number, Eof]);
        assert_eq!(kinds("x < -1"), vec![Ident, Lt, Minus, Number, Eof]);
        assert_eq!(kinds("a->b"), vec![Ident, Imply, Ident, Eof]);
        assert_eq!(kinds("a<->b"), vec![Ident, Equiv, Ident, Eof]);
        assert_eq!(
            kinds("a ∧ b → ¬c"),
            vec![Ident, And, Ident, Imply, Not, Ident, Eof]
        );
        assert_eq!(kinds("x/*c*/'"), vec![Ident, Prime, Eof]);
    }

    #[test]
    fn identifiers() {
        for ok in ["x", "x_", "x_1", "x__1", "v0", "vMax2"] {
            assert!(valid_identifier(ok), "{ok}");
        }
        for bad in ["x_y", "ax__", "x_1a", "x___1", "_x"] {
            assert!(!valid_identifier(bad), "{bad}");
        }
        let e = tokenize("t", "a + x_y").unwrap_err();
        assert_eq!(e.span, 4..7);
    }

    #[test]
    fn tactic_text_is_opaque() {
        let src = r#"Tactic "t" implyR(1); loop("x>=0 End. (", 1) /* End. */ End."#;
        let toks = tokenize("t", src).unwrap();
        let text = toks.iter().find(|t| t.tok == Tok::TacticText).unwrap();
        assert_eq!(
            &src[text.span.clone()],
            r#"implyR(1); loop("x>=0 End. (", 1) /* End. */"#
        );
        assert_eq!(toks[toks.len() - 3].tok, Tok::End);
    }
}
