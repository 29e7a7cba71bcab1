//! `dlguard check`: parse, expand definitions, type-check, list entries.

use super::CmdResult;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard check models/highway/abz25.kyx\n  dlguard check models/highway/abz25.kyx --json\n  dlguard check --legacy crates/logic/tests/data/legacy_stopsign.kyx\n  dlguard check --spec formula --fixed fixed --mapping mapping --json"
)]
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
    /// Read the file as legacy KeYmaera X 4 syntax only (`ProgramVariables. R x. End.`); by
    /// default the syntax is detected.
    #[arg(long)]
    pub legacy: bool,
}

pub fn run(args: Args) -> CmdResult {
    if args.spec.is_some() {
        let files = super::spec::SpecFiles {
            spec: &args.spec,
            fixed: &args.fixed,
            mapping: &args.mapping,
        };
        return super::spec::check_spec(files, args.json);
    }
    let path = args
        .file
        .as_ref()
        .ok_or_else(|| super::Failure::input("error: dlguard check needs a FILE.kyx or --spec"))?;
    let src = super::read_file(path)?;
    let file = path.display().to_string();
    let archive = logic::archive::read_archive(&file, &src, super::syntax(args.legacy))?;
    let mut entries = Vec::new();
    for e in &archive.entries {
        // Sort/arity check and full expansion (errors exit 2 with the located diagnostic).
        e.expanded_problem()?;
        // Invariants as written: on loops/ODEs of the problem and of the HP definitions.
        let mut invs = logic::expand::collect_invariants(&e.problem);
        for d in e.all_definitions() {
            if let Some(logic::archive::DefBody::Program(p)) = &d.body {
                let wrapped =
                    logic::Formula::Box(Box::new(p.clone()), Box::new(logic::Formula::True));
                invs.extend(logic::expand::collect_invariants(&wrapped));
            }
        }
        let invariants: Vec<String> = invs.iter().map(logic::printer::print_formula).collect();
        entries.push(EntryReport {
            exercise: e.exercise.is_some(),
            name: e.name.clone(),
            label: e.label.clone(),
            kind: e.kind.keyword(),
            variables: e.program_vars.iter().map(|v| v.name.clone()).collect(),
            definitions: e.all_definitions().count(),
            has_tactic: !e.tactics.is_empty(),
            invariants,
        });
    }
    use std::fmt::Write as _;
    let mut out = String::new();
    if args.json {
        let json = serde_json::json!({ "entries": entries });
        out = serde_json::to_string_pretty(&json).expect("JSON of plain data");
        out.push('\n');
    } else {
        let _ = writeln!(
            out,
            "{file}: {} entries, all parsed, expanded and checked",
            entries.len()
        );
        for e in &entries {
            let label = e
                .label
                .as_ref()
                .map(|l| format!(" ({l})"))
                .unwrap_or_default();
            let _ = writeln!(out, "{} \"{}\"{label}", e.kind, e.name);
            if e.exercise {
                let _ = writeln!(
                    out,
                    "  exercise:    its Problem has `__________` placeholders to fill in"
                );
            }
            let _ = writeln!(out, "  variables:   {}", e.variables.join(", "));
            let _ = writeln!(out, "  definitions: {}", e.definitions);
            let _ = writeln!(
                out,
                "  tactic:      {}",
                if e.has_tactic { "yes" } else { "no" }
            );
            if e.invariants.is_empty() {
                let _ = writeln!(out, "  invariants:  none");
            } else {
                let _ = writeln!(out, "  invariants:");
                for i in &e.invariants {
                    let _ = writeln!(out, "    {i}");
                }
            }
        }
    }
    write_stdout(&out);
    Ok(0)
}

#[derive(serde::Serialize)]
struct EntryReport {
    /// An `Exercise` with `__________` placeholders (its problem is not checked).
    exercise: bool,
    name: String,
    label: Option<String>,
    kind: &'static str,
    variables: Vec<String>,
    definitions: usize,
    has_tactic: bool,
    invariants: Vec<String>,
}

/// Writes to stdout; a closed pipe (e.g. `| head`) is not an error worth a panic.
pub(crate) fn write_stdout(s: &str) {
    use std::io::Write;
    let mut lock = std::io::stdout().lock();
    let _ = lock.write_all(s.as_bytes()).and_then(|_| lock.flush());
}
