//! `dlguard parse`: print the normalised archive or its JSON AST.

use super::CmdResult;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  dlguard parse models/highway/abz25.kyx\n  dlguard parse models/highway/abz25.kyx --json")]
pub struct Args {
    /// The .kyx archive to parse.
    pub file: PathBuf,
    /// Print the AST as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(_args: Args) -> CmdResult {
    Err(super::Failure::input("dlguard parse: not implemented yet"))
}
