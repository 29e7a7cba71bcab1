//! The Z3 arithmetic oracle (in-process, through the pinned `z3` crate).
//!
//! Quantifier-free goals go to `qfnra-nlsat`, Z3's complete procedure for nonlinear real arithmetic;
//! goals with quantifiers go to Z3's default solver (which runs `nlqsat` for quantified NRA).
//! A verdict of `Valid` comes only from an `unsat` answer on the negated goal.
//!
//! Reproducibility. Every quantifier-free query runs in a *fresh* Z3 context (quantified ones, which
//! only ModelPlex sends, keep the thread's context and Z3's own timer). With the `z3` crate's shared
//! thread-local context, the internal ids of the variables depend on everything the thread asked
//! before, and nlsat's variable order and search heuristics depend on those ids: the same goal could
//! take 10 ms in one process and time out in another (that was the "Refinement modelNN sometimes
//! undecided" flakiness, together with wall-clock limits under load). Random seeds are Z3's fixed
//! defaults and are also set explicitly. A query may carry an [`Effort`] (Z3's deterministic
//! resource counter) instead of relying on wall-clock time, so that its outcome does not depend on
//! the load of the machine.

use crate::{smtlib, value, ArithOracle, Counterexample, Effort, QueryOptions, SmtError, Validity};
use logic::ast::Formula;
use std::collections::BTreeMap;
use z3::ast::Real;
use z3::{Config, Params, SatResult, Solver, Tactic};

/// Z3 behind the [`ArithOracle`] interface. Z3 contexts are per query or per thread, so one oracle
/// can be shared by reference across threads.
///
/// [`Z3Oracle::new`] runs every quantifier-free query in a fresh context (reproducible, see the
/// module comment); [`Z3Oracle::shared_context`] keeps the thread's context across queries, which
/// ModelPlex's case prover needs: its long sequences of closely related queries ran more than 10×
/// slower with fresh contexts (the monitor-correctness check: 37 s shared, over 13 min fresh).
#[derive(Clone, Debug)]
pub struct Z3Oracle {
    fresh_context: bool,
}

impl Default for Z3Oracle {
    fn default() -> Self {
        Z3Oracle::new()
    }
}

/// What one Z3 query cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryCost {
    /// Z3's resource counter (`rlimit count`) at the end of the query.
    pub rlimit: u64,
}

type SatAnswer = Option<Result<Counterexample, String>>;

impl Z3Oracle {
    pub fn new() -> Self {
        Z3Oracle {
            fresh_context: true,
        }
    }

    /// An oracle whose quantifier-free queries share the calling thread's Z3 context.
    pub fn shared_context() -> Self {
        Z3Oracle {
            fresh_context: false,
        }
    }

    /// Is `formula` satisfiable? Returns a model when it is.
    pub fn satisfiable(
        &self,
        formula: &Formula,
        opts: &QueryOptions,
    ) -> Result<Option<Result<Counterexample, String>>, SmtError> {
        self.satisfiable_within(formula, opts, None).map(|(a, _)| a)
    }

    /// [`Z3Oracle::satisfiable`] with an optional deterministic work limit; also reports the work done.
    pub fn satisfiable_within(
        &self,
        formula: &Formula,
        opts: &QueryOptions,
        effort: Option<Effort>,
    ) -> Result<(SatAnswer, QueryCost), SmtError> {
        let (script, vars) = smtlib::to_smtlib_assertion(formula)?;
        let quantified = formula.has_quantifier();
        // A fresh context per query (see the module comment); its objects never leave the closure.
        let start = std::time::Instant::now();
        let r = if quantified || !self.fresh_context {
            // Quantified goals (ModelPlex) keep the thread's context and Z3's own timer, as
            // before: their run times with a fresh context were not measured yet.
            run_query(&script, &vars, quantified, opts, effort)
        } else {
            z3::with_z3_config(&Config::new(), || {
                run_query(&script, &vars, quantified, opts, effort)
            })
        };
        // Profiling aid: `SMT_DUMP=DIR` writes every query as an SMT-LIB file named by its verdict.
        if let (Some(dir), Ok((a, _))) = (std::env::var_os("SMT_DUMP"), &r) {
            use std::hash::{Hash, Hasher};
            let mut h = std::collections::hash_map::DefaultHasher::new();
            script.hash(&mut h);
            let tag = match a {
                None => "unsat",
                Some(Ok(_)) => "sat",
                Some(Err(_)) => "unknown",
            };
            let file = std::path::Path::new(&dir).join(format!("{tag}-{:016x}.smt2", h.finish()));
            let _ = std::fs::write(file, format!("{script}(check-sat)\n"));
        }
        // Profiling aid: `SMT_TRACE=1` prints wall time and work of every query.
        if std::env::var_os("SMT_TRACE").is_some() {
            if let Ok((a, c)) = &r {
                eprintln!(
                    "[smt] {:.4}s rlimit {} {} {} bytes",
                    start.elapsed().as_secs_f64(),
                    c.rlimit,
                    match a {
                        None => "unsat",
                        Some(Ok(_)) => "sat",
                        Some(Err(_)) => "unknown",
                    },
                    script.len()
                );
            }
        }
        r
    }
}

