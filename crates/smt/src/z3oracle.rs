//! The Z3 arithmetic oracle (in-process, through the pinned `z3` crate).
//!
//! Quantifier-free goals go to `qfnra-nlsat`, Z3's complete procedure for nonlinear real arithmetic;
//! goals with quantifiers go to Z3's default solver (which runs `nlqsat` for quantified NRA).
//! A verdict of `Valid` comes only from an `unsat` answer on the negated goal.

use crate::{smtlib, value, ArithOracle, Counterexample, QueryOptions, SmtError, Validity};
use logic::ast::Formula;
use std::collections::BTreeMap;
use z3::ast::Real;
use z3::{Params, SatResult, Solver, Tactic};

/// Z3 behind the [`ArithOracle`] interface. The Z3 context of the `z3` crate is thread-local, so one
/// oracle can be shared by reference across threads (each thread talks to its own context).
#[derive(Clone, Debug, Default)]
pub struct Z3Oracle;

impl Z3Oracle {
    pub fn new() -> Self {
        Z3Oracle
    }

    /// Is `formula` satisfiable? Returns a model when it is.
    pub fn satisfiable(
        &self,
        formula: &Formula,
        opts: &QueryOptions,
    ) -> Result<Option<Result<Counterexample, String>>, SmtError> {
        let (script, vars) = smtlib::to_smtlib_assertion(formula)?;
        let quantified = has_quantifier(formula);
        let solver = if quantified {
            let s = Solver::new();
            if let Some(t) = opts.timeout {
                let mut p = Params::new();
                p.set_u32("timeout", t.as_millis().min(u32::MAX as u128) as u32);
                s.set_params(&p);
            }
            s
        } else {
            let tactic = Tactic::new("qfnra-nlsat");
            let tactic = match opts.timeout {
                Some(t) => tactic.try_for(t),
                None => tactic,
            };
            tactic.solver()
        };
        solver.from_string(script);
        match solver.check() {
            SatResult::Unsat => Ok(None),
            SatResult::Unknown => Ok(Some(Err(solver
                .get_reason_unknown()
                .unwrap_or_else(|| "unknown".to_string())))),
            SatResult::Sat => {
                let model = solver
                    .get_model()
                    .ok_or_else(|| SmtError::Solver("sat without a model".into()))?;
                let mut values = BTreeMap::new();
                for v in vars {
                    // `|v|` in the script and `v` here name the same SMT-LIB symbol.
                    let c = Real::new_const(v.as_str());
                    let val = model
                        .eval(&c, true)
                        .ok_or_else(|| SmtError::Solver(format!("no model value for {v}")))?;
                    let text = val.to_string();
                    let parsed =
                        value::parse_z3_value(&text, val.approx_f64()).ok_or_else(|| {
                            SmtError::Solver(format!("cannot read model value `{text}` for {v}"))
                        })?;
                    values.insert(v, parsed);
                }
                Ok(Some(Ok(Counterexample { values })))
            }
        }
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

impl ArithOracle for Z3Oracle {
    fn valid(&self, formula: &Formula, opts: &QueryOptions) -> Result<Validity, SmtError> {
        let negated = Formula::Not(Box::new(formula.clone()));
        Ok(match self.satisfiable(&negated, opts)? {
            None => Validity::Valid,
            Some(Ok(cex)) => Validity::Invalid(cex),
            Some(Err(reason)) => Validity::Unknown(reason),
        })
    }
}
