//! A second, independent arithmetic oracle: a solver *process* (cvc5, or the `z3` binary when cvc5
//! is missing) fed the same SMT-LIB2 text as the in-process Z3. Used by cross-check mode, where the
//! kernel only accepts an arithmetic goal when both oracles say "valid".

use logic::ast::Formula;
use smt::{ArithOracle, Counterexample, QueryOptions, SmtError, Validity};
use std::collections::BTreeMap;
use std::io::Write;
use std::process::{Command, Stdio};

/// Which solver binary to run.
#[derive(Clone, Debug)]
pub struct ProcessOracle {
    pub binary: String,
    pub kind: SolverKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverKind {
    Cvc5,
    Z3Binary,
}

impl ProcessOracle {
    /// cvc5 if it is on the PATH, otherwise the `z3` binary, otherwise `None`.
    pub fn detect() -> Option<ProcessOracle> {
        for (bin, kind) in [("cvc5", SolverKind::Cvc5), ("z3", SolverKind::Z3Binary)] {
            let ok = Command::new(bin)
                .arg("--version")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if ok {
                return Some(ProcessOracle {
                    binary: bin.to_string(),
                    kind,
                });
            }
        }
        None
    }

    pub fn name(&self) -> &str {
        &self.binary
    }
}

impl ArithOracle for ProcessOracle {
    fn valid(&self, formula: &Formula, opts: &QueryOptions) -> Result<Validity, SmtError> {
        let negated = Formula::Not(Box::new(formula.clone()));
        let (script, _vars) = smt::to_smtlib_assertion(&negated)?;
        let quantified = has_quantifier(formula);
        let logic = if quantified { "NRA" } else { "QF_NRA" };
        let text = format!("(set-logic {logic})\n{script}(check-sat)\n(exit)\n");
        let ms = opts.timeout.map(|t| t.as_millis().max(1) as u64);
        let mut cmd = Command::new(&self.binary);
        match self.kind {
            SolverKind::Cvc5 => {
                cmd.args(["--lang", "smt2"]);
                // Debian's cvc5 1.0.3 is built without libpoly, so `--nl-cov` (coverings) is
                // unavailable; its default nonlinear procedure is incremental linearization.
                if let Some(ms) = ms {
                    cmd.arg(format!("--tlimit={ms}"));
                }
                cmd.arg("-");
            }
            SolverKind::Z3Binary => {
                cmd.args(["-smt2", "-in"]);
                if let Some(ms) = ms {
                    cmd.arg(format!("-t:{ms}"));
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
            // The process oracle only confirms verdicts; its models are not parsed (the in-process
            // Z3 supplies counterexamples).
            "sat" => Validity::Invalid(Counterexample {
                values: BTreeMap::new(),
            }),
            "unknown" | "timeout" | "" => Validity::Unknown(format!(
                "{}: {}",
                self.binary,
                if first.is_empty() {
                    String::from_utf8_lossy(&out.stderr).trim().to_string()
                } else {
                    first.to_string()
                }
            )),
            other => {
                return Err(SmtError::Solver(format!(
                    "{}: unexpected answer {other}",
                    self.binary
                )))
            }
        })
    }
}

fn has_quantifier(f: &Formula) -> bool {
    match f {
        Formula::Forall(..) | Formula::Exists(..) => true,
        Formula::Not(a) => has_quantifier(a),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            has_quantifier(a) || has_quantifier(b)
        }
        _ => false,
    }
}
