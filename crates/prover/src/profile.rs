//! Per-query profiling (`dlguard prove --profile`): what the arithmetic goals look like and where
//! the solver time goes.

use crate::kernel::Sequent;
use logic::ast::Formula;
use logic::poly::Poly;
use serde::Serialize;
use std::collections::BTreeMap;

/// One oracle query.
#[derive(Clone, Debug, Serialize)]
pub struct QueryRecord {
    pub wall_s: f64,
    /// CPU time of the querying thread (the in-process Z3 runs on it).
    pub cpu_s: f64,
    /// `valid`, `invalid` or `unknown`.
    pub verdict: &'static str,
    /// A quick attempt (deterministic work limit): its failure only changes the search route.
    pub quick: bool,
    pub hypotheses: usize,
    /// Comparison atoms in the whole sequent.
    pub atoms: usize,
    pub vars: usize,
    /// Highest total degree of an atom (denominators cleared before the query); `null` when an
    /// atom is not polynomial.
    pub degree: Option<u32>,
    /// The last steps of the branch the goal came from.
    pub branch: String,
}

impl QueryRecord {
    pub fn shape(goal: &Sequent) -> (usize, usize, Option<u32>) {
        let mut atoms = 0;
        let mut degree = Some(0);
        for f in goal.ante.iter().chain(std::iter::once(&goal.succ)) {
            atom_stats(f, &mut atoms, &mut degree);
        }
        let vars = crate::syntax::free_vars(&goal.as_formula()).names.len();
        (atoms, vars, degree)
    }
}

fn atom_stats(f: &Formula, atoms: &mut usize, degree: &mut Option<u32>) {
    match f {
        Formula::Cmp(_, a, b) => {
            *atoms += 1;
            let d = match (Poly::from_term(a), Poly::from_term(b)) {
                (Ok(pa), Ok(pb)) => Some((pa - pb).degree()),
                _ => None,
            };
            *degree = match (*degree, d) {
                (Some(x), Some(y)) => Some(x.max(y)),
                _ => None,
            };
        }
        Formula::Not(a) | Formula::Forall(_, a) | Formula::Exists(_, a) => {
            atom_stats(a, atoms, degree)
        }
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            atom_stats(a, atoms, degree);
            atom_stats(b, atoms, degree);
        }
        _ => {}
    }
}

/// Totals of a group of queries.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Totals {
    pub queries: usize,
    pub wall_s: f64,
    pub cpu_s: f64,
}

impl Totals {
    fn add(&mut self, r: &QueryRecord) {
        self.queries += 1;
        self.wall_s += r.wall_s;
        self.cpu_s += r.cpu_s;
    }
}

/// The summary reported per entry.
#[derive(Clone, Debug, Serialize)]
pub struct Profile {
    pub all: Totals,
    /// By verdict, and whether the query was a quick attempt: e.g. `quick unknown` is the time
    /// spent on attempts that gave up and sent the search another way.
    pub by_kind: BTreeMap<String, Totals>,
    /// By what the query asks: the goal itself, its propositional abstraction, whether its facts
    /// are contradictory, or the sign of a denominator.
    pub by_purpose: BTreeMap<String, Totals>,
    /// By the highest atom degree of the goal (`non-polynomial` for rational functions).
    pub by_degree: BTreeMap<String, Totals>,
    /// Mean sequent size of the queries.
    pub mean_atoms: f64,
    pub mean_vars: f64,
    /// CPU time of the entry outside the in-process solver (proof search, kernel checks,
    /// translation), i.e. `cpu_s` minus the queries' thread CPU time.
    pub outside_solver_cpu_s: f64,
    /// The most expensive queries (by CPU time).
    pub slowest: Vec<QueryRecord>,
}

pub fn summarize(records: &[QueryRecord], entry_cpu_s: f64) -> Profile {
    let mut all = Totals::default();
    let mut by_kind: BTreeMap<String, Totals> = BTreeMap::new();
    let mut by_degree: BTreeMap<String, Totals> = BTreeMap::new();
    let mut by_purpose: BTreeMap<String, Totals> = BTreeMap::new();
    let (mut atoms, mut vars) = (0usize, 0usize);
    for r in records {
        all.add(r);
        let kind = format!("{} {}", if r.quick { "quick" } else { "full" }, r.verdict);
        by_kind.entry(kind).or_default().add(r);
        let deg = r
            .degree
            .map_or("non-polynomial".to_string(), |d| format!("degree {d}"));
        by_degree.entry(deg).or_default().add(r);
        let last = r.branch.rsplit(" / ").next().unwrap_or("");
        let purpose = if last == "(propositional abstraction)" {
            "abstraction"
        } else if last == "(contradictory facts?)" {
            "contradiction"
        } else if last.starts_with("sign of a denominator") {
            "denominator sign"
        } else {
            "goal"
        };
        by_purpose
            .entry(format!("{purpose} {}", r.verdict))
            .or_default()
            .add(r);
        atoms += r.atoms;
        vars += r.vars;
    }
    let n = records.len().max(1) as f64;
    let mut slowest = records.to_vec();
    slowest.sort_by(|a, b| b.cpu_s.total_cmp(&a.cpu_s));
    slowest.truncate(8);
    Profile {
        outside_solver_cpu_s: (entry_cpu_s - all.cpu_s).max(0.0),
        all,
        by_kind,
        by_degree,
        by_purpose,
        mean_atoms: atoms as f64 / n,
        mean_vars: vars as f64 / n,
        slowest,
    }
}
