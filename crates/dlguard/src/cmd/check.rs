//! `dlguard check`: parse, expand definitions, type-check, list entries.

use super::CmdResult;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  dlguard check models/highway/abz25.kyx\n  dlguard check models/highway/abz25.kyx --json\n  dlguard check --spec formula --fixed fixed --mapping mapping --json")]
pub struct Args {
    /// The .kyx archive to check.
    #[arg(required_unless_present = "spec")]
    pub file: Option<PathBuf>,
    /// NCubeV formula file (instead of a .kyx archive).
    #[arg(long, requires_all = ["fixed", "mapping"])]
    pub spec: Option<PathBuf>,
    /// NCubeV `fixed` file of `"name" => value | "expression"` pairs.
    #[arg(long)]
    pub fixed: Option<PathBuf>,
    /// NCubeV `mapping` file of `"var" => (Input|Output, i)` pairs.
    #[arg(long)]
    pub mapping: Option<PathBuf>,
    /// Print machine-readable JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> CmdResult {
    if args.spec.is_some() {
        return super::spec::check_spec(&args);
    }
    Err(super::Failure::input("dlguard check: not implemented yet"))
}
