//! `dlguard sim`: highway simulator traces (`trace`), throughput (`bench`), initial states inside
//! the dL invariant (`initial_states`) and the Euler-crash search (`super::euler_crash`). This
//! module holds the subcommand list and the flag checks they share; the simulator itself is the
//! `highway` crate.

mod bench;
mod initial_states;
mod trace;

use super::{CmdResult, Failure};
pub use bench::BenchArgs;
pub use initial_states::InitialStatesArgs;
pub use trace::TraceArgs;

/// The highest simulation frequency `--sim-freq` accepts (steps per second).
const MAX_SIM_FREQ: u32 = 10_000;

// Parsed once per process; boxing the large variant would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(clap::Subcommand)]
pub enum SimCommand {
    /// Run one episode with a given action sequence and print a trace (one row per policy
    /// step, row 0 after reset; stepping continues after a crash, as in highway-env).
    Trace(TraceArgs),
    /// Measure policy steps per second (15 Hz and 100 Hz, 4 cars, DiscreteAction,
    /// observation included; single thread and all threads).
    Bench(BenchArgs),
    /// Sample initial observations inside the dL invariant (Hback + ordering of cars 3-5),
    /// by rejection over seeded highway-env scenes (the paper's evaluation) or directly.
    InitialStates(InitialStatesArgs),
    /// Find a state inside the invariant where always-brake crashes at 15 Hz but not at 100 Hz
    /// (an Euler crash) and draw the gap over time at both.
    EulerCrash(super::euler_crash::EulerCrashArgs),
}

pub fn run(cmd: SimCommand) -> CmdResult {
    match cmd {
        SimCommand::Trace(a) => trace::trace(a),
        SimCommand::Bench(a) => bench::bench(a),
        SimCommand::InitialStates(a) => initial_states::initial_states(a),
        SimCommand::EulerCrash(a) => super::euler_crash::run(a),
    }
}

fn parse_list<T: std::str::FromStr>(flag: &str, s: &str) -> Result<Vec<T>, Failure> {
    if s.trim().is_empty() {
        return Ok(Vec::new());
    }
    s.split(',')
        .enumerate()
        .map(|(k, item)| {
            item.trim().parse::<T>().map_err(|_| {
                Failure::input(format!(
                    "error: --{flag}: element {} ({:?}) is not a valid {}",
                    k + 1,
                    item.trim(),
                    std::any::type_name::<T>()
                ))
            })
        })
        .collect()
}

fn finite(flag: &str, v: f64) -> Result<f64, Failure> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Failure::input(format!(
            "error: --{flag}: {v} is not a finite number"
        )))
    }
}
