//! A checked NCubeV specification: formula with `fixed` substituted, inputs and outputs.

use super::{parse_fixed, parse_formula, parse_mapping, FixedEntry, MappingEntry, Role};
use crate::ast::{Formula, Rational, Term};
use crate::diag::{line_col, Diagnostic};
use crate::eval::eval_term_exact;
use crate::poly::{PolyError, RatFn};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt;
use std::ops::Range;

/// Substituted terms larger than this (in nodes) are rejected: chained `fixed` definitions can
/// grow exponentially.
const MAX_TERM_NODES: u64 = 1_000_000;

/// Fixed values nested deeper than this after substitution are rejected, and so are formula
/// terms deeper than twice this: later passes recurse over the trees (realistic depth: < 20).
const MAX_TERM_DEPTH: u64 = 200;

/// A located warning (the specification is still usable).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Warning {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: warning: {}",
            self.file, self.line, self.column, self.message
        )
    }
}

/// An NCubeV specification after substitution of `fixed` and checking of `mapping`.
#[derive(Clone, Debug)]
pub struct Spec {
    /// The formula with every fixed name replaced (transitively) by its value.
    pub formula: Formula,
    /// The formula as written.
    pub parsed: Formula,
    /// NN inputs, by position (index 0 is `(Input, 1)`).
    pub inputs: Vec<String>,
    /// NN outputs, by position.
    pub outputs: Vec<String>,
    /// Fixed names whose value is a constant, in file order, with their exact value.
    pub constants: Vec<(String, Rational)>,
    /// Fixed names defined by an expression over other variables, fully substituted.
    pub definitions: Vec<(String, Term)>,
    pub warnings: Vec<Warning>,
}

/// A file name and its contents.
#[derive(Clone, Copy, Debug)]
pub struct Source<'a> {
    pub name: &'a str,
    pub text: &'a str,
}

