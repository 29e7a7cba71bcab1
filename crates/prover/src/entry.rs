//! Proving archive entries: options, per-entry reports, readable failure output.

use crate::external::{CrossCheck, CrossCheckCounts, ProcessOracle};
use crate::profile::Profile;
use crate::tactic::{FailReason, Failure, LemmaStore, Prover};
use logic::archive::Entry;
use logic::ast::Formula;
use serde::Serialize;
use smt::{ArithOracle, QueryOptions, Z3Oracle};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Stack of each proof-search thread.
const SEARCH_STACK_BYTES: usize = 256 << 20;

#[derive(Clone, Debug)]
pub struct ProveOptions {
    /// Per arithmetic goal.
    pub timeout: Duration,
    /// Re-prove every arithmetic goal with second solver processes (cvc5, then z3's SMT core);
    /// abstractions are then sent to the oracles too instead of being decided in the kernel.
    pub cross_check: bool,
    /// Per goal and second solver, in cross-check mode.
    pub cross_check_timeout: Duration,
    /// Loop invariant to use instead of the entry's `@invariant` (already expanded).
    pub invariant: Option<Formula>,
    /// Untrusted invariant suggestions for unannotated loops and ODEs ([`prove_entry`] reads
    /// them from the entry's tactics).
    pub hints: crate::hints::Hints,
    /// Lemmas proved by earlier entries of the same run, reusable by weakening (and this entry's
    /// lemmas are added). `None`: the entry is proved on its own.
    pub lemmas: Option<Arc<LemmaStore>>,
    /// Record every oracle query and report a [`Profile`] per entry.
    pub profile: bool,
    /// Names the prover's invented names avoid besides those of the problem (the entry's
    /// declarations; [`prove_entry`] fills them in).
    pub reserved: std::collections::BTreeSet<String>,
}

impl Default for ProveOptions {
    fn default() -> Self {
        ProveOptions {
            timeout: Duration::from_secs(30),
            cross_check: false,
            cross_check_timeout: Duration::from_secs(2),
            invariant: None,
            hints: Default::default(),
            lemmas: None,
            profile: false,
            reserved: Default::default(),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Proved,
    NotProved,
    Unknown,
    /// The proof search returned a proof of something other than the problem (or one with open
    /// assumptions): a bug in the prover, never a verdict about the problem.
    InternalError,
    /// An `Exercise` entry with `__________` placeholders: there is nothing to prove yet.
    Exercise,
}

#[derive(Clone, Debug, Serialize)]
pub struct EntryReport {
    pub name: String,
    pub status: Status,
    pub time_s: f64,
    /// CPU time (user + system, all threads) of the process while proving the entry; on a loaded
    /// machine this, not `time_s`, says how much work the entry took.
    pub cpu_s: f64,
    /// Arithmetic goals sent to the oracles (cache hits not counted).
    pub goals: usize,
    /// Wall time in oracle queries, summed over the threads (can exceed `time_s`).
    pub arith_s: f64,
    /// CPU time of the in-process solver.
    pub arith_cpu_s: f64,
    /// Second opinions on the goals Z3 proved (cross-check mode only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cross_check: Option<CrossCheckCounts>,
    /// Goals closed by lemmas of earlier entries in the same run.
    #[serde(skip_serializing_if = "is_zero")]
    pub lemmas_reused: usize,
    /// Goals proved from a stored refinement lemma and the safety of the refined program.
    #[serde(skip_serializing_if = "is_zero")]
    pub refinements_used: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<Profile>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// The unproved goal, its branch and why (counterexample values exactly, as dL numbers).
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "failure_json",
        rename = "failure"
    )]
    pub failure: Option<Failure>,
}

