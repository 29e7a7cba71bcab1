//! Reading archives: the entry and block structure of both syntaxes (the legacy KeYmaera X 4 one is
//! rewritten token by token into the current one), `import` statements resolved against
//! [`super::library`], and the legacy built-ins. What a declaration or definition looks like is
//! [`super::declarations`]; this module is not where the formula grammar lives (`crate::parser`).

use super::declarations::{definition, program_vars_line};
use super::library;
use super::*;
use crate::ast::Formula;
use crate::diag::Diagnostic;
use crate::lexer::Tok;
use crate::parser::{PResult, Parser};
use std::ops::Range;

/// Parses a `.kyx` archive in either syntax (see [`Syntax::Auto`]). Every command that reads
/// `.kyx` files goes through here (or [`read_archive`] with an override).
pub fn parse_archive(file_name: &str, src: &str) -> Result<Archive, Diagnostic> {
    read_archive(file_name, src, Syntax::Auto)
}

/// Parses a `.kyx` archive in the given syntax.
pub fn read_archive(file_name: &str, src: &str, syntax: Syntax) -> Result<Archive, Diagnostic> {
    match syntax {
        Syntax::Current => parse_archive_current(file_name, src),
        Syntax::Legacy => parse_archive_legacy(file_name, src),
        Syntax::Auto => match parse_archive_current(file_name, src) {
            Ok(a) => Ok(a),
            // A file with legacy headers is read as legacy; if that fails too, the legacy
            // reader's error is the one that describes the file.
            Err(_) if looks_legacy(src) => parse_archive_legacy(file_name, src),
            Err(d) => Err(d),
        },
    }
}

/// Parses a `.kyx` archive in the current syntax only.
pub fn parse_archive_current(file_name: &str, src: &str) -> Result<Archive, Diagnostic> {
    crate::parser::on_big_stack(move || {
        let mut p = Parser::new(file_name, src)?;
        let source = SourceRef::new(file_name, src);
        let r = archive(&mut p, &source);
        r.map_err(|e| {
            let mut d = p.to_diag(e);
            if looks_legacy(src) {
                d.message.push_str(
                    " (this looks like legacy KeYmaera X 4 syntax, e.g. `Problem.`; \
                     `dlguard` reads it by default, or with `--legacy`)",
                );
            }
            d
        })
    })
}

/// Dotted block headers are the mark of the KeYmaera X 4 archive syntax.
fn looks_legacy(src: &str) -> bool {
    ["ProgramVariables", "Functions", "Problem", "Definitions"]
        .iter()
        .any(|kw| {
            src.match_indices(kw)
                .any(|(i, _)| src[i + kw.len()..].trim_start().starts_with('.'))
        })
}

/// Parses an archive in the legacy KeYmaera X 4 syntax (`ProgramVariables. R x. End.`,
/// `Functions. R A. End.`, `Problem. ... End.`, `ArchiveEntry "n".`, `Tactic "t". ... End.`).
/// The tokens are rewritten into the current syntax and parsed as usual.
pub fn parse_archive_legacy(file_name: &str, src: &str) -> Result<Archive, Diagnostic> {
    crate::parser::on_big_stack(move || {
        let toks = crate::lexer::tokenize(file_name, src)?;
        let toks = crate::lexer::legacy_to_current(src, toks);
        let mut p = Parser::from_tokens(file_name, src, toks);
        let source = SourceRef::new(file_name, src);
        let r = archive(&mut p, &source);
        let mut a = r.map_err(|e| p.to_diag(e))?;
        for e in &mut a.entries {
            import_legacy_builtins(e);
        }
        Ok(a)
    })
}

/// KeYmaera X 4 had `abs`, `min` and `max` built in: an entry of a legacy archive that uses one
/// of them without declaring it imports the library's definition (and prints as
/// `import kyx.math.abs;` in the current syntax).
fn import_legacy_builtins(e: &mut Entry) {
    let mut syms = BTreeSet::new();
    formula_symbols(&e.problem, &mut syms);
    for d in e.all_definitions() {
        d.body_symbols(&mut syms);
    }
    for b in library::LEGACY_BUILTINS {
        let used = syms
            .iter()
            .any(|s| matches!(s, Symbol::Func(n, k) if n == b && *k > 0));
        let declared = e.definition(b).is_some() || e.is_program_var(b);
        if used && !declared {
            if let Some(d) = library::lookup(b) {
                e.definitions.push(d.clone());
            }
        }
    }
}

fn entry_kind(t: Tok) -> Option<EntryKind> {
    match t {
        Tok::ArchiveEntry => Some(EntryKind::ArchiveEntry),
        Tok::Lemma => Some(EntryKind::Lemma),
        Tok::Theorem => Some(EntryKind::Theorem),
        Tok::Exercise => Some(EntryKind::Exercise),
        _ => None,
    }
}

