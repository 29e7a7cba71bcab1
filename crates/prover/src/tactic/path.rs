//! Where a goal came from and how long its queries may take: [`Path`] (the readable steps of the
//! proof that led to a goal, with the limits of its arithmetic queries), the quick-attempt limits,
//! and the helpers that print goals and programs as short step labels.
//!
//! Not for: proof search or failure reporting (see [`super::failure`]); this module knows no
//! tactic and no kernel rule.

use logic::ast::{Formula, Program};
use smt::Effort;

/// The limit of a quick attempt, in milliseconds (see [`Path::quick`]).
pub const QUICK_MS: u64 = 120;
/// The wall-clock backstop of a quick attempt, as a multiple of its nominal time.
pub const QUICK_WALL_FACTOR: u64 = 5;

/// Where in the proof a goal came from (the rules applied on the way, readable) and how long
/// each arithmetic query on it may take.
#[derive(Clone, Debug)]
pub struct Path {
    pub steps: Vec<String>,
    /// Wall-clock limit per query.
    pub timeout: std::time::Duration,
    /// Deterministic work limit per query (quick attempts), see [`Path::quick`].
    pub effort: Option<Effort>,
}

impl Path {
    pub fn root(timeout: std::time::Duration) -> Path {
        Path {
            steps: Vec::new(),
            timeout,
            effort: None,
        }
    }
    pub fn with_timeout(&self, timeout: std::time::Duration) -> Path {
        Path {
            steps: self.steps.clone(),
            timeout,
            effort: self.effort,
        }
    }
    /// The same goal with a short limit, for attempts whose failure only changes the search route
    /// (split further, try another tactic); no verdict of an entry rests on a quick attempt failing.
    /// Measured on the model: of ~1000 valid leaf goals, 99% are decided in under 0.3 s and the
    /// rest under 0.9 s, while attempts that time out at 1-2 s were 70% of all solver time; short
    /// attempts and early splitting halve the total work.
    ///
    /// The limit is Z3's deterministic resource counter (about `millis` of work on an idle
    /// machine), so that the route the search takes, and with it the time and the goal count, does
    /// not depend on the machine's load (with wall-clock limits a loaded machine failed quick
    /// attempts that normally succeed, and some detours end in a full-timeout query). Some of
    /// nlsat's work is not counted, so a wall-clock cap of `QUICK_WALL_FACTOR` times the nominal
    /// time stays as a backstop.
    pub fn quick(&self, millis: u64) -> Path {
        let effort = Effort::reference_seconds(millis as f64 / 1000.0);
        Path {
            steps: self.steps.clone(),
            timeout: self
                .timeout
                .min(std::time::Duration::from_millis(millis * QUICK_WALL_FACTOR)),
            effort: Some(self.effort.map_or(effort, |e| e.min(effort))),
        }
    }
    /// The cache key part for the limits.
    pub(super) fn limits(&self) -> Limits {
        (
            self.timeout.as_millis(),
            self.effort.map_or(u64::MAX, |e| e.0),
        )
    }
}

/// A query's limits as a cache key: wall-clock milliseconds and effort.
pub(super) type Limits = (u128, u64);

pub(super) fn push(path: &Path, s: String) -> Path {
    let mut p = path.clone();
    p.steps.push(s);
    p
}

/// A formula printed and cut to a readable length.
pub fn short(f: &Formula) -> String {
    cut(&logic::printer::print_formula(f), 160)
}

pub(super) fn short_prog(p: &Program) -> String {
    cut(&logic::printer::print_program(p), 100)
}

fn cut(s: &str, n: usize) -> String {
    let s = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if s.chars().count() <= n {
        s
    } else {
        format!("{}…", s.chars().take(n).collect::<String>())
    }
}
