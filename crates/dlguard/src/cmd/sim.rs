//! `dlguard sim`: highway simulator traces and benchmarks.

use super::CmdResult;

#[derive(clap::Subcommand)]
pub enum SimCommand {
    /// Run one episode with a given action sequence and print a trace.
    Trace,
    /// Measure policy steps per second.
    Bench,
}

pub fn run(_cmd: SimCommand) -> CmdResult {
    Err(super::Failure::input("dlguard sim: not implemented yet"))
}
