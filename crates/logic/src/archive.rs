//! The `.kyx` archive level: entries, metadata, declarations, definitions, problems, tactics.
//!
//! Grammar (KeYmaera X `DLArchiveParser`, restated in the research notes A1):
//! `archive ::= shareddefs? entry+`, `entry ::= kind (label ":")? STRING meta* decls* problem
//! tactic* meta* "End" label? "."`. A file holding only declarations and a `Problem`, or only a
//! bare formula, is read as one unnamed `ArchiveEntry`.
//!
//! Byte spans are kept for entries, definitions, declarations, problems and tactics so that later
//! checks can point into the source. [`Span`] never takes part in equality, so trees parsed from
//! differently formatted sources compare equal.

use crate::ast::{Formula, Program, Term};
use crate::diag::Diagnostic;
use crate::lexer::Tok;
use crate::parser::{PResult, Parser};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::Arc;

/// A byte range into the source. Equality ignores it (any two spans are equal).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Span(pub Range<usize>);

impl PartialEq for Span {
    fn eq(&self, _: &Span) -> bool {
        true
    }
}
impl Eq for Span {}

/// The file name and full text an archive was parsed from (for diagnostics after parsing).
/// Equality ignores it, like [`Span`].
#[derive(Clone, Debug, Default)]
pub struct SourceRef(pub Arc<(String, String)>);

impl SourceRef {
    pub fn new(file: &str, text: &str) -> Self {
        SourceRef(Arc::new((file.to_string(), text.to_string())))
    }
    pub fn file(&self) -> &str {
        &self.0 .0
    }
    pub fn text(&self) -> &str {
        &self.0 .1
    }
    /// A diagnostic pointing at `span` of this source.
    pub fn diag(&self, span: Range<usize>, msg: impl Into<String>) -> Diagnostic {
        Diagnostic::new(self.file(), self.text(), span, msg)
    }
}

impl PartialEq for SourceRef {
    fn eq(&self, _: &SourceRef) -> bool {
        true
    }
}
impl Eq for SourceRef {}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum EntryKind {
    ArchiveEntry,
    Lemma,
    Theorem,
    Exercise,
}

impl EntryKind {
    pub fn keyword(self) -> &'static str {
        match self {
            EntryKind::ArchiveEntry => "ArchiveEntry",
            EntryKind::Lemma => "Lemma",
            EntryKind::Theorem => "Theorem",
            EntryKind::Exercise => "Exercise",
        }
    }
}

/// Sorts of declared symbols. `HG` (hybrid games) is read as `HP`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Sort {
    Real,
    Bool,
    Program,
}

impl Sort {
    pub fn keyword(self) -> &'static str {
        match self {
            Sort::Real => "Real",
            Sort::Bool => "Bool",
            Sort::Program => "HP",
        }
    }
}

/// A metadata item such as `Description "...".` (the value is the raw string content).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Meta {
    pub key: String,
    pub value: String,
}

pub const META_KEYS: [&str; 7] = [
    "Description",
    "Title",
    "Link",
    "Author",
    "See",
    "Illustration",
    "Citation",
];

/// A `ProgramVariables` declaration `Real x;`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct VarDecl {
    pub sort: Sort,
    pub name: String,
    pub span: Span,
}

/// A parameter `Real x` (or an unnamed `Real`, referred to by the dot terms `.` / `._i`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Param {
    pub sort: Sort,
    pub name: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DefBody {
    /// `Real f(Real x) = e;`
    Term(Term),
    /// `Bool p(Real x) <-> F;`
    Formula(Formula),
    /// `HP a ::= { ... };`
    Program(Program),
    /// `implicit Real f(Real t) = {program};`: a function characterised by an ODE (kept, not expanded).
    Implicit(Program),
}

/// One symbol of a `Definitions` block (declaration or definition).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Definition {
    pub sort: Sort,
    pub name: String,
    /// `None` without parentheses (`Real A;`), `Some(vec![])` for `Real A();`.
    pub params: Option<Vec<Param>>,
    /// The interpretation `<<F>>` of an interpreted symbol.
    pub interpretation: Option<Formula>,
    pub body: Option<DefBody>,
    /// The whole definition in the source.
    pub span: Span,
    /// Brought in by `import kyx.math...;` (its content is the library's, see
    /// [`crate::library`]); printed back as an import.
    #[serde(default)]
    pub imported: bool,
}

impl Definition {
    pub fn arity(&self) -> usize {
        self.params.as_ref().map_or(0, |p| p.len())
    }
}