impl Spec {
    /// Parses and checks the three files.
    pub fn load(formula: Source, fixed: Source, mapping: Source) -> Result<Spec, Diagnostic> {
        let parsed = parse_formula(formula.name, formula.text)?;
        let fixed_entries = parse_fixed(fixed.name, fixed.text)?;
        let mapping_entries = parse_mapping(mapping.name, mapping.text)?;
        let fdiag =
            |span: Range<usize>, msg: String| Diagnostic::new(fixed.name, fixed.text, span, msg);
        let mdiag = |span: Range<usize>, msg: String| {
            Diagnostic::new(mapping.name, mapping.text, span, msg)
        };

        // A network variable cannot be fixed: fixing an output would replace what the network
        // computes by a constant (and could turn an unsafe network "safe").
        for e in &fixed_entries {
            if let Some(m) = mapping_entries.iter().find(|m| m.name == e.name) {
                let (line, _) = line_col(mapping.text, m.span.start);
                let role = match m.role {
                    Role::Input => "input",
                    Role::Output => "output",
                };
                return Err(fdiag(
                    e.name_span.clone(),
                    format!(
                        "`{}` is a network {role} ({}, line {line}) and cannot be fixed",
                        e.name, mapping.name
                    ),
                ));
            }
        }
        let resolved = resolve_fixed(&fixed_entries, fixed.text, &fdiag)?;
        let mut warnings = Vec::new();
        let mut constants = Vec::new();
        let mut definitions = Vec::new();
        for (e, value) in fixed_entries.iter().zip(&resolved) {
            if term_vars(value).is_empty() {
                let none = |_: &str| -> Option<Rational> { None };
                let v = eval_term_exact(value, &none).map_err(|err| {
                    fdiag(
                        e.value_span.clone(),
                        format!("the value of `{}`: {err}", e.name),
                    )
                })?;
                constants.push((e.name.clone(), v));
            } else {
                definitions.push((e.name.clone(), value.clone()));
            }
        }
        let by_name: HashMap<&str, &Term> = fixed_entries
            .iter()
            .zip(&resolved)
            .map(|(e, t)| (e.name.as_str(), t))
            .collect();
        check_size(&parsed.formula, &by_name).map_err(|n| {
            Diagnostic::new(
                formula.name,
                formula.text,
                0..0,
                format!("the formula grows beyond {n} nodes after substituting `fixed`"),
            )
        })?;
        let depths: HashMap<&str, u64> = by_name
            .iter()
            .map(|(k, t)| (*k, term_depth_after(t, &HashMap::new())))
            .collect();
        let mut deepest: Option<(u64, Range<usize>)> = None;
        let mut atom_index = 0;
        for_each_atom(&parsed.formula, &mut |_, l, r| {
            let d = term_depth_after(l, &depths).max(term_depth_after(r, &depths));
            if d > 2 * MAX_TERM_DEPTH && deepest.is_none() {
                let span = parsed.atom_spans.get(atom_index).cloned().unwrap_or(0..0);
                deepest = Some((d, span));
            }
            atom_index += 1;
        });
        if let Some((d, span)) = deepest {
            return Err(Diagnostic::new(
                formula.name,
                formula.text,
                span,
                format!(
                    "this atom is nested {d} levels deep after substituting `fixed` (limit {})",
                    2 * MAX_TERM_DEPTH
                ),
            ));
        }
        let substituted = substitute_formula(&parsed.formula, &by_name);

        // Fixed names that nothing refers to.
        let used: BTreeSet<&str> = parsed
            .occurrences
            .iter()
            .chain(fixed_entries.iter().flat_map(|e| e.occurrences.iter()))
            .map(|(n, _)| n.as_str())
            .collect();
        for e in &fixed_entries {
            if !used.contains(e.name.as_str()) {
                warnings.push(warning(
                    fixed.name,
                    fixed.text,
                    e.name_span.start,
                    format!("fixed `{}` does not occur in the formula", e.name),
                ));
            }
        }

        let (inputs, outputs) = check_mapping(&mapping_entries, &mdiag)?;

        // Every variable left after substitution must be mapped.
        let free = term_vars_formula(&substituted);
        let mapped: HashMap<&str, &MappingEntry> = mapping_entries
            .iter()
            .map(|m| (m.name.as_str(), m))
            .collect();
        for v in &free {
            if mapped.contains_key(v.as_str()) {
                continue;
            }
            let msg = format!("`{v}` is neither fixed nor mapped to an NN input or output");
            let in_formula = parsed.occurrences.iter().find(|(n, _)| n == v);
            if let Some((_, span)) = in_formula {
                return Err(
                    Diagnostic::new(formula.name, formula.text, span.clone(), msg)
                        .with_label("not in the mapping file"),
                );
            }
            let in_fixed = fixed_entries
                .iter()
                .flat_map(|e| e.occurrences.iter())
                .find(|(n, _)| n == v);
            let span = in_fixed.map(|(_, s)| s.clone()).unwrap_or(0..0);
            return Err(fdiag(span, msg).with_label("not in the mapping file"));
        }
        for m in &mapping_entries {
            if !free.contains(&m.name) {
                warnings.push(warning(
                    mapping.name,
                    mapping.text,
                    m.span.start,
                    format!(
                        "mapped variable `{}` does not occur in the formula after substitution",
                        m.name
                    ),
                ));
            }
        }

        Ok(Spec {
            formula: substituted,
            parsed: parsed.formula,
            inputs,
            outputs,
            constants,
            definitions,
            warnings,
        })
    }

    /// The role and 1-based position of a mapped variable.
    pub fn position(&self, name: &str) -> Option<(Role, usize)> {
        if let Some(i) = self.inputs.iter().position(|n| n == name) {
            return Some((Role::Input, i + 1));
        }
        self.outputs
            .iter()
            .position(|n| n == name)
            .map(|j| (Role::Output, j + 1))
    }

