//! Declarations and definitions as they appear in `ProgramVariables` and `Definitions` blocks:
//! sorts, `Real f(Real x) = term;`, `Bool p(Real x) <-> formula;`, `HP a ::= {..};`,
//! interpretations `<< .. >>` and `implicit` definitions. Not `import` statements (those need the
//! library, [`super::read`]) and not the archive's block structure.

use super::*;
use crate::diag::Diagnostic;
use crate::lexer::Tok;
use crate::parser::{PResult, Parser};

pub(super) fn sort(p: &mut Parser) -> PResult<Sort> {
    match p.peek() {
        Tok::Real => {
            p.bump();
            Ok(Sort::Real)
        }
        Tok::Bool => {
            p.bump();
            Ok(Sort::Bool)
        }
        Tok::Hp => {
            p.bump();
            Ok(Sort::Program)
        }
        _ => p.fail("a sort (`Real`, `Bool` or `HP`)"),
    }
}

pub(super) fn program_vars_line(p: &mut Parser, out: &mut Vec<VarDecl>) -> PResult<()> {
    let s = sort(p)?;
    loop {
        let i = p.pos;
        let name = p.ident()?;
        out.push(VarDecl {
            sort: s,
            name,
            span: Span(p.toks[i].span.clone()),
        });
        if !p.eat(Tok::Comma) {
            break;
        }
    }
    p.expect(Tok::Semi)?;
    Ok(())
}

/// `ident ("<<" formula ">>")? ("(" params ")")?`
fn declpart(p: &mut Parser) -> PResult<(String, Option<Formula>, Option<Vec<Param>>)> {
    let name = p.ident()?;
    let interp = if p.eat(Tok::InterpOpen) {
        let f = p.formula()?;
        p.expect(Tok::InterpClose)?;
        Some(f)
    } else {
        None
    };
    let params = if p.eat(Tok::LParen) {
        let mut ps = Vec::new();
        if !p.eat(Tok::RParen) {
            loop {
                let s = sort(p)?;
                let n = if p.peek() == Tok::Ident {
                    Some(p.ident()?)
                } else {
                    None
                };
                ps.push(Param { sort: s, name: n });
                if !p.eat(Tok::Comma) {
                    break;
                }
            }
            p.expect(Tok::RParen)?;
        }
        Some(ps)
    } else {
        None
    };
    Ok((name, interp, params))
}

/// One definition statement (all the names of `Real f(), g();`), appended to `out`.
pub(super) fn definition(p: &mut Parser, out: &mut Vec<Definition>) -> PResult<()> {
    let start = p.toks[p.pos].span.start;
    let implicit = p.eat(Tok::Implicit);
    let s = sort(p)?;
    if s == Sort::Program && !implicit {
        let name = p.ident()?;
        let body = if p.eat(Tok::Defines) {
            p.expect(Tok::LBrace)?;
            // `HP a ::= { x'=e, ... };`: the definition's braces are the ODE's.
            let prog = if p.at_ode() {
                p.bare_ode()?
            } else {
                p.program()?
            };
            p.expect(Tok::RBrace)?;
            Some(DefBody::Program(prog))
        } else {
            None
        };
        let semi = p.expect(Tok::Semi)?;
        out.push(Definition {
            sort: s,
            name,
            params: None,
            interpretation: None,
            body,
            span: Span(start..p.toks[semi].span.end),
            imported: false,
        });
        return Ok(());
    }
    let mut parts = vec![declpart(p)?];
    while p.eat(Tok::Comma) {
        parts.push(declpart(p)?);
    }
    let body = if implicit {
        p.expect(Tok::Eq)?;
        p.expect(Tok::LBrace)?;
        let prog = p.program()?;
        p.expect(Tok::RBrace)?;
        Some(DefBody::Implicit(prog))
    } else if parts.len() == 1 && s == Sort::Real && p.eat(Tok::Eq) {
        Some(DefBody::Term(p.term()?))
    } else if parts.len() == 1 && s == Sort::Bool && p.eat(Tok::Equiv) {
        Some(DefBody::Formula(p.formula()?))
    } else {
        None
    };
    let semi = p.expect(Tok::Semi)?;
    let span = Span(start..p.toks[semi].span.end);
    for (name, interpretation, params) in parts {
        out.push(Definition {
            sort: s,
            name,
            params,
            interpretation,
            body: body.clone(),
            span: span.clone(),
            imported: false,
        });
    }
    Ok(())
}

/// The definitions of a text holding only definition statements (the library's facts).
pub(super) fn parse_definitions(file_name: &str, src: &str) -> Result<Vec<Definition>, Diagnostic> {
    let mut p = Parser::new(file_name, src)?;
    let mut out = Vec::new();
    let r = (|| {
        while p.peek() != Tok::Eof {
            definition(&mut p, &mut out)?;
        }
        Ok(())
    })();
    r.map_err(|e| p.to_diag(e))?;
    Ok(out)
}
