//! Helpers shared by the trace-comparison tests.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::PathBuf;

/// The crate directory with symlinks resolved (so `../../../shared` works from any checkout path).
pub fn crate_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    std::fs::canonicalize(&dir).unwrap_or(dir)
}

/// `../shared` as seen from the repository root, if present.
pub fn shared_dir() -> Option<PathBuf> {
    let p = crate_dir().join("../../../shared");
    p.is_dir().then_some(p)
}

/// A CSV file as a list of column-name -> cell maps.
pub fn read_csv(path: &std::path::Path) -> Vec<HashMap<String, String>> {
    let mut rdr = csv::Reader::from_path(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let headers = rdr.headers().expect("CSV header").clone();
    rdr.records()
        .map(|rec| {
            let rec = rec.expect("CSV record");
            headers
                .iter()
                .map(|h| h.to_string())
                .zip(rec.iter().map(|c| c.to_string()))
                .collect()
        })
        .collect()
}

/// Parses a float cell the way Python's `float()` reads `repr` output (`nan` included).
pub fn cell_f64(row: &HashMap<String, String>, col: &str) -> f64 {
    let s = row
        .get(col)
        .unwrap_or_else(|| panic!("column {col} missing"));
    s.parse::<f64>()
        .unwrap_or_else(|_| panic!("column {col}: not a float: {s:?}"))
}

/// Keeps the largest absolute difference per column; NaN == NaN counts as equal.
#[derive(Default)]
pub struct DiffTracker {
    pub worst: HashMap<String, (f64, String)>,
    pub compared: usize,
}

impl DiffTracker {
    pub fn check(&mut self, col: &str, expected: f64, actual: f64, context: &str) {
        self.compared += 1;
        let d = if expected.is_nan() && actual.is_nan() {
            0.0
        } else if expected.is_nan() || actual.is_nan() {
            f64::INFINITY
        } else if expected == actual {
            0.0
        } else {
            (expected - actual).abs()
        };
        let e = self
            .worst
            .entry(col.to_string())
            .or_insert((0.0, String::new()));
        if d > e.0 || (d.is_nan() && !e.0.is_nan()) {
            *e = (
                d,
                format!("{context}: expected {expected:?}, got {actual:?}"),
            );
        }
    }

    pub fn max(&self) -> f64 {
        self.worst.values().map(|(d, _)| *d).fold(0.0, f64::max)
    }

    pub fn report(&self) -> String {
        let mut v: Vec<_> = self.worst.iter().filter(|(_, (d, _))| *d > 0.0).collect();
        v.sort_by(|a, b| b.1 .0.total_cmp(&a.1 .0));
        v.iter()
            .take(12)
            .map(|(c, (d, m))| format!("  {c}: {d:e} ({m})\n"))
            .collect()
    }
}