struct Decls {
    vars: Vec<VarDecl>,
    defs: Vec<Definition>,
}

fn archive(p: &mut Parser, source: &SourceRef) -> PResult<Archive> {
    let start = p.toks[p.pos].span.start;
    let package = package_header(p)?;
    let mut decls = Decls {
        vars: Vec::new(),
        defs: Vec::new(),
    };
    blocks(p, &mut decls)?;
    // A library (`package kyx.math` and its Definitions): no entries.
    if package.is_some() {
        if !decls.vars.is_empty() {
            let span = decls.vars[0].span.0.clone();
            return p.fatal(span, "a library package has no ProgramVariables");
        }
        p.finish()?;
        check_unique_block(p, &decls.defs)?;
        check_depth(p, None, &decls.defs)?;
        return Ok(Archive {
            package,
            shared_definitions: decls.defs,
            entries: Vec::new(),
            source: source.clone(),
        });
    }
    // A lone problem (with optional declarations) or a bare formula: one unnamed entry.
    if entry_kind(p.peek()).is_none() {
        let (problem, problem_span) = if p.peek() == Tok::Problem {
            problem_block(p)?
        } else if decls.vars.is_empty() && decls.defs.is_empty() {
            let s = p.toks[p.pos].span.start;
            let f = p.formula()?;
            let e = p.toks[p.pos.saturating_sub(1)].span.end;
            (f, Span(s..e))
        } else {
            return p.fail("`Problem`");
        };
        let tactics = tactics(p)?;
        p.finish()?;
        let entry = Entry {
            kind: EntryKind::ArchiveEntry,
            name: String::new(),
            label: None,
            meta: Vec::new(),
            program_vars: decls.vars,
            definitions: decls.defs,
            shared_definitions: Vec::new(),
            problem,
            problem_span,
            exercise: None,
            tactics,
            span: Span(start..p.src.len()),
            source: source.clone(),
        };
        check_unique(p, &entry)?;
        check_depth(
            p,
            Some((&entry.problem, &entry.problem_span)),
            &entry.definitions,
        )?;
        return Ok(Archive {
            package: None,
            shared_definitions: Vec::new(),
            entries: vec![entry],
            source: source.clone(),
        });
    }
    if !decls.vars.is_empty() {
        let span = decls.vars[0].span.0.clone();
        return p.fatal(
            span,
            "top-level ProgramVariables are not allowed before archive entries (only shared Definitions)",
        );
    }
    let shared = decls.defs;
    check_unique_block(p, &shared)?;
    check_depth(p, None, &shared)?;
    let mut entries = Vec::new();
    while entry_kind(p.peek()).is_some() {
        let mut e = entry(p, source)?;
        e.shared_definitions = shared.clone();
        check_unique(p, &e)?;
        check_depth(p, Some((&e.problem, &e.problem_span)), &e.definitions)?;
        entries.push(e);
    }
    p.finish()?;
    Ok(Archive {
        package: None,
        shared_definitions: shared,
        entries,
        source: source.clone(),
    })
}

/// `package a.b` (the header of a library archive such as `kyx.math`).
fn package_header(p: &mut Parser) -> PResult<Option<String>> {
    if !(p.peek() == Tok::Ident && p.cur_text() == "package") {
        return Ok(None);
    }
    p.bump();
    let mut path = vec![p.ident()?];
    while p.eat(Tok::Dot) {
        path.push(p.ident()?);
    }
    Ok(Some(path.join(".")))
}

/// The first character of a span (errors about a whole, possibly huge, block point there).
fn start_of(span: &Range<usize>) -> Range<usize> {
    span.start..span.start + 1
}

/// No tree of the problem or the definitions may be deeper than
/// [`crate::parser::MAX_TREE_DEPTH`] (shared definitions are checked once, not per entry).
fn check_depth(p: &Parser, problem: Option<(&Formula, &Span)>, defs: &[Definition]) -> PResult<()> {
    use crate::ast::Node;
    if let Some((f, span)) = problem {
        crate::parser::check_tree_depth(Node::Formula(f))
            .or_else(|m| p.fatal(start_of(&span.0), m))?;
    }
    for d in defs {
        let node = match &d.body {
            Some(DefBody::Term(t)) => Node::Term(t),
            Some(DefBody::Formula(f)) => Node::Formula(f),
            Some(DefBody::Program(q) | DefBody::Implicit(q)) => Node::Program(q),
            None => continue,
        };
        crate::parser::check_tree_depth(node).or_else(|m| p.fatal(start_of(&d.span.0), m))?;
    }
    Ok(())
}

