//! The command line: `dlguard-certcheck [--json] [--exact] NET.onnx PROP.vnnlib CERT` (or, for an
//! NCubeV property, `... NET.onnx FORMULA CERT --fixed FIXED --mapping MAPPING`) prints `valid`
//! (exit 0) or `invalid: <first failing step>` (exit 1); unreadable or malformed network and
//! property files, and unreadable certificates, exit 2.

use certcheck::{check_property, Kind, Options, Property};
use serde_json::json;
use std::io::Write;
use std::process::ExitCode;

/// `println!` that ignores a closed stdout (e.g. `| head`): the answer is the exit status.
macro_rules! out {
    ($($t:tt)*) => {{
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}

const USAGE: &str = "usage: dlguard-certcheck [--json] [--exact] [--threads N] NET.onnx PROP.vnnlib CERT\n       dlguard-certcheck [--json] [--exact] [--threads N] NET.onnx FORMULA CERT --fixed FIXED --mapping MAPPING";

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "-h" || a == "--help") {
        out!(
            "{USAGE}\nChecks a dlguard proof certificate (docs/certificate.md).\n  \
             --exact  the relaxation's exact rules only, without the float tier (slower)\n  \
             --threads N  threads that walk the groups (default: one per core)\n  \
             --fixed F --mapping M  the property is NCubeV's (formula, fixed, mapping files)"
        );
        return ExitCode::SUCCESS;
    }
    let json = args.iter().any(|a| a == "--json");
    let float_tier = !args.iter().any(|a| a == "--exact");
    args.retain(|a| a != "--json" && a != "--exact");
    // `--fixed F` and `--mapping M`: the property is NCubeV (both or neither).
    let mut take = |flag: &str| -> Result<Option<String>, ()> {
        match args.iter().position(|a| a == flag) {
            None => Ok(None),
            Some(i) if i + 1 < args.len() => {
                let v = args.remove(i + 1);
                args.remove(i);
                Ok(Some(v))
            }
            Some(_) => Err(()),
        }
    };
    let threads = match take("--threads").map(|t| t.map(|v| v.parse::<usize>())) {
        Ok(None) => 0,
        Ok(Some(Ok(t))) => t,
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    let opts = Options {
        float_tier,
        threads,
    };
    let (fixed, mapping) = match (take("--fixed"), take("--mapping")) {
        (Ok(f), Ok(m)) if f.is_some() == m.is_some() => (f, m),
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    let [net, prop, cert] = args.as_slice() else {
        eprintln!("{USAGE}");
        return ExitCode::from(2);
    };
    let error = |msg: String| {
        match json {
            true => out!("{}", json!({"result": "error", "message": msg})),
            false => eprintln!("error: {msg}"),
        }
        ExitCode::from(2)
    };
    let read = |p: &str| std::fs::read(p).map_err(|e| format!("{p}: {e}"));
    let (onnx, vnnlib, c) = match (
        read(net),
        read(prop),
        read(cert).and_then(|c| certcheck::gunzip(cert, c)),
    ) {
        (Ok(a), Ok(b), Ok(c)) => (a, b, c),
        (Err(e), _, _) | (_, Err(e), _) | (_, _, Err(e)) => return error(e),
    };
    let text =
        |p: &str, b: Vec<u8>| String::from_utf8(b).map_err(|_| format!("{p}: not UTF-8 text"));
    let mut texts = vec![(prop.clone(), vnnlib)];
    for p in fixed.iter().chain(&mapping) {
        match read(p) {
            Ok(b) => texts.push((p.clone(), b)),
            Err(e) => return error(e),
        }
    }
    let mut t = Vec::new();
    for (p, b) in texts {
        match text(&p, b) {
            Ok(s) => t.push(s),
            Err(e) => return error(e),
        }
    }
    let property = match t.as_slice() {
        [v] => Property::Vnnlib(v),
        [formula, fixed, mapping] => Property::Ncubev {
            formula,
            fixed,
            mapping,
        },
        _ => unreachable!("one or three property files"),
    };
    match check_property(&onnx, property, &c, &opts) {
        Ok(s) if json => out!(
            "{}",
            json!({"result": "valid", "groups": s.groups, "dnf_conjunctions": s.dnf_conjunctions,
                "open_regions": s.regions.iter().map(|r| json!({"at": r.path, "disjunct": r.disjunct,
                    "lo": r.lo, "hi": r.hi, "pattern": r.pattern})).collect::<Vec<_>>(),
                "nodes": s.nodes, "leaves": s.leaves, "farkas_checks": s.farkas_checks,
                "bound_checks": s.bound_checks, "excludes": s.excludes,
                "exact_excludes": s.exact_excludes, "seconds": s.seconds,
                "cover": s.cover.as_ref().map(|c| json!({"nodes": c.nodes, "cases": c.cases,
                    "derives": c.derives, "relaxes": c.relaxes, "empties": c.empties,
                    "leaves": c.leaves}))})
        ),
        Ok(s) => {
            out!(
                "valid\n{} groups, {} nodes, {} leaves, {} Farkas checks, {} bound checks, {} excludes ({} by the exact rules), {:.3} s",
                s.groups, s.nodes, s.leaves, s.farkas_checks, s.bound_checks, s.excludes, s.exact_excludes, s.seconds
            );
            if let Some(c) = &s.cover {
                out!(
                    "cover tree: {} nodes, {} cases, {} derived facts, {} relaxations, {} empty branches, {} group leaves",
                    c.nodes, c.cases, c.derives, c.relaxes, c.empties, c.leaves
                );
            }
            if !s.regions.is_empty() {
                out!(
                    "every counterexample lies in one of these {} open regions (node, disjunct):",
                    s.regions.len()
                );
                for r in &s.regions {
                    out!("  {} (disjunct {})", r.path, r.disjunct);
                }
            }
        }
        Err(e) if e.kind != Kind::Certificate => {
            return error(format!(
                "{}: {e}",
                if e.kind == Kind::Network { net } else { prop }
            ))
        }
        Err(e) => {
            match json {
                true => out!(
                    "{}",
                    json!({"result": "invalid", "at": e.at, "reason": e.reason})
                ),
                false => out!("invalid: {e}"),
            }
            return ExitCode::from(1);
        }
    }
    ExitCode::SUCCESS
}
