//! `dlguard monitor`: ModelPlex monitor synthesis, export, and checks.

use super::{read_file, CmdResult, Failure};
use logic::ast::{Formula, Program};
use logic::Entry;
use modelplex::cases::CaseVerdict;
use modelplex::export_spec;
use modelplex::simplified::{EquivalenceVerdict, SimplifiedCheck};
use modelplex::{bound_vars, check_correctness, post_name, synthesize, Monitor, MonitorKind};
use smt::{Counterexample, QueryOptions, Z3Oracle};
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    /// Controller monitor: the plant is skipped.
    Ctrl,
    /// Model monitor: the plant is solved.
    Model,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Emit {
    /// The monitor as a dL formula.
    Formula,
    /// A KeYmaera X archive for `dlguard verify --spec-kyx`: with --invariant, `bounds &
    /// invariant -> exported monitor` over the observed variables and outputs (proved sufficient
    /// at export); without, the raw `assumptions -> monitor`, which still mentions the prior
    /// state and the chosen post-state variables.
    Spec,
    /// Rust source: a pure function over f64 inputs with outward-rounded interval evaluation.
    Rust,
}

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard monitor models/highway/abz25.kyx --entry \"ABZ/NN controller step\" --kind ctrl\n  dlguard monitor models/highway/abz25.kyx --entry \"ABZ/NN controller step\" --kind ctrl \\\n      --rename y1post=x1post,y2post=x2post,y3post=x3post \\\n      --check-against ../shared/abz25/spec/versaille-property.txt\n  dlguard monitor models/highway/abz25.kyx --entry \"ABZ/NN controller step\" --emit rust > monitor.rs\n  dlguard monitor models/highway/abz25.kyx --entry \"ABZ/NN controller step\" --emit spec \\\n      --invariant invariantSimplified --input-bounds BOUNDS \\\n      --rename y1post=x1post,y2post=x2post,y3post=x3post > monitor.kyx\n  dlguard verify --net NET.onnx --spec-kyx monitor.kyx --entry \"ABZ/NN controller step monitor\" \\\n      --fixed ../shared/abz25/spec/fixed-bmin --mapping ../shared/abz25/spec/mapping\n\nExit status with --check-against: 0 proved, 1 refuted (a counterexample is printed), 3 unknown;\n2 on bad input. With --emit spec --invariant: 3 when the export is refused (a side condition not\nproved, or a variable the network does not observe left in the property)."
)]
pub struct Args {
    /// The .kyx archive.
    pub file: PathBuf,
    /// Read the file as legacy KeYmaera X 4 syntax only (by default the syntax is detected).
    #[arg(long)]
    pub legacy: bool,
    /// The archive entry whose program is monitored.
    #[arg(long)]
    pub entry: String,
    /// A program defined in the entry (`HP name ::= ...`); default: the program of the first box
    /// modality of the entry's problem (the loop body for a loop).
    #[arg(long)]
    pub program: Option<String>,
    #[arg(long, value_enum, default_value = "ctrl")]
    pub kind: Kind,
    /// Monitored variables (comma-separated); default: the variables the program writes.
    #[arg(long, value_delimiter = ',')]
    pub vars: Vec<String>,
    #[arg(long, value_enum, default_value = "formula")]
    pub emit: Emit,
    /// Rename variables of the monitor, e.g. `y1post=x1post` (the artifact's output names).
    #[arg(long, value_delimiter = ',')]
    pub rename: Vec<String>,
    /// Check the monitor against the formula in FILE, or the problem of the one entry of FILE.kyx
    /// (see --help for the exit status). For
    /// `pre -> post`, proves `context -> ((pre -> post) <-> \forall q (inv -> monitor))` (the
    /// paper's Lemma "Simplified NN Verification"); otherwise `context -> (monitor <-> FILE)`.
    #[arg(long)]
    pub check_against: Option<PathBuf>,
    /// Predicate of the entry holding the context assumptions (default: `monitorContext` if the
    /// entry defines it, else `true`).
    #[arg(long)]
    pub context: Option<String>,
    /// Variables quantified on the model side of the check (default: those of the invariant and
    /// monitor that the checked formula and the context do not mention).
    #[arg(long, value_delimiter = ',')]
    pub quantify: Vec<String>,
    /// Also prove the monitor correct: `assumptions & monitor -> <program>(xpost = x)`.
    #[arg(long)]
    pub prove_correct: bool,
    /// Per-query time limit in seconds.
    #[arg(long, default_value_t = 60)]
    pub timeout: u64,
    /// With `--emit spec`: the simplified invariant over the variables the network observes, a
    /// predicate `NAME(params)` of the entry or (if the entry has none) of exactly one other entry
    /// of the archive. The exported property is then `bounds & invariant -> exported monitor`, with
    /// the context's post-state choices eliminated and two side conditions proved by Z3:
    /// (a) `assumptions & context -> invariant`, (b) `context & invariant & exported -> monitor`.
    /// Exit status 3 (nothing emitted) when the export is refused.
    #[arg(long, value_name = "NAME")]
    pub invariant: Option<String>,
    /// With `--emit spec --invariant`: a formula over the network's input (and output) names that
    /// bounds every input (the verifier needs a box; the artifact's property also orders the other
    /// cars). It is conjoined to the precondition as an assumption about the observations.
    #[arg(long, value_name = "FILE")]
    pub input_bounds: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn find_program(entry: &Entry, name: Option<&str>) -> Result<Program, Failure> {
    if let Some(n) = name {
        if entry.definition(n).is_none() {
            return Err(Failure::input(format!(
                "error: entry `{}` defines no program `{n}`",
                entry.name
            )));
        }
        return entry
            .expand_program(&Program::Const(n.to_string()))
            .map_err(Failure::from);
    }
    let problem = entry.expanded_problem()?;
    first_box(&problem).ok_or_else(|| {
        Failure::input(format!(
            "error: the problem of `{}` has no box modality; name a program with --program",
            entry.name
        ))
    })
}

fn first_box(f: &Formula) -> Option<Program> {
    match f {
        Formula::Box(p, _) => Some(match &**p {
            Program::Loop(body, _) => (**body).clone(),
            other => other.clone(),
        }),
        Formula::Imply(a, b) | Formula::And(a, b) | Formula::Or(a, b) | Formula::Equiv(a, b) => {
            first_box(b).or_else(|| first_box(a))
        }
        Formula::Not(a) | Formula::Forall(_, a) | Formula::Exists(_, a) => first_box(a),
        _ => None,
    }
}

/// The antecedent of the entry's problem `A -> [α]P` (the monitor's assumptions).
fn assumptions(entry: &Entry) -> Result<Formula, Failure> {
    Ok(match entry.expanded_problem()? {
        Formula::Imply(a, _) => *a,
        _ => Formula::True,
    })
}

fn renamer(pairs: &[String]) -> Result<Vec<(String, String)>, Failure> {
    pairs
        .iter()
        .map(|p| {
            let (a, b) = p.split_once('=').ok_or_else(|| {
                Failure::input(format!("error: --rename expects old=new pairs, got `{p}`"))
            })?;
            for n in [a, b] {
                if !logic::lexer::valid_identifier(n.trim()) {
                    return Err(Failure::input(format!(
                        "error: --rename: `{n}` is not an identifier"
                    )));
                }
            }
            Ok((a.trim().to_string(), b.trim().to_string()))
        })
        .collect()
}

fn rename(f: &Formula, pairs: &[(String, String)]) -> Formula {
    let map: std::collections::HashMap<String, logic::Term> = pairs
        .iter()
        .map(|(a, b)| (a.clone(), logic::Term::Var(b.clone())))
        .collect();
    if map.is_empty() {
        return f.clone();
    }
    let s = logic::subst::Subst {
        vars: map,
        ..Default::default()
    };
    // Monitors are first order, so no substitution can clash with a program.
    logic::subst::subst_formula(f, &s).unwrap_or_else(|_| f.clone())
}

fn free(f: &Formula) -> BTreeSet<String> {
    modelplex::free_vars(f)
}

fn show_cex(c: &Counterexample) -> String {
    c.values
        .iter()
        .map(|(k, v)| format!("  {k} = {v}"))
        .collect::<Vec<_>>()
        .join("\n")
}

pub fn run(args: Args) -> CmdResult {
    let src = read_file(&args.file)?;
    let file = args.file.display().to_string();
    let archive = logic::archive::read_archive(&file, &src, super::syntax(args.legacy))?;
    let entry = archive
        .entries
        .iter()
        .find(|e| e.name == args.entry)
        .ok_or_else(|| {
            let names: Vec<&str> = archive.entries.iter().map(|e| e.name.as_str()).collect();
            Failure::input(format!(
                "error: {file} has no entry `{}`; entries: {}",
                args.entry,
                names.join(", ")
            ))
        })?;
    entry.check()?;
    let program = find_program(entry, args.program.as_deref())?;
    let vars: Vec<String> = if args.vars.is_empty() {
        bound_vars(&program).into_iter().collect()
    } else {
        args.vars.clone()
    };
    let kind = match args.kind {
        Kind::Ctrl => MonitorKind::Controller,
        Kind::Model => MonitorKind::Model,
    };
    let started = Instant::now();
    let monitor: Monitor =
        synthesize(&program, &vars, kind).map_err(|e| Failure::input(format!("error: {e}")))?;
    let renames = renamer(&args.rename)?;
    // Renaming a name the monitor does not have is a typo, not a no-op.
    let monitor_names = logic::symbols::names_in_formula(&monitor.formula);
    if let Some((a, _)) = renames.iter().find(|(a, _)| !monitor_names.contains(a)) {
        let mut known: Vec<&String> = monitor_names.iter().collect();
        known.truncate(30);
        return Err(Failure::input(format!(
            "error: --rename: the monitor has no variable `{a}` (it has {})",
            known
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let mon = rename(&monitor.formula, &renames);
    let opts = QueryOptions {
        timeout: Some(super::seconds("--timeout", args.timeout as f64)?),
    };
    let oracle = Z3Oracle::shared_context();
    let assume = assumptions(entry)?;

    let mut json = serde_json::json!({
        "entry": entry.name,
        "kind": format!("{:?}", kind),
        "monitored": vars,
        "post_variables": vars.iter().map(|v| post_name(v)).collect::<Vec<_>>(),
        "monitor": logic::printer::print_formula(&mon),
        "synthesis_s": started.elapsed().as_secs_f64(),
    });
    let mut code = 0;
    let mut report = String::new();

    if args.prove_correct {
        let t = Instant::now();
        let v = check_correctness(&monitor, &assume, &oracle, &opts);
        let (status, detail) = match &v {
            CaseVerdict::Valid { leaves } => ("proved", format!("{leaves} cases")),
            CaseVerdict::Invalid(c) => ("refuted", show_cex(c)),
            CaseVerdict::Unknown(r) => ("unknown", r.clone()),
        };
        report.push_str(&format!("correctness: {status} ({detail})\n"));
        json["correctness"] = serde_json::json!({"status": status, "detail": detail, "time_s": t.elapsed().as_secs_f64()});
        if status != "proved" {
            code = 3;
        }
    }

    if let Some(path) = &args.check_against {
        let text = read_file(path)?;
        let target = if path.extension().is_some_and(|e| e == "kyx") {
            // An archive with one entry: its (expanded) problem, e.g. the simplified NN
            // property of models/highway/abz25-nn-property.kyx.
            let a = logic::parse_archive(&path.display().to_string(), &text)?;
            match a.entries.as_slice() {
                [e] => e.expanded_problem()?,
                es => {
                    return Err(Failure::input(format!(
                    "error: {}: --check-against takes an archive with one entry, this one has {}",
                    path.display(),
                    es.len()
                )))
                }
            }
        } else {
            logic::parse_formula(&text).map_err(|d| {
                let mut d = d;
                d.file = path.display().to_string();
                Failure::from(d)
            })?
        };
        let ctx_name = args.context.clone().or_else(|| {
            entry
                .predicate("monitorContext")
                .map(|_| "monitorContext".to_string())
        });
        let ctx = match &ctx_name {
            Some(n) => rename(&entry.expand_predicate(n, &[])?, &renames),
            None => Formula::True,
        };
        let t = Instant::now();
        let (status, detail, cex) = match &target {
            Formula::Imply(pre, post) => {
                let inv = assume.clone();
                let quantified: Vec<String> = if args.quantify.is_empty() {
                    let mut q: BTreeSet<String> = free(&inv);
                    q.extend(free(&mon));
                    for f in [&**pre, &**post, &ctx] {
                        for v in free(f) {
                            q.remove(&v);
                        }
                    }
                    q.into_iter().collect()
                } else {
                    args.quantify.clone()
                };
                let check = SimplifiedCheck {
                    ctx: &ctx,
                    pre,
                    post,
                    inv: &inv,
                    mon: &mon,
                    quantified: &quantified,
                };
                match check.run(&oracle, &opts) {
                    EquivalenceVerdict::Proved { leaves, witnesses } => (
                        "proved",
                        format!(
                            "context -> ((pre -> post) <-> \\forall {} (invariant -> monitor)); {leaves} arithmetic cases; witnesses {}",
                            quantified.join(","),
                            witnesses
                                .iter()
                                .map(|(k, v)| format!("{k}:={}", logic::printer::print_term(v)))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                        None,
                    ),
                    EquivalenceVerdict::Refuted(c) => ("refuted", String::new(), Some(c)),
                    EquivalenceVerdict::Unknown(r) => ("unknown", r, None),
                }
            }
            other => {
                let goal = Formula::Equiv(Box::new(mon.clone()), Box::new(other.clone()));
                let mut prover = modelplex::cases::CaseProver::new(&oracle, opts.clone());
                match prover.prove(vec![ctx.clone()], goal) {
                    CaseVerdict::Valid { leaves } => (
                        "proved",
                        format!("context -> (monitor <-> formula); {leaves} arithmetic cases"),
                        None,
                    ),
                    CaseVerdict::Invalid(c) => ("refuted", String::new(), Some(c)),
                    CaseVerdict::Unknown(r) => ("unknown", r, None),
                }
            }
        };
        report.push_str(&format!("check against {}: {status}", path.display()));
        if !detail.is_empty() {
            report.push_str(&format!(" ({detail})"));
        }
        report.push('\n');
        if let Some(c) = &cex {
            report.push_str("counterexample:\n");
            report.push_str(&show_cex(c));
            report.push('\n');
        }
        json["check"] = serde_json::json!({
            "against": path.display().to_string(),
            "status": status,
            "detail": detail,
            "time_s": t.elapsed().as_secs_f64(),
            "counterexample": cex.as_ref().map(|c| c.values.iter().map(|(k, v)| (k.clone(), v.to_string())).collect::<std::collections::BTreeMap<_, _>>()),
        });
        code = match status {
            "proved" if code == 0 => 0,
            "refuted" => 1,
            _ => 3,
        };
    }

    let body = match args.emit {
        Emit::Formula => logic::printer::print_formula(&mon),
        Emit::Rust => {
            modelplex::emit::to_rust(&mon).map_err(|e| Failure::input(format!("error: {e}")))?
        }
        Emit::Spec => match &args.invariant {
            None => spec_archive(entry, &assume, &mon),
            Some(inv_name) => {
                let t = Instant::now();
                let ctx = context_formula(entry, args.context.as_deref())?;
                let invariant = find_invariant(&archive, entry, inv_name)?;
                let bounds = match &args.input_bounds {
                    Some(p) => {
                        let b = read_formula(p)?;
                        // Contradictory bounds would make every exported property vacuous.
                        let none_fits = Formula::Not(Box::new(b.clone()));
                        if let Ok(smt::Validity::Valid) =
                            smt::ArithOracle::valid(&oracle, &none_fits, &opts)
                        {
                            return Err(Failure::input(format!(
                                "error: {}: the input bounds are contradictory: no input satisfies them",
                                p.display()
                            )));
                        }
                        Some(b)
                    }
                    None => None,
                };
                let post: Vec<String> = vars.iter().map(|v| post_name(v)).collect();
                let input = export_spec::ExportInput {
                    monitor: &monitor.formula,
                    post_vars: &post,
                    context: &ctx.1,
                    model_assumptions: &assume,
                    invariant: &invariant,
                };
                match export_spec::export(&input, &oracle, &opts) {
                    Ok(spec) => {
                        json["export"] = export_json(&spec, &ctx.0, inv_name, t);
                        for c in &spec.side_conditions {
                            report.push_str(&format!(
                                "export: {} proved ({} cases, {:.1} s)\n",
                                c.name, c.cases, c.time_s
                            ));
                        }
                        for b in spec.branches.iter().filter(|b| b.dead) {
                            eprintln!(
                                "warning: under the guard `{}` the monitor rejects the context's choice in every invariant state",
                                b.guard
                            );
                        }
                        exported_archive(
                            entry,
                            &spec,
                            &ExportNames {
                                context: &ctx.0,
                                invariant_name: inv_name,
                                invariant: &invariant,
                                bounds: bounds.as_ref(),
                                bounds_file: args.input_bounds.as_deref(),
                                renames: &renames,
                            },
                        )?
                    }
                    Err(e) => {
                        eprintln!("error: export refused: {e}");
                        if args.json {
                            json["export"] =
                                serde_json::json!({"status": "refused", "reason": e.to_string()});
                            println!("{}", serde_json::to_string_pretty(&json).expect("json"));
                        }
                        return Ok(3);
                    }
                }
            }
        },
    };
    if args.json {
        json["emitted"] = serde_json::Value::String(body);
        println!("{}", serde_json::to_string_pretty(&json).expect("json"));
    } else {
        println!("{}", body.trim_end());
        if !report.is_empty() {
            eprint!("{report}");
        }
    }
    Ok(code)
}

/// The context predicate's name and its expansion (default `monitorContext` when defined).
fn context_formula(entry: &Entry, name: Option<&str>) -> Result<(String, Formula), Failure> {
    let name = match name {
        Some(n) => n.to_string(),
        None if entry.predicate("monitorContext").is_some() => "monitorContext".to_string(),
        None => {
            return Err(Failure::input(format!(
                "error: --emit spec --invariant needs the context assumptions: entry `{}` defines no `monitorContext`; name a predicate with --context",
                entry.name
            )))
        }
    };
    if entry.predicate(&name).is_none() {
        return Err(Failure::input(format!(
            "error: entry `{}` defines no predicate `{name}` (--context)",
            entry.name
        )));
    }
    let f = entry.expand_predicate(&name, &[])?;
    Ok((name, f))
}

/// The invariant predicate applied to its own parameter names, from the monitored entry or else
/// from the one other entry of the archive that defines it.
fn find_invariant(archive: &logic::Archive, entry: &Entry, name: &str) -> Result<Formula, Failure> {
    let owner = if entry.predicate(name).is_some() {
        entry
    } else {
        let owners: Vec<&Entry> = archive
            .entries
            .iter()
            .filter(|e| e.predicate(name).is_some())
            .collect();
        match owners.as_slice() {
            [one] => *one,
            [] => {
                return Err(Failure::input(format!(
                    "error: --invariant: no entry of the archive defines a predicate `{name}`"
                )))
            }
            many => {
                return Err(Failure::input(format!(
                    "error: --invariant: `{name}` is defined in several entries ({}); define it in `{}`",
                    many.iter().map(|e| e.name.as_str()).collect::<Vec<_>>().join(", "),
                    entry.name
                )))
            }
        }
    };
    let def = owner.predicate(name).expect("found above");
    let mut args = Vec::new();
    for p in def.params.iter().flatten() {
        match &p.name {
            Some(n) => args.push(logic::Term::Var(n.clone())),
            None => {
                return Err(Failure::input(format!(
                    "error: --invariant: `{name}` in entry `{}` has an unnamed parameter; name its parameters after the observed variables",
                    owner.name
                )))
            }
        }
    }
    Ok(owner.expand_predicate(name, &args)?)
}

fn read_formula(path: &std::path::Path) -> Result<Formula, Failure> {
    let text = read_file(path)?;
    logic::parser::parse_formula_in(&path.display().to_string(), &text).map_err(Failure::from)
}

fn export_json(
    spec: &export_spec::ExportedSpec,
    context: &str,
    invariant: &str,
    started: Instant,
) -> serde_json::Value {
    serde_json::json!({
        "status": "proved",
        "context": context,
        "invariant": invariant,
        "eliminated": spec.eliminated,
        "outputs": spec.outputs,
        "equations": spec.equations,
        "branches": spec.branches,
        "side_conditions": spec.side_conditions,
        "monitor": logic::printer::print_formula(&spec.monitor),
        "time_s": started.elapsed().as_secs_f64(),
    })
}

struct ExportNames<'a> {
    context: &'a str,
    invariant_name: &'a str,
    invariant: &'a Formula,
    bounds: Option<&'a Formula>,
    bounds_file: Option<&'a std::path::Path>,
    renames: &'a [(String, String)],
}

/// The archive `bounds & invariant -> exported` for `dlguard verify --spec-kyx`, with what was
/// proved and what is assumed in its header.
fn exported_archive(
    entry: &Entry,
    spec: &export_spec::ExportedSpec,
    n: &ExportNames,
) -> Result<String, Failure> {
    // The renames move the model's names to the network's (e.g. `y1post=x1post`); the input
    // bounds are already written in the network's names and are not renamed. A rename onto a
    // name the model side already uses would merge two variables.
    let model_side = Formula::Imply(
        Box::new(n.invariant.clone()),
        Box::new(spec.monitor.clone()),
    );
    let used = free(&model_side);
    for (old, new) in n.renames {
        let moved_away = n.renames.iter().any(|(o, _)| o == new);
        if used.contains(new) && !moved_away && old != new {
            return Err(Failure::input(format!(
                "error: --rename {old}={new}: `{new}` already occurs in the exported property"
            )));
        }
    }
    let (inv, mon) = match rename(&model_side, n.renames) {
        Formula::Imply(a, b) => (*a, *b),
        _ => unreachable!("renaming keeps the implication"),
    };
    let pre = match n.bounds {
        Some(b) => Formula::And(Box::new(b.clone()), Box::new(inv)),
        None => inv,
    };
    let problem = Formula::Imply(Box::new(pre), Box::new(mon));
    let mut out = format!(
        "/* Generated by `dlguard monitor --emit spec --invariant {}` from entry \"{}\":\n   {}{} -> exported controller monitor.\n   Eliminated by the context `{}`: {}.\n   Proved by Z3 at export:\n",
        n.invariant_name,
        entry.name,
        n.bounds_file
            .map(|p| format!("input bounds ({}) & ", p.display()))
            .unwrap_or_default(),
        n.invariant_name,
        n.context,
        spec.eliminated.join(", "),
    );
    for c in &spec.side_conditions {
        out.push_str(&format!("     {} ({} cases)\n", c.name, c.cases));
    }
    out.push_str(&format!(
        "   Assumed, not proved: the context `{}` (the software around the network){}. */\n",
        n.context,
        if n.bounds.is_some() {
            " and the input bounds"
        } else {
            ""
        }
    ));
    out.push_str(&archive_body(entry, &problem));
    Ok(out)
}

/// A self-contained archive whose problem is `assumptions -> monitor`: constants (symbols the
/// entry declares in Definitions) stay constants, everything else becomes a program variable.
fn spec_archive(entry: &Entry, assume: &Formula, mon: &Formula) -> String {
    let problem = Formula::Imply(Box::new(assume.clone()), Box::new(mon.clone()));
    let mut out = format!(
        "/* Generated by `dlguard monitor --emit spec` from entry \"{}\": assumptions -> monitor. */\n",
        entry.name
    );
    out.push_str(&archive_body(entry, &problem));
    out
}

/// `ArchiveEntry "<entry> monitor"` with `problem`: constants (symbols the entry declares in
/// Definitions) stay constants, everything else becomes a program variable.
fn archive_body(entry: &Entry, problem: &Formula) -> String {
    let mut names = free(problem).into_iter().collect::<Vec<_>>();
    names.sort();
    let (consts, vars): (Vec<String>, Vec<String>) = names
        .into_iter()
        .partition(|n| entry.definition(n).is_some() && !entry.is_program_var(n));
    let mut out = String::new();
    out.push_str(&format!("ArchiveEntry \"{} monitor\"\n", entry.name));
    if !consts.is_empty() {
        out.push_str("  Definitions\n");
        for c in &consts {
            out.push_str(&format!("    Real {c};\n"));
        }
        out.push_str("  End.\n");
    }
    out.push_str("  ProgramVariables\n");
    for v in &vars {
        out.push_str(&format!("    Real {v};\n"));
    }
    out.push_str("  End.\n  Problem\n    ");
    out.push_str(&logic::printer::print_formula(problem));
    out.push_str("\n  End.\nEnd.\n");
    out
}