fn run_query(
    script: &str,
    vars: &[String],
    quantified: bool,
    opts: &QueryOptions,
    effort: Option<Effort>,
) -> Result<(SatAnswer, QueryCost), SmtError> {
    let solver = if quantified {
        Solver::new()
    } else {
        let mut tp = Params::new();
        tp.set_u32("seed", 0);
        Tactic::new("qfnra-nlsat").with(&tp).solver()
    };
    let mut p = Params::new();
    if quantified {
        if let Some(t) = opts.timeout {
            p.set_u32("timeout", t.as_millis().clamp(1, u32::MAX as u128) as u32);
        }
    }
    if let Some(e) = effort {
        p.set_u32("rlimit", e.0.clamp(1, u32::MAX as u64) as u32);
    }
    solver.set_params(&p);
    solver.from_string(script.to_string());
    // The wall-clock limit is enforced here by a watchdog thread that interrupts the context, not by
    // Z3's own `timeout`: Debian's Z3 4.8.12 timer sometimes keeps a finished query waiting until
    // the full timeout has passed (measured: unsat after 178 resource units, returned at 1.006 s
    // of a 1 s limit), which made cheap checks cost their whole limit.
    let ctx = z3::Context::thread_local();
    let handle = ctx.handle();
    // An effort-limited query also stops once its thread has used `EFFORT_CPU_FACTOR` times the
    // effort's reference CPU time: nlsat does not count all of its work in `rlimit` (measured on
    // the model's ODE goals: attempts of 0.12 s and 0.24 s nominal used 0.3 s and 0.6 s of CPU
    // before the resource limit stopped them), and CPU time, unlike wall time, hardly depends on
    // the machine's load. No verdict depends on this: effort-limited queries are quick attempts
    // whose failure only changes the search route.
    let cpu_budget = match (quantified, effort) {
        (false, Some(e)) => ThreadCpuClock::current().map(|c| {
            (
                c,
                c.seconds() + EFFORT_CPU_FACTOR * e.0 as f64 / Effort::UNITS_PER_SECOND as f64,
            )
        }),
        _ => None,
    };
    let verdict = std::thread::scope(|scope| {
        let (done, wait) = std::sync::mpsc::channel::<()>();
        if let (false, Some(limit)) = (quantified, opts.timeout) {
            scope.spawn(move || {
                use std::sync::mpsc::RecvTimeoutError::Timeout;
                let deadline = std::time::Instant::now() + limit;
                // Wait for the wall-clock limit, or poll the querying thread's CPU clock.
                loop {
                    let left = deadline.saturating_duration_since(std::time::Instant::now());
                    if left.is_zero() {
                        break;
                    }
                    let step = if cpu_budget.is_some() {
                        left.min(CPU_POLL)
                    } else {
                        left
                    };
                    if !matches!(wait.recv_timeout(step), Err(Timeout)) {
                        return;
                    }
                    if let Some((clock, until)) = cpu_budget {
                        if clock.seconds() >= until {
                            break;
                        }
                    }
                }
                // Interrupt until the query returns: an interrupt that arrives before
                // `check` has started is cleared by it, so a single one can be lost and
                // leave the query unbounded.
                loop {
                    handle.interrupt();
                    if !matches!(
                        wait.recv_timeout(std::time::Duration::from_millis(10)),
                        Err(Timeout)
                    ) {
                        break;
                    }
                }
            });
        }
        let v = solver.check();
        drop(done);
        v
    });
    let cost = QueryCost {
        rlimit: solver
            .get_statistics()
            .value("rlimit count")
            .map(|v| match v {
                z3::StatisticsValue::UInt(n) => n as u64,
                z3::StatisticsValue::Double(d) => d as u64,
            })
            .unwrap_or(0),
    };
    let answer = match verdict {
        SatResult::Unsat => None,
        SatResult::Unknown => Some(Err(solver
            .get_reason_unknown()
            .unwrap_or_else(|| "unknown".to_string()))),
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
                let parsed = value::parse_z3_value(&text, val.approx_f64()).ok_or_else(|| {
                    SmtError::Solver(format!("cannot read model value `{text}` for {v}"))
                })?;
                values.insert(v.clone(), parsed);
            }
            Some(Ok(Counterexample { values }))
        }
    };
    Ok((answer, cost))
}

/// How many times its reference CPU time an effort-limited query may use (see [`run_query`]).
pub const EFFORT_CPU_FACTOR: f64 = 2.0;

/// How often the watchdog of an effort-limited query reads the query thread's CPU clock.
const CPU_POLL: std::time::Duration = std::time::Duration::from_millis(5);

/// The CPU-time clock of one thread, readable from another.
#[derive(Clone, Copy)]
struct ThreadCpuClock(libc::clockid_t);

impl ThreadCpuClock {
    /// The calling thread's clock.
    fn current() -> Option<Self> {
        let mut id: libc::clockid_t = 0;
        // SAFETY: pthread_self is the calling thread; the call only writes `id`.
        let r = unsafe { libc::pthread_getcpuclockid(libc::pthread_self(), &mut id) };
        (r == 0).then_some(ThreadCpuClock(id))
    }

    /// CPU seconds used by the thread (0 if the clock cannot be read). Read only while the
    /// thread runs its query (the watchdog is scoped inside it).
    fn seconds(self) -> f64 {
        // SAFETY: clock_gettime only writes the struct it is given.
        let mut ts: libc::timespec = unsafe { std::mem::zeroed() };
        if unsafe { libc::clock_gettime(self.0, &mut ts) } != 0 {
            return 0.0;
        }
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    }
}

fn verdict(answer: SatAnswer) -> Validity {
    match answer {
        None => Validity::Valid,
        Some(Ok(cex)) => Validity::Invalid(cex),
        Some(Err(reason)) => Validity::Unknown(reason),
    }
}

impl ArithOracle for Z3Oracle {
    fn valid(&self, formula: &Formula, opts: &QueryOptions) -> Result<Validity, SmtError> {
        self.valid_within(formula, opts, None)
    }

    fn valid_within(
        &self,
        formula: &Formula,
        opts: &QueryOptions,
        effort: Option<Effort>,
    ) -> Result<Validity, SmtError> {
        let negated = Formula::Not(Box::new(formula.clone()));
        Ok(verdict(self.satisfiable_within(&negated, opts, effort)?.0))
    }
}