/// Proves an already expanded problem.
pub fn prove_problem(
    name: &str,
    problem: &Formula,
    opts: &ProveOptions,
) -> Result<EntryReport, String> {
    let z3 = Z3Oracle::new();
    let second = if opts.cross_check {
        let chain = ProcessOracle::detect_all();
        if chain.is_empty() {
            return Err("cross-check needs cvc5 or the z3 binary on the PATH".into());
        }
        Some(CrossCheck::new(chain, opts.cross_check_timeout))
    } else {
        None
    };
    let second_name = second.as_ref().map(CrossCheck::name).unwrap_or_default();
    let mut oracles: Vec<(&str, &(dyn ArithOracle + Sync))> = vec![("z3", &z3)];
    if let Some(s) = &second {
        oracles.push((&second_name, s));
    }
    let mut prover = Prover::new(
        oracles,
        QueryOptions {
            timeout: Some(opts.timeout),
        },
    );
    prover.invariant_override = opts.invariant.clone();
    prover.hints = opts.hints.clone();
    prover.lemmas = opts.lemmas.clone();
    prover.decide_signs = !opts.cross_check;
    prover.reserved = opts.reserved.clone();
    if opts.profile {
        prover.profile = Some(Default::default());
    }
    let start = Instant::now();
    let cpu_start = crate::cpu::process_seconds();
    // The proof search recurses once per rule application (deep on the model's loop bodies) and
    // runs branches on rayon workers: give every thread a large stack, whatever thread the
    // caller is on (test threads and rayon's default workers have 2 MiB, too little in debug
    // builds).
    let pool = rayon::ThreadPoolBuilder::new()
        .stack_size(SEARCH_STACK_BYTES)
        .build()
        .map_err(|e| format!("cannot start the proof-search threads: {e}"))?;
    let result = pool.install(|| prover.prove_formula(problem));
    let time_s = start.elapsed().as_secs_f64();
    let cpu_s = crate::cpu::process_seconds() - cpu_start;
    let (status, failure, note) = verdict(result, problem);
    Ok(EntryReport {
        name: name.to_string(),
        status,
        time_s,
        cpu_s,
        goals: prover
            .arith_goals
            .load(std::sync::atomic::Ordering::Relaxed),
        arith_s: prover.arith_seconds(),
        arith_cpu_s: prover.arith_cpu_seconds(),
        cross_check: second.as_ref().map(CrossCheck::counts),
        lemmas_reused: prover
            .lemmas_reused
            .load(std::sync::atomic::Ordering::Relaxed),
        refinements_used: prover
            .refinements_used
            .load(std::sync::atomic::Ordering::Relaxed),
        profile: prover
            .profile
            .as_ref()
            .map(|r| crate::profile::summarize(&r.lock().unwrap(), cpu_s)),
        note,
        failure,
    })
}

/// The entry's verdict from the proof search's result. The final check, in every build: the
/// kernel proved exactly the problem, from no assumptions. Anything else is a bug in the proof
/// search and is reported as one ([`Status::InternalError`]), never as "proved".
fn verdict(
    result: Result<crate::Provable, Failure>,
    problem: &Formula,
) -> (Status, Option<Failure>, Option<String>) {
    match result {
        Ok(p) if p.conclusion().ante.is_empty() && p.conclusion().succ == *problem => {
            (Status::Proved, None, None)
        }
        Ok(p) => (
            Status::InternalError,
            None,
            Some(format!(
                "internal error: the proof search returned a proof of `{}`, not of the problem; \
                 this is a bug in dlguard, and the problem is NOT proved",
                crate::tactic::short(&p.conclusion().as_formula())
            )),
        ),
        Err(f) => (
            if f.is_unknown() {
                Status::Unknown
            } else {
                Status::NotProved
            },
            Some(f),
            None,
        ),
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Proves one archive entry (definitions expanded; tactic blocks are not used).
pub fn prove_entry(entry: &Entry, opts: &ProveOptions) -> Result<EntryReport, String> {
    if entry.exercise.is_some() {
        return Ok(EntryReport {
            name: entry.name.clone(),
            status: Status::Exercise,
            time_s: 0.0,
            cpu_s: 0.0,
            goals: 0,
            arith_s: 0.0,
            arith_cpu_s: 0.0,
            cross_check: None,
            lemmas_reused: 0,
            refinements_used: 0,
            profile: None,
            note: Some("an exercise: fill in its `__________` placeholders to prove it".into()),
            failure: None,
        });
    }
    let problem = entry.expanded_problem().map_err(|d| d.render())?;
    let mut opts = opts.clone();
    opts.reserved.extend(entry.declared_names());
    let hints = crate::hints::tactic_hints(entry);
    let n_hints = hints.loops.len() + hints.odes.len();
    opts.hints = hints;
    let mut r = prove_problem(&entry.name, &problem, &opts)?;
    if !entry.tactics.is_empty() && r.note.is_none() {
        r.note = Some(format!(
            "tactic not run; {n_hints} invariant hint(s) read from it"
        ));
    }
    Ok(r)
}

/// A readable account of a failure: branch, goal, counterexample.
pub fn describe_failure(f: &Failure) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "  branch:");
    for step in &f.path {
        let _ = writeln!(s, "    - {step}");
    }
    let _ = writeln!(s, "  unproved goal:");
    let facts = f.goal.ante.iter().map(logic::printer::print_formula);
    write_abbreviated(&mut s, facts, f.goal.ante.len(), "facts");
    let _ = writeln!(s, "    ⊢ {}", logic::printer::print_formula(&f.goal.succ));
    match &*f.reason {
        FailReason::Counterexample { values, confirmed } => {
            let _ = writeln!(
                s,
                "  counterexample ({}):",
                match confirmed {
                    Some(true) => "re-checked by exact evaluation: the goal is false there",
                    Some(false) => "WARNING: exact evaluation does not confirm it",
                    None => "not re-checked: irrational or undefined values",
                }
            );
            // The succedent's variables first: they are what the reader checks.
            let succ_vars = crate::syntax::free_vars(&f.goal.succ).names;
            let (first, rest): (Vec<_>, Vec<_>) =
                values.iter().partition(|(k, _)| succ_vars.contains(*k));
            let lines = first
                .into_iter()
                .chain(rest)
                .map(|(k, v)| format!("{k} = {} (≈ {:.6})", exact_value(v), v.approx_f64()));
            write_abbreviated(&mut s, lines, values.len(), "values");
        }
        FailReason::Unknown(r) => {
            let _ = writeln!(s, "  undecided: {r}");
        }
        FailReason::Unsupported(r) => {
            let _ = writeln!(s, "  not supported: {r}");
        }
        FailReason::Disagreement(r) => {
            let _ = writeln!(s, "  SOLVERS DISAGREE: {r}");
        }
    }
    s
}