    /// The number of comparison atoms in the substituted formula.
    pub fn atom_count(&self) -> usize {
        let mut n = 0;
        for_each_atom(&self.formula, &mut |_, _, _| n += 1);
        n
    }

    /// Every atom `l ~ r` as the rational function `l - r` (with its comparison).
    pub fn atom_polynomials(&self) -> Result<Vec<(crate::ast::CmpOp, RatFn)>, PolyError> {
        let mut out = Vec::new();
        let mut err = None;
        for_each_atom(&self.formula, &mut |op, l, r| {
            if err.is_some() {
                return;
            }
            match RatFn::from_term(l).and_then(|a| Ok(a - RatFn::from_term(r)?)) {
                Ok(f) => out.push((op, f)),
                Err(e) => err = Some(e),
            }
        });
        match err {
            Some(e) => Err(e),
            None => Ok(out),
        }
    }

    /// The largest total degree of an atom's numerator or denominator.
    pub fn max_degree(&self) -> Result<u32, PolyError> {
        Ok(self
            .atom_polynomials()?
            .iter()
            .map(|(_, f)| f.num.degree().max(f.den.degree()))
            .max()
            .unwrap_or(0))
    }
}

fn warning(file: &str, src: &str, pos: usize, message: String) -> Warning {
    let (line, column) = line_col(src, pos);
    Warning {
        file: file.to_string(),
        line,
        column,
        message,
    }
}

/// Resolves every fixed entry to a term without fixed names, in file order. Detects duplicate
/// names and cycles (Kahn's algorithm, so no recursion on long chains).
fn resolve_fixed(
    entries: &[FixedEntry],
    src: &str,
    diag: &dyn Fn(Range<usize>, String) -> Diagnostic,
) -> Result<Vec<Term>, Diagnostic> {
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (i, e) in entries.iter().enumerate() {
        if let Some(&first) = index.get(e.name.as_str()) {
            let (line, _) = line_col(src, entries[first].name_span.start);
            return Err(diag(
                e.name_span.clone(),
                format!("`{}` is fixed twice (first on line {line})", e.name),
            ));
        }
        index.insert(&e.name, i);
    }
    // deps[i]: the fixed entries entry i refers to.
    let deps: Vec<BTreeSet<usize>> = entries
        .iter()
        .map(|e| {
            e.occurrences
                .iter()
                .filter_map(|(n, _)| index.get(n.as_str()).copied())
                .collect()
        })
        .collect();
    let mut remaining: Vec<usize> = deps.iter().map(BTreeSet::len).collect();
    let mut users: Vec<Vec<usize>> = vec![Vec::new(); entries.len()];
    for (i, d) in deps.iter().enumerate() {
        for &j in d {
            users[j].push(i);
        }
    }
    let mut ready: Vec<usize> = (0..entries.len()).filter(|&i| remaining[i] == 0).collect();
    let mut order = Vec::new();
    while let Some(i) = ready.pop() {
        order.push(i);
        for &u in &users[i] {
            remaining[u] -= 1;
            if remaining[u] == 0 {
                ready.push(u);
            }
        }
    }
    if order.len() < entries.len() {
        // Every unresolved entry depends on another unresolved one: walk until a repeat.
        let start = (0..entries.len()).find(|&i| remaining[i] > 0).unwrap_or(0);
        let mut path = vec![start];
        let mut cur = start;
        loop {
            let next = deps[cur]
                .iter()
                .copied()
                .find(|&j| remaining[j] > 0)
                .unwrap_or(cur);
            if let Some(k) = path.iter().position(|&p| p == next) {
                let cycle: Vec<&str> = path[k..]
                    .iter()
                    .chain(std::iter::once(&next))
                    .map(|&i| entries[i].name.as_str())
                    .collect();
                let first = &entries[path[k]];
                let succ = path.get(k + 1).copied().unwrap_or(next);
                let span = first
                    .occurrences
                    .iter()
                    .find(|(n, _)| *n == entries[succ].name)
                    .map(|(_, s)| s.clone())
                    .unwrap_or_else(|| first.value_span.clone());
                return Err(diag(
                    span,
                    format!("cyclic definitions in `fixed`: {}", cycle.join(" -> ")),
                ));
            }
            path.push(next);
            cur = next;
        }
    }
    let mut resolved: Vec<Option<Term>> = vec![None; entries.len()];
    let mut sizes: Vec<u64> = vec![0; entries.len()];
    let mut depths: Vec<u64> = vec![0; entries.len()];
    for &i in &order {
        let map: HashMap<&str, &Term> = deps[i]
            .iter()
            .filter_map(|&j| resolved[j].as_ref().map(|t| (entries[j].name.as_str(), t)))
            .collect();
        let size_map: HashMap<&str, u64> = deps[i]
            .iter()
            .map(|&j| (entries[j].name.as_str(), sizes[j]))
            .collect();
        let size = term_size_after(&entries[i].value, &size_map);
        let depth_map: HashMap<&str, u64> = deps[i]
            .iter()
            .map(|&j| (entries[j].name.as_str(), depths[j]))
            .collect();
        let depth = term_depth_after(&entries[i].value, &depth_map);
        if depth > MAX_TERM_DEPTH {
            return Err(diag(
                entries[i].value_span.clone(),
                format!(
                    "`{}` is nested more than {MAX_TERM_DEPTH} levels deep after substitution",
                    entries[i].name
                ),
            ));
        }
        depths[i] = depth;
        if size > MAX_TERM_NODES {
            return Err(diag(
                entries[i].value_span.clone(),
                format!(
                    "`{}` grows beyond {MAX_TERM_NODES} nodes after substitution",
                    entries[i].name
                ),
            ));
        }
        sizes[i] = size;
        resolved[i] = Some(substitute_term(&entries[i].value, &map));
    }
    Ok(resolved
        .into_iter()
        .map(|t| t.unwrap_or(Term::int(0)))
        .collect())
}

