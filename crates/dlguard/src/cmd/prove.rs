//! `dlguard prove`: prove archive entries with the `prover` crate (kernel + Z3, optionally
//! cross-checked by a second solver process).

use super::{CmdResult, Failure};
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard prove models/highway/abz25.kyx\n  dlguard prove models/highway/abz25.kyx --entry \"ABZ/Safety - Back\" --json\n  dlguard prove models/highway/abz25.kyx --cross-check\n  dlguard prove car.kyx --invariant \"Stopping car=v>=0 & x+v^2/(2*b)<=S\"\n\nTactic blocks are not run. Invariants come from @invariant annotations or --invariant; where a loop or ODE has none, the formulas of the entry's tactic (loop(\"J\", 1), dC, diffInvariant, with old(v)) are tried, then the postcondition and the precondition. Every step is checked by the kernel, so a suggestion can only fail, never prove a false formula. Legacy (KeYmaera X 4) archives are detected."
)]
pub struct Args {
    /// The .kyx archive.
    pub file: PathBuf,
    /// Read the file as legacy KeYmaera X 4 syntax only (by default the syntax is detected).
    #[arg(long)]
    pub legacy: bool,
    /// Prove only the entry with this name (repeatable).
    #[arg(long)]
    pub entry: Vec<String>,
    /// Re-prove every arithmetic goal with a second solver process (cvc5, else the z3 binary) and
    /// fail when the solvers disagree.
    #[arg(long)]
    pub cross_check: bool,
    /// Seconds per arithmetic goal.
    #[arg(long, default_value_t = 30.0)]
    pub timeout: f64,
    /// Seconds per goal and second solver in --cross-check mode.
    #[arg(long, default_value_t = 2.0)]
    pub cross_check_timeout: f64,
    /// Prove every entry on its own (by default, entries reuse modal lemmas proved by earlier
    /// entries of the same run, e.g. the ODE invariance lemma).
    #[arg(long)]
    pub no_reuse: bool,
    /// Loop invariant for an entry, `NAME=FORMULA` (replaces its @invariant; definitions allowed).
    #[arg(long, value_name = "NAME=FORMULA")]
    pub invariant: Vec<String>,
    /// Record every arithmetic query and report, per entry, where the solver time goes (by
    /// verdict, quick vs full attempts, degree; the slowest goals) and the CPU time outside it.
    #[arg(long)]
    pub profile: bool,
    /// Print machine-readable JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> CmdResult {
    let timeout = super::seconds("--timeout", args.timeout)?;
    let cross_check_timeout = super::seconds("--cross-check-timeout", args.cross_check_timeout)?;
    let src = super::read_file(&args.file)?;
    let file = args.file.display().to_string();
    let archive = logic::archive::read_archive(&file, &src, super::syntax(args.legacy))?;
    for name in &args.entry {
        if !archive.entries.iter().any(|e| &e.name == name) {
            let names: Vec<&str> = archive.entries.iter().map(|e| e.name.as_str()).collect();
            return Err(Failure::input(format!(
                "error: {file}: no entry named {name:?} (entries: {})",
                names.join(", ")
            )));
        }
    }
    let mut overrides = Vec::new();
    for spec in &args.invariant {
        let Some((name, formula)) = spec.split_once('=') else {
            return Err(Failure::input(format!(
                "error: --invariant {spec:?}: expected NAME=FORMULA"
            )));
        };
        let Some(entry) = archive.entries.iter().find(|e| e.name == name) else {
            return Err(Failure::input(format!(
                "error: --invariant: no entry named {name:?}"
            )));
        };
        let f = logic::parser::parse_formula_in("--invariant", formula)?;
        let f = entry.expand_formula(&f)?;
        overrides.push((name.to_string(), f));
    }
    let selected: Vec<&logic::Entry> = archive
        .entries
        .iter()
        .filter(|e| args.entry.is_empty() || args.entry.contains(&e.name))
        .collect();
    let bar = indicatif::ProgressBar::new(selected.len() as u64);
    if args.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let lemmas = (!args.no_reuse).then(|| std::sync::Arc::new(prover::LemmaStore::new()));
    let mut reports = Vec::new();
    let mut all_proved = true;
    let mut internal_error = false;
    let mut not_proved = false;
    let mut text = String::new();
    for e in selected {
        bar.set_message(e.name.clone());
        let opts = prover::ProveOptions {
            timeout,
            cross_check: args.cross_check,
            cross_check_timeout,
            lemmas: lemmas.clone(),
            invariant: overrides
                .iter()
                .find(|(n, _)| *n == e.name)
                .map(|(_, f)| f.clone()),
            profile: args.profile,
            ..Default::default()
        };
        let r = prover::prove_entry(e, &opts).map_err(Failure::input)?;
        bar.inc(1);
        all_proved &= r.status == prover::Status::Proved;
        internal_error |= r.status == prover::Status::InternalError;
        not_proved |= r.status == prover::Status::NotProved;
        let status = match r.status {
            prover::Status::Proved => "proved",
            prover::Status::NotProved => "NOT PROVED",
            prover::Status::Unknown => "UNKNOWN",
            prover::Status::InternalError => "INTERNAL ERROR",
            prover::Status::Exercise => "exercise",
        };
        let mut extra = String::new();
        if r.refinements_used > 0 {
            extra.push_str(&format!(
                "; by refinement from earlier entries ({}×)",
                r.refinements_used
            ));
        }
        if r.lemmas_reused > 0 {
            extra.push_str(&format!("; {} lemmas reused", r.lemmas_reused));
        }
        if let Some(c) = &r.cross_check {
            extra.push_str(&format!(
                "; cross-check: {} agree, {} second-solver unknown, {} disagree",
                c.agree, c.unknown, c.disagree
            ));
        }
        if let Some(n) = &r.note {
            extra.push_str(&format!("; {n}"));
        }
        text.push_str(&format!(
            "{status:>10}  {}  ({:.2} s, {:.2} s CPU, {} arithmetic goals, {:.2} s CPU in the solver{extra})\n",
            r.name, r.time_s, r.cpu_s, r.goals, r.arith_cpu_s,
        ));
        if let Some(p) = &r.profile {
            text.push_str(&describe_profile(p));
        }
        if let Some(f) = &r.failure {
            text.push_str(&prover::entry::describe_failure(f));
        }
        reports.push(r);
    }
    bar.finish_and_clear();
    if args.json {
        let v = serde_json::json!({ "entries": reports });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).expect("serializable")
        );
    } else {
        print!("{text}");
    }
    if internal_error {
        eprintln!(
            "error: internal error in the prover: a proof search returned a proof of another formula; the entries marked INTERNAL ERROR are not proved"
        );
        return Ok(3);
    }
    // 1 when an entry is not proved (refuted or unsupported), else 3 when one is undecided.
    Ok(if all_proved {
        0
    } else if not_proved {
        1
    } else {
        3
    })
}

/// The `--profile` summary of one entry, readable.
fn describe_profile(p: &prover::profile::Profile) -> String {
    let mut s = format!(
        "    profile: {} queries, {:.2} s CPU in the solver, {:.2} s CPU outside it; mean {:.1} atoms, {:.1} variables\n",
        p.all.queries, p.all.cpu_s, p.outside_solver_cpu_s, p.mean_atoms, p.mean_vars
    );
    for (k, t) in p
        .by_kind
        .iter()
        .chain(p.by_purpose.iter())
        .chain(p.by_degree.iter())
    {
        s.push_str(&format!(
            "      {k:<16} {:>5} queries {:>7.2} s CPU\n",
            t.queries, t.cpu_s
        ));
    }
    for q in &p.slowest {
        s.push_str(&format!(
            "      slow: {:.3} s CPU {} {}, {} atoms, {} vars, degree {}: {}\n",
            q.cpu_s,
            if q.quick { "quick" } else { "full" },
            q.verdict,
            q.atoms,
            q.vars,
            q.degree.map_or("-".to_string(), |d| d.to_string()),
            q.branch
        ));
    }
    s
}