/// A `Tactic "name" ... End.` block, kept as opaque (trimmed) text.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tactic {
    pub name: Option<String>,
    pub text: String,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Entry {
    pub kind: EntryKind,
    pub name: String,
    /// The `id` of `ArchiveEntry id: "name"`.
    pub label: Option<String>,
    pub meta: Vec<Meta>,
    pub program_vars: Vec<VarDecl>,
    /// The entry's own definitions (the archive's shared ones are in `shared_definitions`).
    pub definitions: Vec<Definition>,
    /// A copy of the archive's top-level `Definitions`, visible in this entry.
    #[serde(skip)]
    pub shared_definitions: Vec<Definition>,
    pub problem: Formula,
    pub problem_span: Span,
    /// An `Exercise` whose Problem still has `__________` placeholders: its text as written
    /// (the `problem` is then `true` and stands for nothing). Such an entry is reported as an
    /// exercise, not checked or proved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exercise: Option<String>,
    pub tactics: Vec<Tactic>,
    pub span: Span,
    #[serde(skip)]
    pub source: SourceRef,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Archive {
    /// The `package a.b` header of a library archive (such as `kyx.math` itself).
    #[serde(default)]
    pub package: Option<String>,
    pub shared_definitions: Vec<Definition>,
    pub entries: Vec<Entry>,
    #[serde(skip)]
    pub source: SourceRef,
}

impl Entry {
    /// All definitions visible in the entry: the shared ones that the entry does not redefine,
    /// then the entry's own. As in KeYmaera X's archive parser, an entry's definition of a name
    /// takes precedence over a shared definition of the same name.
    pub fn all_definitions(&self) -> impl Iterator<Item = &Definition> {
        self.shared_definitions
            .iter()
            .filter(|s| !self.definitions.iter().any(|d| d.name == s.name))
            .chain(self.definitions.iter())
    }

    /// Looks up a definition (shared or local) by name.
    pub fn definition(&self, name: &str) -> Option<&Definition> {
        self.all_definitions().find(|d| d.name == name)
    }

    /// Looks up a predicate definition `Bool name(...) <-> F;`.
    pub fn predicate(&self, name: &str) -> Option<&Definition> {
        self.definition(name)
            .filter(|d| d.sort == Sort::Bool && matches!(d.body, Some(DefBody::Formula(_))))
    }

    /// Does the entry declare `name` in `ProgramVariables`?
    pub fn is_program_var(&self, name: &str) -> bool {
        self.program_vars.iter().any(|v| v.name == name)
    }
}

// ----- parsing -------------------------------------------------------------------------------

/// Which archive syntax a reader expects.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Syntax {
    /// The current syntax, or the legacy KeYmaera X 4 one where the current parser fails on a
    /// file that has legacy block headers (`Problem.`, `ProgramVariables.`).
    #[default]
    Auto,
    Current,
    Legacy,
}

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
    use crate::symbols::{formula_symbols, program_symbols, term_symbols, Symbol};
    let mut syms = std::collections::BTreeSet::new();
    formula_symbols(&e.problem, &mut syms);
    for d in e.all_definitions() {
        match &d.body {
            Some(DefBody::Term(t)) => term_symbols(t, &mut syms),
            Some(DefBody::Formula(f)) => formula_symbols(f, &mut syms),
            Some(DefBody::Program(p) | DefBody::Implicit(p)) => program_symbols(p, &mut syms),
            None => {}
        }
    }
    for b in crate::library::LEGACY_BUILTINS {
        let used = syms
            .iter()
            .any(|s| matches!(s, Symbol::Func(n, k) if n == b && *k > 0));
        let declared = e.definition(b).is_some() || e.is_program_var(b);
        if used && !declared {
            if let Some(d) = crate::library::lookup(b) {
                e.definitions.push(d.clone());
            }
        }
    }
}

pub(crate) fn entry_kind(t: Tok) -> Option<EntryKind> {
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
                    definition(p, &mut d.defs)?;
                }
                end_dot(p)?;
            }
            _ => return Ok(()),
        }
    }
}

fn sort(p: &mut Parser) -> PResult<Sort> {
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

fn program_vars_line(p: &mut Parser, out: &mut Vec<VarDecl>) -> PResult<()> {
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
    if package != crate::library::PACKAGE {
        return p.fatal(
            package_span,
            format!(
                "unknown library `{package}` (the library dlguard knows is `{}`)",
                crate::library::PACKAGE
            ),
        );
    }
    // A symbol comes with the library symbols its meaning is written in (`pi` with `sin`).
    let mut push = |d: &'static Definition| {
        for dep in crate::library::with_dependencies(d) {
            if !out.iter().any(|o| o.imported && o.name == dep.name) {
                let mut dep = dep.clone();
                dep.span = span.clone();
                out.push(dep);
            }
        }
    };
    if all {
        crate::library::kyx_math().iter().for_each(&mut push);
        return Ok(());
    }
    for (n, nspan) in names {
        match crate::library::lookup(&n) {
            Some(d) => push(d),
            None => {
                let known: Vec<&str> = crate::library::kyx_math()
                    .iter()
                    .map(|d| d.name.as_str())
                    .collect();
                return p.fatal(
                    nspan,
                    format!(
                        "`{}` has no `{n}` (it defines {})",
                        crate::library::PACKAGE,
                        known.join(", ")
                    ),
                );
            }
        }
    }
    Ok(())
}

fn definition(p: &mut Parser, out: &mut Vec<Definition>) -> PResult<()> {
    if p.peek() == Tok::Ident && p.cur_text() == "import" {
        return import(p, out);
    }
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
