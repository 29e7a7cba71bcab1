//! `dlguard verify`: network verification.

use super::CmdResult;

#[derive(clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> CmdResult {
    Err(super::Failure::input("dlguard verify: not implemented yet"))
}