/// Checks indices (unique, contiguous from 1) and names (unique); returns inputs and outputs
/// ordered by position.
fn check_mapping(
    entries: &[MappingEntry],
    diag: &dyn Fn(Range<usize>, String) -> Diagnostic,
) -> Result<(Vec<String>, Vec<String>), Diagnostic> {
    let mut names: HashMap<&str, &MappingEntry> = HashMap::new();
    let mut slots: BTreeMap<(Role, usize), &MappingEntry> = BTreeMap::new();
    for m in entries {
        if names.insert(&m.name, m).is_some() {
            return Err(diag(
                m.span.clone(),
                format!("`{}` is mapped twice", m.name),
            ));
        }
        if let Some(other) = slots.insert((m.role, m.index), m) {
            return Err(diag(
                m.span.clone(),
                format!(
                    "{:?} {} is mapped to both `{}` and `{}`",
                    m.role, m.index, other.name, m.name
                ),
            ));
        }
    }
    let mut lists = (Vec::new(), Vec::new());
    for role in [Role::Input, Role::Output] {
        let list = if role == Role::Input {
            &mut lists.0
        } else {
            &mut lists.1
        };
        for ((r, i), m) in slots.range((role, 0)..=(role, usize::MAX)) {
            debug_assert_eq!(*r, role);
            if *i != list.len() + 1 {
                return Err(diag(
                    m.span.clone(),
                    format!(
                        "{role:?} positions must be 1, 2, ... without gaps: {role:?} {} is missing",
                        list.len() + 1
                    ),
                ));
            }
            list.push(m.name.clone());
        }
    }
    Ok(lists)
}

/// Variables (and nullary constants, by [`crate::symbols::Symbol::key`]; NCubeV files have
/// none) in first-occurrence order.
fn term_vars(t: &Term) -> Vec<String> {
    let mut out = Vec::new();
    crate::symbols::arith_keys_in_order(t, &mut out);
    out
}