/// A model value exactly: a dL number, or the algebraic number as Z3 printed it.
fn exact_value(v: &smt::ModelValue) -> String {
    match v {
        smt::ModelValue::Rational(r) => logic::printer::print_number(r),
        smt::ModelValue::Algebraic { text, .. } => text.clone(),
    }
}

fn failure_json<S: serde::Serializer>(f: &Option<Failure>, s: S) -> Result<S::Ok, S::Error> {
    let Some(f) = f else {
        return s.serialize_none();
    };
    let print = logic::printer::print_formula;
    let (reason, detail, values, confirmed) = match &*f.reason {
        FailReason::Counterexample { values, confirmed } => {
            let exact: BTreeMap<&String, String> =
                values.iter().map(|(k, v)| (k, exact_value(v))).collect();
            ("counterexample", None, Some(exact), *confirmed)
        }
        FailReason::Unknown(r) => ("unknown", Some(r), None, None),
        FailReason::Unsupported(r) => ("unsupported", Some(r), None, None),
        FailReason::Disagreement(r) => ("disagreement", Some(r), None, None),
    };
    serde_json::json!({
        "branch": f.path,
        "facts": f.goal.ante.iter().map(print).collect::<Vec<_>>(),
        "goal": print(&f.goal.succ),
        "reason": reason,
        "detail": detail,
        "counterexample": values,
        "confirmed": confirmed,
    })
    .serialize(s)
}

/// Writes the lines indented; past [`SHOWN_LINES`] of them, the first and the last half of that
/// many with a count of the omitted ones in between (a goal from 10,000 assignments has 10,000
/// facts; the JSON report has them all).
fn write_abbreviated(s: &mut String, lines: impl Iterator<Item = String>, n: usize, what: &str) {
    let half = SHOWN_LINES / 2;
    for (i, line) in lines.enumerate() {
        if n <= SHOWN_LINES || i < half || i >= n - half {
            let _ = writeln!(s, "    {line}");
        } else if i == half {
            let _ = writeln!(
                s,
                "    … {} more {what} (--json lists them all)",
                n - 2 * half
            );
        }
    }
}

/// Lines of a fact or value list printed in full.
const SHOWN_LINES: usize = 40;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{self, Sequent};

    #[test]
    fn a_proof_of_another_formula_is_an_internal_error() {
        let problem = logic::parse_formula("x > 0").unwrap();
        let other = kernel::close(&Sequent::new(vec![], Formula::True)).unwrap();
        let (status, _, note) = verdict(Ok(other), &problem);
        assert_eq!(status, Status::InternalError);
        assert!(note.unwrap().contains("internal error"));
        // A proof with open assumptions is not a proof of the problem either.
        let assumed = kernel::close(&Sequent::new(vec![problem.clone()], problem.clone())).unwrap();
        assert_eq!(verdict(Ok(assumed), &problem).0, Status::InternalError);
        // The proof of exactly the problem is accepted.
        let t = Formula::True;
        let exact = kernel::close(&Sequent::new(vec![], t.clone())).unwrap();
        assert_eq!(verdict(Ok(exact), &t).0, Status::Proved);
    }
}
