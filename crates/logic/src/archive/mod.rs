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
use serde::{Deserialize, Serialize};

mod declarations;
pub mod library;
mod read;

use crate::symbols::{formula_symbols, program_symbols, term_symbols, Symbol};
pub use read::{parse_archive, parse_archive_current, parse_archive_legacy, read_archive};
use std::collections::BTreeSet;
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
    /// [`library`]); printed back as an import.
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

impl Definition {
    /// Adds the symbols the definition's body mentions (not its interpretation) to `out`.
    pub fn body_symbols(&self, out: &mut BTreeSet<Symbol>) {
        match &self.body {
            Some(DefBody::Term(t)) => term_symbols(t, out),
            Some(DefBody::Formula(f)) => formula_symbols(f, out),
            Some(DefBody::Program(p) | DefBody::Implicit(p)) => program_symbols(p, out),
            None => {}
        }
    }
}

impl Entry {
    /// Every name the entry declares or defines: program variables, definitions (shared ones
    /// included) and their named parameters. Fresh names avoid these too, so that a name a tool
    /// invents never reads like one of the user's.
    pub fn declared_names(&self) -> BTreeSet<String> {
        let mut out: BTreeSet<String> = self.program_vars.iter().map(|v| v.name.clone()).collect();
        for d in self.all_definitions() {
            out.insert(d.name.clone());
            out.extend(d.params.iter().flatten().filter_map(|p| p.name.clone()));
            let mut syms = BTreeSet::new();
            d.body_symbols(&mut syms);
            if let Some(i) = &d.interpretation {
                formula_symbols(i, &mut syms);
            }
            out.extend(syms.into_iter().map(|s| s.name().to_string()));
        }
        out
    }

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