/// Names must be unique within one Definitions block (an import of a name and a definition of
/// the same name in one block included).
fn check_unique_block(p: &Parser, defs: &[Definition]) -> PResult<()> {
    let mut seen: std::collections::HashSet<&str> = std::collections::HashSet::new();
    for d in defs {
        if !seen.insert(d.name.as_str()) {
            let what = if d.imported {
                "imported, but the block also defines it"
            } else {
                "declared more than once in this Definitions block"
            };
            return p.fatal(d.span.0.clone(), format!("`{}` is {what}", d.name));
        }
    }
    Ok(())
}

/// Names must be unique within each block, and across ProgramVariables and the visible
/// definitions (the entry's own, and the shared ones it does not redefine).
fn check_unique(p: &Parser, e: &Entry) -> PResult<()> {
    check_unique_block(p, &e.definitions)?;
    let mut seen: std::collections::HashSet<&str> = std::collections::HashSet::new();
    let names = e
        .all_definitions()
        .map(|d| (d.name.as_str(), d.span.0.clone()))
        .chain(
            e.program_vars
                .iter()
                .map(|v| (v.name.as_str(), v.span.0.clone())),
        );
    for (n, span) in names {
        if !seen.insert(n) {
            return p.fatal(span, format!("`{n}` is declared more than once"));
        }
    }
    Ok(())
}

fn entry(p: &mut Parser, source: &SourceRef) -> PResult<Entry> {
    let start = p.toks[p.pos].span.start;
    let kind = entry_kind(p.peek()).expect("checked by caller");
    p.bump();
    let label = if p.peek() == Tok::Ident && p.peek_at(1) == Tok::Colon {
        let l = p.ident()?;
        p.bump();
        Some(l)
    } else {
        None
    };
    let name = string(p)?;
    let mut meta = metas(p)?;
    let mut decls = Decls {
        vars: Vec::new(),
        defs: Vec::new(),
    };
    // Metadata may also sit between the blocks, after the problem and between tactics.
    loop {
        blocks(p, &mut decls)?;
        let more = metas(p)?;
        if more.is_empty() {
            break;
        }
        meta.extend(more);
    }
    let (problem, problem_span, exercise) = if kind == EntryKind::Exercise && has_placeholder(p) {
        exercise_block(p)?
    } else {
        let (f, s) = problem_block(p)?;
        (f, s, None)
    };
    let mut tactics = Vec::new();
    loop {
        let t = self::tactics(p)?;
        let m = metas(p)?;
        if t.is_empty() && m.is_empty() {
            break;
        }
        tactics.extend(t);
        meta.extend(m);
    }
    let end_tok = p.expect(Tok::End)?;
    if p.peek() == Tok::Ident {
        let i = p.bump();
        let closing = p.text(i);
        if label.as_deref() != Some(closing) {
            let span = p.toks[i].span.clone();
            return p.fatal(
                span,
                match &label {
                    Some(l) => format!("entry label `{l}` closed by `End {closing}.`"),
                    None => format!("`End {closing}.` but the entry has no label"),
                },
            );
        }
    }
    let _ = end_tok;
    let dot = p.expect(Tok::Dot)?;
    Ok(Entry {
        kind,
        name,
        label,
        meta,
        program_vars: decls.vars,
        definitions: decls.defs,
        shared_definitions: Vec::new(),
        problem,
        problem_span,
        exercise,
        tactics,
        span: Span(start..p.toks[dot].span.end),
        source: source.clone(),
    })
}

/// The raw content of a string token (without the quotes).
fn string(p: &mut Parser) -> PResult<String> {
    let i = p.expect(Tok::Str)?;
    let t = p.text(i);
    Ok(t[1..t.len() - 1].to_string())
}

fn metas(p: &mut Parser) -> PResult<Vec<Meta>> {
    let mut out = Vec::new();
    while p.peek() == Tok::Ident && META_KEYS.contains(&p.cur_text()) {
        let key = p.ident()?;
        let value = string(p)?;
        p.expect(Tok::Dot)?;
        out.push(Meta { key, value });
    }
    Ok(out)
}

fn end_dot(p: &mut Parser) -> PResult<usize> {
    p.expect(Tok::End)?;
    let d = p.expect(Tok::Dot)?;
    Ok(p.toks[d].span.end)
}

fn blocks(p: &mut Parser, d: &mut Decls) -> PResult<()> {
    loop {
        match p.peek() {
            Tok::ProgramVariables => {
                p.bump();
                while p.peek() != Tok::End {
                    program_vars_line(p, &mut d.vars)?;
                }
                end_dot(p)?;
            }
            // `SharedDefinitions` is the older spelling of a top-level Definitions block.
            Tok::Definitions | Tok::Ident
                if p.peek() == Tok::Definitions || p.cur_text() == "SharedDefinitions" =>
            {
                p.bump();
                while p.peek() != Tok::End {
                    if p.peek() == Tok::Ident && p.cur_text() == "import" {
                        import(p, &mut d.defs)?;
                    } else {
                        definition(p, &mut d.defs)?;
                    }
                }
                end_dot(p)?;
            }
            _ => return Ok(()),
        }
    }
}

