//! `dlguard parse`: print the normalised archive or its JSON AST.

use super::CmdResult;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard parse models/highway/abz25.kyx\n  dlguard parse models/highway/abz25.kyx --json\n  dlguard parse --legacy old.kyx > new.kyx"
)]
pub struct Args {
    /// The .kyx archive to parse.
    pub file: PathBuf,
    /// Print the AST as JSON.
    #[arg(long)]
    pub json: bool,
    /// Read the legacy KeYmaera X 4 archive syntax; the output is in the current syntax.
    #[arg(long)]
    pub legacy: bool,
}

pub fn run(args: Args) -> CmdResult {
    let src = super::read_file(&args.file)?;
    let file = args.file.display().to_string();
    let archive = if args.legacy {
        logic::archive::parse_archive_legacy(&file, &src)?
    } else {
        logic::parse_archive(&file, &src)?
    };
    if args.json {
        let json = serde_json::to_string_pretty(&archive)
            .map_err(|e| super::Failure::input(format!("error: cannot encode JSON: {e}")))?;
        super::check::write_stdout(&format!("{json}\n"));
    } else {
        super::check::write_stdout(&logic::printer::print_archive(&archive));
    }
    Ok(0)
}
