//! `dlguard parse`: print the normalised archive or its JSON AST.

use super::CmdResult;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard parse models/highway/abz25.kyx\n  dlguard parse models/highway/abz25.kyx --json [--pretty]\n  dlguard parse monitor.kyx --problem \"ABZ/NN controller step monitor\" > property.txt\n  dlguard parse --legacy old.kyx > new.kyx"
)]
pub struct Args {
    /// The .kyx archive to parse.
    pub file: PathBuf,
    /// Print the AST as JSON (compact, streamed: its size is linear in the archive's).
    #[arg(long)]
    pub json: bool,
    /// With --json: indent the output (its size then grows with the nesting depth).
    #[arg(long, requires = "json")]
    pub pretty: bool,
    /// Read the file as legacy KeYmaera X 4 syntax only (by default the syntax is detected; the
    /// output is always the current syntax, so `dlguard parse old.kyx > new.kyx` converts).
    #[arg(long)]
    pub legacy: bool,
    /// Print only this entry's problem, definitions expanded (what `verify --spec-kyx` reads;
    /// the text is a formula `verify --spec` and `dlguard-certcheck` accept).
    #[arg(long, value_name = "ENTRY", conflicts_with = "json")]
    pub problem: Option<String>,
}

pub fn run(args: Args) -> CmdResult {
    let src = super::read_file(&args.file)?;
    let file = args.file.display().to_string();
    let archive = logic::archive::read_archive(&file, &src, super::syntax(args.legacy))?;
    if let Some(name) = &args.problem {
        let Some(entry) = archive.entries.iter().find(|e| &e.name == name) else {
            let names: Vec<&str> = archive.entries.iter().map(|e| e.name.as_str()).collect();
            return Err(super::Failure::input(format!(
                "error: {file}: no entry named \"{name}\" (entries: {})",
                names.join(", ")
            )));
        };
        let problem = entry.expanded_problem().map_err(super::Failure::from)?;
        super::check::write_stdout(&(logic::printer::print_formula(&problem) + "\n"));
        return Ok(0);
    }
    if args.json {
        use std::io::Write;
        let mut out = std::io::BufWriter::new(std::io::stdout().lock());
        let written = if args.pretty {
            serde_json::to_writer_pretty(&mut out, &archive)
        } else {
            serde_json::to_writer(&mut out, &archive)
        };
        // A closed pipe (`| head`) is not an error of the input; other failures are reported.
        match written.map_err(std::io::Error::from).and_then(|_| {
            writeln!(out)?;
            out.flush()
        }) {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                return Err(super::Failure::input(format!("error: writing JSON: {e}")));
            }
            _ => {}
        }
    } else {
        super::check::write_stdout(&logic::printer::print_archive(&archive));
    }
    Ok(0)
}
