//! `dlguard eval`: evaluate a named formula of an entry at a point.
//!
//! The formula is expanded with the entry's definitions, then evaluated in `f64` (default,
//! approximate), exact rationals (`--exact`) or outward-rounded intervals (`--interval`, which
//! may answer `unknown` but never a wrong `true`/`false`). A predicate with parameters is
//! applied to variables named like its parameters, so `--at` gives the parameters' values.

use super::{read_file, CmdResult, Failure};
use logic::eval::{eval_formula_exact, eval_formula_f64, eval_formula_interval, point_box};
use logic::{Formula, Rational, Term};
use num_traits::ToPrimitive;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard eval models/highway/abz25.kyx --entry \"ABZ/Safety - Back\" --formula Hback --at xf=0,vf=20,xl=60,vl=20,L=5,Bmin=3,Bmax=5 --exact\n  dlguard eval models/highway/abz25.kyx --entry \"ABZ/Safety - Back\" --formula Hback --at xf=0,vf=20,xl=60,vl=20,L=5,Bmin=3,Bmax=5 --interval --json"
)]
pub struct Args {
    /// The .kyx archive.
    pub file: PathBuf,
    /// Read the file as legacy KeYmaera X 4 syntax only (by default the syntax is detected).
    #[arg(long)]
    pub legacy: bool,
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

/// Parses `x=1,v=2.5,c=-1/3,A()=2` into exact values (each value is a constant KeYmaera X term),
/// keyed as valuations are ([`logic::symbols::Symbol::key`]).
fn parse_point(at: &str) -> Result<BTreeMap<String, Rational>, Failure> {
    let mut point = BTreeMap::new();
    for item in at.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, value) = item.split_once('=').ok_or_else(|| {
            Failure::input(format!(
                "error: --at: `{item}` is not of the form name=value"
            ))
        })?;
        let name = name.trim();
        // A variable `x`, or a constant symbol `A()` (a different symbol: logic::symbols).
        let ident = name.strip_suffix("()").unwrap_or(name);
        let valid = ident
            .chars()
            .next()
            .is_some_and(|c| c.is_alphabetic() || c == '_')
            && ident.chars().all(|c| c.is_alphanumeric() || c == '_');
        if !valid {
            return Err(Failure::input(format!(
                "error: --at: `{name}` is not a variable name"
            )));
        }
        let term = logic::parse_term(value.trim()).map_err(|d| {
            Failure::input(format!("error: --at: value of `{name}`: {}", d.message))
        })?;
        let none: BTreeMap<String, Rational> = BTreeMap::new();
        let v = logic::eval::eval_term_exact(&term, &none).map_err(|e| {
            Failure::input(format!(
                "error: --at: value of `{name}` is not a number: {e}"
            ))
        })?;
        if point.insert(name.to_string(), v).is_some() {
            return Err(Failure::input(format!(
                "error: --at: `{name}` is given twice"
            )));
        }
    }
    Ok(point)
}

pub fn run(args: Args) -> CmdResult {
    let src = read_file(&args.file)?;
    let file = args.file.display().to_string();
    let archive = logic::archive::read_archive(&file, &src, super::syntax(args.legacy))?;
    let entry = archive
        .entries
        .iter()
        .find(|e| e.name == args.entry || e.label.as_deref() == Some(args.entry.as_str()))
        .ok_or_else(|| {
            let names: Vec<String> = archive
                .entries
                .iter()
                .map(|e| format!("\"{}\"", e.name))
                .collect();
            Failure::input(format!(
                "error: {file} has no entry \"{}\"; its entries are {}",
                args.entry,
                names.join(", ")
            ))
        })?;
    let formula: Formula = if args.formula == "problem" {
        entry.expanded_problem()?
    } else {
        let def = entry.predicate(&args.formula).ok_or_else(|| {
            let preds: Vec<&str> = entry
                .all_definitions()
                .filter(|d| entry.predicate(&d.name).is_some())
                .map(|d| d.name.as_str())
                .collect();
            Failure::input(format!(
                "error: entry \"{}\" defines no predicate `{}`; it defines {} (or use `problem`)",
                entry.name,
                args.formula,
                if preds.is_empty() {
                    "none".to_string()
                } else {
                    preds.join(", ")
                }
            ))
        })?;
        let mut params = Vec::new();
        for p in def.params.iter().flatten() {
            let name = p.name.clone().ok_or_else(|| {
                Failure::input(format!(
                    "error: predicate `{}` has unnamed parameters; they cannot be given with --at",
                    args.formula
                ))
            })?;
            params.push(Term::Var(name));
        }
        entry.expand_predicate(&args.formula, &params)?
    };
    let point = parse_point(&args.at)?;
    let needed = logic::eval::names_in_formula(&formula);
    // A value for a name the formula does not mention is a typo, not a no-op.
    if let Some(extra) = point.keys().find(|k| !needed.contains(*k)) {
        return Err(Failure::input(format!(
            "error: --at: `{}` does not mention `{extra}` (it needs {})",
            args.formula,
            needed.iter().cloned().collect::<Vec<_>>().join(", ")
        )));
    }
    let missing: Vec<String> = needed
        .into_iter()
        .filter(|n| !point.contains_key(n))
        .collect();
    if !missing.is_empty() {
        return Err(Failure::input(format!(
            "error: `{}` needs values for {} (give them with --at name=value,...)",
            args.formula,
            missing.join(", ")
        )));
    }
    let not_evaluable = |e: logic::eval::EvalError| {
        Failure::input(format!(
            "error: cannot evaluate `{}` at the point: {e}",
            args.formula
        ))
    };
    let (mode, value) = if args.exact {
        let v = eval_formula_exact(&formula, &point).map_err(not_evaluable)?;
        ("exact", if v { "true" } else { "false" })
    } else if args.interval {
        let v = eval_formula_interval(&formula, &point_box(&point)).map_err(not_evaluable)?;
        ("interval", v.as_str())
    } else {
        // Approximate: rationals are rounded to the nearest f64 here.
        let fpoint: BTreeMap<String, f64> = point
            .iter()
            .map(|(k, v)| (k.clone(), v.to_f64().unwrap_or(f64::NAN)))
            .collect();
        let v = eval_formula_f64(&formula, &fpoint).map_err(not_evaluable)?;
        ("f64", if v { "true" } else { "false" })
    };
    let shown: Vec<String> = point
        .iter()
        .map(|(k, v)| format!("{k}={}", logic::poly::show_rational(v)))
        .collect();
    if args.json {
        let json = serde_json::json!({
            "entry": entry.name,
            "formula": args.formula,
            "mode": mode,
            "value": value,
            "point": point.iter().map(|(k, v)| (k.clone(), serde_json::Value::String(v.to_string()))).collect::<serde_json::Map<_, _>>(),
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&json).expect("JSON of plain data")
        );
    } else {
        println!("{} at {} ({mode}): {value}", args.formula, shown.join(", "));
    }
    Ok(0)
}
