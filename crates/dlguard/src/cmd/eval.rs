//! `dlguard eval`: evaluate a named formula of an entry at a point.

use super::CmdResult;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  dlguard eval models/highway/abz25.kyx --entry \"ABZ/Safety - Back\" --formula Hback --at xf=0,vf=20,xl=60,vl=20 --exact")]
pub struct Args {
    /// The .kyx archive.
    pub file: PathBuf,
    /// The archive entry whose definitions are used.
    #[arg(long)]
    pub entry: String,
    /// A predicate defined in the entry (or `problem` for the entry's problem).
    #[arg(long)]
    pub formula: String,
    /// The point: comma-separated `name=value` pairs (decimals are exact).
    #[arg(long)]
    pub at: String,
    /// Evaluate in exact rationals.
    #[arg(long, conflicts_with = "interval")]
    pub exact: bool,
    /// Evaluate in outward-rounded intervals.
    #[arg(long)]
    pub interval: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(_args: Args) -> CmdResult {
    Err(super::Failure::input("dlguard eval: not implemented yet"))
}
