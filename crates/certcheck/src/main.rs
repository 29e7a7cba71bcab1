//! The command line: `dlguard-certcheck [--json] [--exact] NET.onnx PROP.vnnlib CERT` prints `valid`
//! (exit 0) or `invalid: <first failing step>` (exit 1); unreadable or malformed network and
//! property files, and unreadable certificates, exit 2.

use certcheck::{check_with, Kind, Options};
use serde_json::json;
use std::io::Write;
use std::process::ExitCode;

/// `println!` that ignores a closed stdout (e.g. `| head`): the answer is the exit status.
macro_rules! out {
    ($($t:tt)*) => {{
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}

const USAGE: &str = "usage: dlguard-certcheck [--json] [--exact] NET.onnx PROP.vnnlib CERT";

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "-h" || a == "--help") {
        out!(
            "{USAGE}\nChecks a dlguard proof certificate (docs/certificate.md).\n  \
             --exact  the relaxation's exact rules only, without the float tier (slower)"
        );
        return ExitCode::SUCCESS;
    }
    let json = args.iter().any(|a| a == "--json");
    let opts = Options {
        float_tier: !args.iter().any(|a| a == "--exact"),
    };
    args.retain(|a| a != "--json" && a != "--exact");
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
    let (onnx, vnnlib, c) = match (read(net), read(prop), read(cert)) {
        (Ok(a), Ok(b), Ok(c)) => (a, b, c),
        (Err(e), _, _) | (_, Err(e), _) | (_, _, Err(e)) => return error(e),
    };
    let Ok(vnnlib) = String::from_utf8(vnnlib) else {
        return error(format!("{prop}: not UTF-8 text"));
    };
    match check_with(&onnx, &vnnlib, &c, &opts) {
        Ok(s) if json => out!(
            "{}",
            json!({"result": "valid", "groups": s.groups, "dnf_conjunctions": s.dnf_conjunctions,
                "open_regions": s.regions.iter().map(|r| json!({"at": r.path, "disjunct": r.disjunct,
                    "lo": r.lo, "hi": r.hi, "pattern": r.pattern})).collect::<Vec<_>>(),
                "nodes": s.nodes, "leaves": s.leaves, "farkas_checks": s.farkas_checks,
                "bound_checks": s.bound_checks, "excludes": s.excludes,
                "exact_excludes": s.exact_excludes, "seconds": s.seconds})
        ),
        Ok(s) => {
            out!(
                "valid\n{} groups, {} nodes, {} leaves, {} Farkas checks, {} bound checks, {} excludes ({} by the exact rules), {:.3} s",
                s.groups, s.nodes, s.leaves, s.farkas_checks, s.bound_checks, s.excludes, s.exact_excludes, s.seconds
            );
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