fn term_vars_formula(f: &Formula) -> Vec<String> {
    let mut out = Vec::new();
    for_each_atom(f, &mut |_, l, r| {
        crate::symbols::arith_keys_in_order(l, &mut out);
        crate::symbols::arith_keys_in_order(r, &mut out);
    });
    out
}

/// Visits the comparison atoms of a propositional formula (the only kind NCubeV files have).
fn for_each_atom(f: &Formula, visit: &mut dyn FnMut(crate::ast::CmpOp, &Term, &Term)) {
    match f {
        Formula::Cmp(op, l, r) => visit(*op, l, r),
        Formula::Not(a) | Formula::Forall(_, a) | Formula::Exists(_, a) => for_each_atom(a, visit),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            for_each_atom(a, visit);
            for_each_atom(b, visit);
        }
        _ => {}
    }
}

fn substitute_term(t: &Term, map: &HashMap<&str, &Term>) -> Term {
    t.rewrite(&mut |t| match t {
        Term::Var(x) => map.get(x.as_str()).map(|v| (*v).clone()),
        _ => None,
    })
}

fn substitute_formula(f: &Formula, map: &HashMap<&str, &Term>) -> Formula {
    let b = |g: &Formula| Box::new(substitute_formula(g, map));
    match f {
        Formula::Cmp(op, l, r) => {
            Formula::Cmp(*op, substitute_term(l, map), substitute_term(r, map))
        }
        Formula::Not(a) => Formula::Not(b(a)),
        Formula::And(x, y) => Formula::And(b(x), b(y)),
        Formula::Or(x, y) => Formula::Or(b(x), b(y)),
        Formula::Imply(x, y) => Formula::Imply(b(x), b(y)),
        Formula::Equiv(x, y) => Formula::Equiv(b(x), b(y)),
        _ => f.clone(),
    }
}

/// The node count of `t` after replacing each name in `sizes` by a term of that many nodes.
fn term_size_after(t: &Term, sizes: &HashMap<&str, u64>) -> u64 {
    match t {
        Term::Var(x) => sizes.get(x.as_str()).copied().unwrap_or(1),
        Term::Neg(a) => 1u64.saturating_add(term_size_after(a, sizes)),
        Term::Add(x, y) | Term::Sub(x, y) | Term::Mul(x, y) | Term::Div(x, y) | Term::Pow(x, y) => {
            1u64.saturating_add(term_size_after(x, sizes))
                .saturating_add(term_size_after(y, sizes))
        }
        _ => 1,
    }
}

/// The depth of `t` after replacing each name in `depths` by a term of that depth.
fn term_depth_after(t: &Term, depths: &HashMap<&str, u64>) -> u64 {
    match t {
        Term::Var(x) => depths.get(x.as_str()).copied().unwrap_or(1),
        Term::Neg(a) => 1 + term_depth_after(a, depths),
        Term::Add(x, y) | Term::Sub(x, y) | Term::Mul(x, y) | Term::Div(x, y) | Term::Pow(x, y) => {
            1 + term_depth_after(x, depths).max(term_depth_after(y, depths))
        }
        _ => 1,
    }
}

/// Fails with the limit if substituting into the formula would exceed [`MAX_TERM_NODES`].
fn check_size(f: &Formula, map: &HashMap<&str, &Term>) -> Result<(), u64> {
    let sizes: HashMap<&str, u64> = map
        .iter()
        .map(|(k, t)| (*k, term_size_after(t, &HashMap::new())))
        .collect();
    let mut total: u64 = 0;
    for_each_atom(f, &mut |_, l, r| {
        total = total
            .saturating_add(term_size_after(l, &sizes))
            .saturating_add(term_size_after(r, &sizes));
    });
    if total > MAX_TERM_NODES.saturating_mul(10) {
        Err(MAX_TERM_NODES * 10)
    } else {
        Ok(())
    }
}
