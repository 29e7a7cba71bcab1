//! Second opinions: solver *processes* fed the same SMT-LIB2 text as the in-process Z3, used by
//! cross-check mode. Every goal that the in-process Z3 proves valid is re-asked here; the kernel
//! rejects the goal when a second solver finds it satisfiable (a disagreement), and records an
//! unknown answer (the second solvers are incomplete for nonlinear arithmetic) without failing.
//!
//! The chain is cvc5 (Debian's 1.0.3: built without libpoly, so no `--nl-cov`; its default
//! nonlinear procedure, incremental linearization, confirmed 111 of 120 sampled model goals within
//! 1 s, while `--nl-ext=full`, `--nl-ext-tplanes`, `--nl-ext-factor`, `--nl-ext-rbound` and
//! `--nl-icp` confirmed none of the other 9), then the `z3` binary with the SMT core's arithmetic
//! (`check-sat-using smt`: nonlinear reasoning by linearization and Gröbner bases, a different
//! procedure from the `qfnra-nlsat` the primary uses), which confirmed 7 of those 9.

use logic::ast::Formula;
use serde::Serialize;
use smt::{ArithOracle, Counterexample, QueryOptions, SmtError, Validity};
use std::collections::BTreeMap;
use std::io::Write;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// Which solver binary to run, and how.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverKind {
    /// cvc5 with its default (incremental linearization) nonlinear procedure.
    Cvc5,
    /// The `z3` binary with its default strategy (nlsat for QF_NRA: the same procedure as the
    /// in-process oracle, but another process and build).
    Z3Binary,
    /// The `z3` binary with the SMT core (`check-sat-using smt`) instead of nlsat.
    Z3SmtCore,
}

/// A solver process behind the [`ArithOracle`] interface.
#[derive(Clone, Debug)]
pub struct ProcessOracle {
    pub binary: String,
    pub kind: SolverKind,
}

fn on_path(bin: &str) -> bool {
    Command::new(bin)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

impl ProcessOracle {
    pub fn new(kind: SolverKind) -> ProcessOracle {
        let binary = match kind {
            SolverKind::Cvc5 => "cvc5",
            SolverKind::Z3Binary | SolverKind::Z3SmtCore => "z3",
        };
        ProcessOracle {
            binary: binary.to_string(),
            kind,
        }
    }

    /// cvc5 if it is on the PATH, otherwise the `z3` binary, otherwise `None`.
    pub fn detect() -> Option<ProcessOracle> {
        Self::detect_all().into_iter().next()
    }

    /// The second-opinion chain available on this machine: cvc5, then z3's SMT core.
    pub fn detect_all() -> Vec<ProcessOracle> {
        let mut v = Vec::new();
        if on_path("cvc5") {
            v.push(ProcessOracle::new(SolverKind::Cvc5));
        }
        if on_path("z3") {
            v.push(ProcessOracle::new(SolverKind::Z3SmtCore));
        }
        v
    }

    pub fn name(&self) -> &str {
        match self.kind {
            SolverKind::Cvc5 => "cvc5",
            SolverKind::Z3Binary => "z3-process",
            SolverKind::Z3SmtCore => "z3-smt-core",
        }
    }

    /// The script sent to the process for the validity question `formula`.
    pub fn script(&self, formula: &Formula) -> Result<String, SmtError> {
        let negated = Formula::Not(Box::new(formula.clone()));
        let (script, _vars) = smt::to_smtlib_assertion(&negated)?;
        let logic = if formula.has_quantifier() {
            "NRA"
        } else {
            "QF_NRA"
        };
        let check = match self.kind {
            SolverKind::Z3SmtCore => "(check-sat-using smt)",
            _ => "(check-sat)",
        };
        Ok(format!("(set-logic {logic})\n{script}{check}\n(exit)\n"))
    }
}

impl ArithOracle for ProcessOracle {
    fn valid(&self, formula: &Formula, opts: &QueryOptions) -> Result<Validity, SmtError> {
        let text = self.script(formula)?;
        let ms = opts.timeout.map(|t| t.as_millis().max(1) as u64);
        let mut cmd = Command::new(&self.binary);
        match self.kind {
            SolverKind::Cvc5 => {
                cmd.args(["--lang", "smt2"]);
                if let Some(ms) = ms {
                    cmd.arg(format!("--tlimit={ms}"));
                }
                cmd.arg("-");
            }
            SolverKind::Z3Binary | SolverKind::Z3SmtCore => {
                cmd.args(["-smt2", "-in"]);
                if let Some(ms) = ms {
                    cmd.arg(format!("-t:{ms}"));
                    // The per-query limit is not enforced by every z3 tactic: a hard limit too.
                    cmd.arg(format!("-T:{}", ms.div_ceil(1000) + 1));
                }
            }
        }
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| SmtError::Solver(format!("cannot run {}: {e}", self.binary)))?;
        child
            .stdin
            .take()
            .ok_or_else(|| SmtError::Solver("no stdin".into()))?
            .write_all(text.as_bytes())
            .map_err(|e| SmtError::Solver(format!("{}: {e}", self.binary)))?;
        let out = child
            .wait_with_output()
            .map_err(|e| SmtError::Solver(format!("{}: {e}", self.binary)))?;
        let stdout = String::from_utf8_lossy(&out.stdout);
        let first = stdout
            .lines()
            .map(str::trim)
            .find(|l| !l.is_empty())
            .unwrap_or("");
        Ok(match first {
            "unsat" => Validity::Valid,
            // Models of the second solvers are not parsed (the in-process Z3 supplies
            // counterexamples); a `sat` here is only a refutation.
            "sat" => Validity::Invalid(Counterexample {
                values: BTreeMap::new(),
            }),
            "unknown" | "timeout" | "" => Validity::Unknown(format!(
                "{}: {}",
                self.name(),
                if first.is_empty() {
                    String::from_utf8_lossy(&out.stderr).trim().to_string()
                } else {
                    first.to_string()
                }
            )),
            other => {
                return Err(SmtError::Solver(format!(
                    "{}: unexpected answer {other}",
                    self.name()
                )))
            }
        })
    }
}

