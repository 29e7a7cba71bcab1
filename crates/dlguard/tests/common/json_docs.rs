//! The check that every JSON output is documented: the fields of an output (as paths such as
//! `entries[].failure.goal`) against the tables under its heading in `docs/json.md`.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The documented field paths of each `## heading` of docs/json.md (the first column's
/// backticked names of its tables).
pub fn documented() -> BTreeMap<String, BTreeSet<String>> {
    let text = std::fs::read_to_string(super::repo().join("docs/json.md")).unwrap();
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut section = None;
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            section = Some(h.trim().to_string());
            out.entry(h.trim().to_string()).or_default();
        } else if let (Some(s), Some(rest)) = (&section, line.strip_prefix("| `")) {
            if let Some(field) = rest.split('`').next() {
                out.get_mut(s).unwrap().insert(field.to_string());
            }
        }
    }
    out
}

/// Every field path of a JSON value: `a.b` for object fields, `a[]` for arrays and their
/// elements (nested arrays read as one level: `A[]` for a matrix).
pub fn field_paths(v: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                field_paths(x, &p, out);
            }
        }
        Value::Array(a) => {
            let p = if prefix.ends_with("[]") {
                prefix.to_string()
            } else {
                format!("{prefix}[]")
            };
            out.insert(p.clone());
            for x in a {
                field_paths(x, &p, out);
            }
        }
        Value::Null => {
            out.insert(format!("{prefix}?"));
        }
        _ => {
            out.insert(prefix.to_string());
        }
    }
}

/// Is `path` listed (exactly, or under a `name.*` map entry)? A null (`path?`) stands for an
/// absent value of the listed field, array (`path[]`) or object (`path.field`).
pub fn is_documented(path: &str, docs: &BTreeSet<String>) -> bool {
    let under_map = |p: &str| {
        docs.iter()
            .any(|d| d.strip_suffix('*').is_some_and(|stem| p.starts_with(stem)))
    };
    match path.strip_suffix('?') {
        Some(p) => {
            under_map(p)
                || docs.iter().any(|d| {
                    d == p
                        || d.strip_prefix(p)
                            .is_some_and(|r| r.starts_with("[]") || r.starts_with('.'))
                })
        }
        None => docs.contains(path) || under_map(path),
    }
}

pub struct Checker {
    pub docs: BTreeMap<String, BTreeSet<String>>,
    pub missing: BTreeSet<String>,
}

impl Checker {
    pub fn new() -> Checker {
        Checker {
            docs: documented(),
            missing: BTreeSet::new(),
        }
    }

    pub fn value(&mut self, section: &str, v: &Value) {
        let docs = self
            .docs
            .get(section)
            .unwrap_or_else(|| panic!("docs/json.md has no section `## {section}`"));
        let mut paths = BTreeSet::new();
        field_paths(v, "", &mut paths);
        for p in paths {
            if !is_documented(&p, docs) {
                self.missing.insert(format!("{section}: `{p}`"));
            }
        }
    }

    pub fn json(&mut self, section: &str, text: &str) {
        let v: Value = serde_json::from_str(text)
            .unwrap_or_else(|e| panic!("{section}: not JSON ({e}): {text}"));
        self.value(section, &v);
    }

    pub fn lines(&mut self, section: &str, path: &Path) {
        let text = std::fs::read_to_string(path).unwrap();
        assert!(
            !text.trim().is_empty(),
            "{section}: {} is empty",
            path.display()
        );
        for line in text.lines() {
            self.json(section, line);
        }
    }

    pub fn finish(self) {
        assert!(
            self.missing.is_empty(),
            "fields missing from docs/json.md:\n{}",
            self.missing.iter().cloned().collect::<Vec<_>>().join("\n")
        );
    }
}
