//! The workspace's shape, checked: no import circles between the modules of any crate, and no
//! source file so long that nobody can hold it in their head.
//!
//! A module `a` depends on `b` when its code (not its comments, not its `#[cfg(test)]` tail)
//! names a path into `b`: `crate::b::..`, `super::b` or `use crate::{b, ..}`. A dependency of
//! `a::x` on `b::y` is a dependency of `a` on `b` at the level where the two paths part, so a
//! circle between two folders is found as well as one between two files. A module may use its
//! parent's items and a parent its children's (that is how a folder module is built); every
//! other circle is reported with the lines that close it.

mod common;

use common::repo;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Longer files are a sign that a module holds more than one concept (issue 19).
const MAX_LINES: usize = 1000;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a source file (`src/a/mod.rs` and `src/a.rs` are `a`; `lib.rs` the root).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|l| l == "mod") {
        parts.pop();
    }
    if parts.len() == 1 && (parts[0] == "lib" || parts[0] == "main") {
        parts.clear();
    }
    parts
}

/// The code of a file without comments and without its `#[cfg(test)]` items (unit tests may
/// reach anywhere in their crate): the item after the attribute is skipped to its closing brace.
fn code_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    // Some(depth) while inside a test item: braces seen so far (None before its first brace).
    let mut skipping: Option<Option<i64>> = None;
    for (i, line) in text.lines().enumerate() {
        let code = match line.find("//") {
            Some(k) => &line[..k],
            None => line,
        };
        let mut code = code;
        if skipping.is_none() {
            if let Some(rest) = code.trim_start().strip_prefix("#[cfg(test)]") {
                skipping = Some(None);
                code = rest; // the item may start on the attribute's line
                if code.trim().is_empty() {
                    continue;
                }
            }
        }
        if let Some(depth) = skipping {
            let opens = code.matches('{').count() as i64;
            let closes = code.matches('}').count() as i64;
            let d = depth.unwrap_or(0) + opens - closes;
            let started = depth.is_some() || opens > 0;
            skipping = if started && d <= 0 {
                None
            } else if started {
                Some(Some(d))
            } else if code.trim_end().ends_with(';') {
                None // `#[cfg(test)] mod tests;` or a one-line item
            } else {
                Some(None)
            };
            continue;
        }
        out.push((i + 1, code.to_string()));
    }
    out
}