/// `import kyx.math.abs;`, `import kyx.math.{abs,min};` or `import kyx.math.*;`: the library's
/// definitions of those names (see [`crate::library`]). Importing a name twice in one block is
/// the same definition twice and kept once; an unknown package or name is an error.
fn import(p: &mut Parser, out: &mut Vec<Definition>) -> PResult<()> {
    let start = p.toks[p.pos].span.start;
    p.bump();
    let first = p.pos;
    let mut path = vec![p.ident()?];
    let mut names: Vec<(String, Range<usize>)> = Vec::new();
    let mut all = false;
    while p.eat(Tok::Dot) {
        match p.peek() {
            Tok::Star => {
                p.bump();
                all = true;
                break;
            }
            Tok::LBrace => {
                p.bump();
                loop {
                    let i = p.pos;
                    let n = p.ident()?;
                    names.push((n, p.toks[i].span.clone()));
                    if !p.eat(Tok::Comma) {
                        break;
                    }
                }
                p.expect(Tok::RBrace)?;
                break;
            }
            _ => path.push(p.ident()?),
        }
    }
    let path_end = p.toks[p.pos - 1].span.end;
    if !all && names.is_empty() {
        // `import a.b.name;`: the last component is the name.
        let i = p.pos - 1;
        let n = path.pop().expect("one component at least");
        names.push((n, p.toks[i].span.clone()));
    }
    let package = path.join(".");
    let package_span = p.toks[first].span.start..path_end;
    let semi = p.expect(Tok::Semi)?;
    let span = Span(start..p.toks[semi].span.end);
    if package != library::PACKAGE {
        return p.fatal(
            package_span,
            format!(
                "unknown library `{package}` (the library dlguard knows is `{}`)",
                library::PACKAGE
            ),
        );
    }
    // A symbol comes with the library symbols its meaning is written in (`pi` with `sin`).
    let mut push = |d: &'static Definition| {
        for dep in library::with_dependencies(d) {
            if !out.iter().any(|o| o.imported && o.name == dep.name) {
                let mut dep = dep.clone();
                dep.span = span.clone();
                out.push(dep);
            }
        }
    };
    if all {
        library::kyx_math().iter().for_each(&mut push);
        return Ok(());
    }
    for (n, nspan) in names {
        match library::lookup(&n) {
            Some(d) => push(d),
            None => {
                let known: Vec<&str> = library::kyx_math()
                    .iter()
                    .map(|d| d.name.as_str())
                    .collect();
                return p.fatal(
                    nspan,
                    format!(
                        "`{}` has no `{n}` (it defines {})",
                        library::PACKAGE,
                        known.join(", ")
                    ),
                );
            }
        }
    }
    Ok(())
}

/// Does the `Problem` block starting here hold an exercise placeholder?
fn has_placeholder(p: &Parser) -> bool {
    p.toks[p.pos..]
        .iter()
        .take_while(|t| t.tok != Tok::End)
        .any(|t| t.tok == Tok::Placeholder)
}

/// `Problem <text with __________> End.` of an exercise: kept as text.
fn exercise_block(p: &mut Parser) -> PResult<(Formula, Span, Option<String>)> {
    p.expect(Tok::Problem)?;
    let s = p.toks[p.pos].span.start;
    let mut e = s;
    while p.peek() != Tok::End && p.peek() != Tok::Eof {
        let i = p.bump();
        e = p.toks[i].span.end;
    }
    end_dot(p)?;
    let text = p.src[s..e].trim().to_string();
    Ok((Formula::True, Span(s..e), Some(text)))
}

fn problem_block(p: &mut Parser) -> PResult<(Formula, Span)> {
    p.expect(Tok::Problem)?;
    let s = p.toks[p.pos].span.start;
    let f = p.formula()?;
    let e = p.toks[p.pos - 1].span.end;
    end_dot(p)?;
    Ok((f, Span(s..e)))
}

fn tactics(p: &mut Parser) -> PResult<Vec<Tactic>> {
    let mut out = Vec::new();
    while p.peek() == Tok::Tactic {
        let kw = p.bump();
        let start = p.toks[kw].span.start;
        let name = if p.peek() == Tok::Str {
            Some(string(p)?)
        } else {
            None
        };
        let i = p.expect(Tok::TacticText)?;
        let text = p.text(i).to_string();
        let end = end_dot(p)?;
        out.push(Tactic {
            name,
            text,
            span: Span(start..end),
        });
    }
    Ok(out)
}