/// Counts of second opinions on goals the primary proved, as reported in `--json`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct CrossCheckCounts {
    /// A second solver proved the goal too.
    pub agree: usize,
    /// No second solver decided it (timeout / incomplete procedure).
    pub unknown: usize,
    /// A second solver found the goal satisfiable: the proof is rejected.
    pub disagree: usize,
    /// Confirmations per second solver.
    pub confirmed_by: BTreeMap<String, usize>,
}

/// The second-opinion chain as one oracle: asks each process in turn until one decides. Its own
/// per-query limit replaces the caller's (quick attempts of the primary would otherwise leave the
/// second solvers a few milliseconds).
pub struct CrossCheck {
    pub chain: Vec<ProcessOracle>,
    pub timeout: Duration,
    agree: AtomicUsize,
    unknown: AtomicUsize,
    disagree: AtomicUsize,
    confirmed_by: Mutex<BTreeMap<String, usize>>,
}

impl CrossCheck {
    pub fn new(chain: Vec<ProcessOracle>, timeout: Duration) -> Self {
        CrossCheck {
            chain,
            timeout,
            agree: AtomicUsize::new(0),
            unknown: AtomicUsize::new(0),
            disagree: AtomicUsize::new(0),
            confirmed_by: Mutex::new(BTreeMap::new()),
        }
    }

    pub fn name(&self) -> String {
        self.chain
            .iter()
            .map(ProcessOracle::name)
            .collect::<Vec<_>>()
            .join("+")
    }

    pub fn counts(&self) -> CrossCheckCounts {
        CrossCheckCounts {
            agree: self.agree.load(Ordering::Relaxed),
            unknown: self.unknown.load(Ordering::Relaxed),
            disagree: self.disagree.load(Ordering::Relaxed),
            confirmed_by: self.confirmed_by.lock().unwrap().clone(),
        }
    }
}

impl ArithOracle for CrossCheck {
    fn valid(&self, formula: &Formula, _opts: &QueryOptions) -> Result<Validity, SmtError> {
        let opts = QueryOptions {
            timeout: Some(self.timeout),
        };
        let mut reasons = Vec::new();
        for o in &self.chain {
            match o.valid(formula, &opts)? {
                Validity::Valid => {
                    self.agree.fetch_add(1, Ordering::Relaxed);
                    *self
                        .confirmed_by
                        .lock()
                        .unwrap()
                        .entry(o.name().to_string())
                        .or_default() += 1;
                    return Ok(Validity::Valid);
                }
                Validity::Invalid(c) => {
                    self.disagree.fetch_add(1, Ordering::Relaxed);
                    return Ok(Validity::Invalid(c));
                }
                Validity::Unknown(r) => reasons.push(r),
            }
        }
        self.unknown.fetch_add(1, Ordering::Relaxed);
        Ok(Validity::Unknown(reasons.join("; ")))
    }
}