fn is_ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The module paths a line of code names, relative to the crate root (`crate::a::b` gives
/// `[a, b]`, `super::c` in module `m::n` gives `[m, c]`, `crate::{a::x, b}` gives both).
fn named_paths(module: &[String], code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let text = code;
    for (start, prefix) in [("crate::", 0usize), ("super::", 1), ("self::", 2)] {
        let mut from = 0;
        while let Some(k) = text[from..].find(start) {
            let at = from + k;
            from = at + start.len();
            if at > 0 && text[..at].chars().last().is_some_and(is_ident_char) {
                continue;
            }
            let mut base: Vec<String> = match prefix {
                0 => Vec::new(),
                2 => module.to_vec(),
                _ => module[..module.len().saturating_sub(1)].to_vec(),
            };
            let mut rest = &text[from..];
            while prefix == 1 && rest.starts_with("super::") {
                base.pop();
                rest = &rest["super::".len()..];
            }
            if let Some(group) = rest.strip_prefix('{') {
                let inner = group.split('}').next().unwrap_or("");
                for item in inner.split(',') {
                    let mut p = base.clone();
                    p.extend(path_segments(item.trim()));
                    out.push(p);
                }
            } else {
                let mut p = base;
                p.extend(path_segments(rest));
                out.push(p);
            }
        }
    }
    out
}

fn path_segments(s: &str) -> Vec<String> {
    let mut segs = Vec::new();
    let mut rest = s;
    loop {
        let n: String = rest.chars().take_while(|c| is_ident_char(*c)).collect();
        if n.is_empty() {
            break;
        }
        rest = &rest[n.len()..];
        segs.push(n);
        match rest.strip_prefix("::") {
            Some(r) if !r.starts_with('{') => rest = r,
            _ => break,
        }
    }
    segs
}

/// One crate's module graph: lifted edges between sibling modules, each with a witness line.
struct Graph {
    edges: BTreeMap<Vec<String>, BTreeMap<Vec<String>, String>>,
}

fn crate_graph(src: &Path) -> Graph {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeMap<Vec<String>, PathBuf> = files
        .iter()
        .map(|f| (module_of(src, f), f.clone()))
        .collect();
    let mut edges: BTreeMap<Vec<String>, BTreeMap<Vec<String>, String>> = BTreeMap::new();
    for (m, file) in &modules {
        let text = std::fs::read_to_string(file).unwrap();
        for (line_no, code) in code_lines(&text) {
            for p in named_paths(m, &code) {
                // The longest prefix of the path that is a module of the crate.
                let Some(target) = (0..=p.len())
                    .rev()
                    .map(|k| p[..k].to_vec())
                    .find(|c| modules.contains_key(c))
                else {
                    continue;
                };
                let common = m.iter().zip(&target).take_while(|(a, b)| a == b).count();
                if common == m.len() || common == target.len() {
                    continue; // parent and child
                }
                let from = m[..=common].to_vec();
                let to = target[..=common].to_vec();
                let witness = format!("{}:{line_no}: {}", file.display(), code.trim());
                edges.entry(from).or_default().entry(to).or_insert(witness);
            }
        }
    }
    Graph { edges }
}

/// The strongly connected components with more than one module (Tarjan).
fn circles(g: &Graph) -> Vec<Vec<Vec<String>>> {
    struct State<'a> {
        g: &'a Graph,
        index: BTreeMap<&'a Vec<String>, usize>,
        low: BTreeMap<&'a Vec<String>, usize>,
        stack: Vec<&'a Vec<String>>,
        on_stack: BTreeSet<&'a Vec<String>>,
        out: Vec<Vec<Vec<String>>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a Vec<String>) {
        let i = s.index.len();
        s.index.insert(v, i);
        s.low.insert(v, i);
        s.stack.push(v);
        s.on_stack.insert(v);
        if let Some(next) = s.g.edges.get(v) {
            for w in next.keys() {
                if !s.index.contains_key(w) {
                    visit(s, w);
                    let lw = s.low[w];
                    let lv = s.low.get_mut(v).unwrap();
                    *lv = (*lv).min(lw);
                } else if s.on_stack.contains(w) {
                    let iw = s.index[w];
                    let lv = s.low.get_mut(v).unwrap();
                    *lv = (*lv).min(iw);
                }
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on_stack.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s = State {
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    let nodes: BTreeSet<&Vec<String>> = g
        .edges
        .iter()
        .flat_map(|(a, next)| std::iter::once(a).chain(next.keys()))
        .collect();
    for v in nodes {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

fn crates() -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(repo().join("crates"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("src").is_dir())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                p.join("src"),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn no_crate_has_an_import_circle() {
    let mut report = String::new();
    for (name, src) in crates() {
        let g = crate_graph(&src);
        for comp in circles(&g) {
            report.push_str(&format!(
                "{name}: {}\n",
                comp.iter()
                    .map(|m| m.join("::"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
            for a in &comp {
                for (b, witness) in g.edges.get(a).into_iter().flatten() {
                    if comp.contains(b) {
                        report.push_str(&format!(
                            "  {} -> {}: {witness}\n",
                            a.join("::"),
                            b.join("::")
                        ));
                    }
                }
            }
        }
    }
    assert!(report.is_empty(), "import circles:\n{report}");
}

#[test]
fn the_circle_finder_finds_circles() {
    // Two sibling files naming each other, one through a folder's child: one circle.
    let dir = std::env::temp_dir().join(format!("dlguard-arch-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("a")).unwrap();
    std::fs::write(
        src.join("lib.rs"),
        "pub mod a;\npub mod b;\npub mod c;\npub mod d;\n",
    )
    .unwrap();
    std::fs::write(
        src.join("a/mod.rs"),
        "mod x;\n// crate::c::f in a comment\n",
    )
    .unwrap();
    std::fs::write(src.join("a/x.rs"), "use crate::{b::g, a::y};\n").unwrap();
    std::fs::write(src.join("b.rs"), "pub fn g() { super::a::h() }\n").unwrap();
    std::fs::write(
        src.join("c.rs"),
        "pub fn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::a::x;\n}\n",
    )
    .unwrap();
    // Code after a test module still counts: `d` uses `c`.
    std::fs::write(
        src.join("d.rs"),
        "#[cfg(test)] mod tests {\n    use crate::a::x;\n}\npub fn g() { crate::c::f() }\n",
    )
    .unwrap();
    let g = crate_graph(&src);
    let found = circles(&g);
    std::fs::remove_dir_all(&dir).unwrap();
    let names: Vec<Vec<String>> = found
        .iter()
        .map(|c| c.iter().map(|m| m.join("::")).collect())
        .collect();
    assert_eq!(names, vec![vec!["a".to_string(), "b".to_string()]]);
    // The comment and the test modules added no edge from `c` or to `a`; `d`'s code after its
    // test module added `d -> c`.
    let (c, d) = (vec!["c".to_string()], vec!["d".to_string()]);
    assert!(!g.edges.contains_key(&c));
    assert_eq!(g.edges[&d].keys().collect::<Vec<_>>(), vec![&c]);
}

#[test]
fn no_source_file_is_a_monolith() {
    let mut long = Vec::new();
    for (_, src) in crates() {
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        for f in files {
            let n = std::fs::read_to_string(&f).unwrap().lines().count();
            if n > MAX_LINES {
                long.push(format!("{} ({n} lines)", f.display()));
            }
        }
    }
    assert!(
        long.is_empty(),
        "files over {MAX_LINES} lines (split them by concept):\n{}",
        long.join("\n")
    );
}
