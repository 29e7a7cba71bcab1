//! The KeYmaera X corpus benchmark (issue 18): for every archive of a directory, does it parse
//! (syntax detected), check, and round-trip through the printer to an equal tree; how many of
//! its entries `prove_entry` proves, and how many of those KeYmaera X proves with a complete
//! tactic (one without `partial`). Prints a Markdown table and a summary line.
//!
//! `cargo run --release -p prover --example kyx_corpus -- ../shared/kyx-corpus [--timeout 30]`
use prover::{prove_entry, ProveOptions, Status};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.iter().find(|a| !a.starts_with("--")) else {
        eprintln!("usage: kyx_corpus DIR [--timeout S]");
        std::process::exit(2);
    };
    let timeout = args
        .iter()
        .position(|a| a == "--timeout")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse::<u64>().ok())
        .unwrap_or(30);
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| {
            eprintln!("error: {dir}: {e}");
            std::process::exit(2)
        })
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "kyx"))
        .collect();
    files.sort();
    let opts = ProveOptions {
        timeout: Duration::from_secs(timeout),
        ..ProveOptions::default()
    };
    println!("| archive | syntax | parse, check, round trip | entries | proved | with a complete KeYmaera X tactic: proved | slowest entry |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    let (mut archives_ok, mut n_entries, mut n_proved) = (0, 0, 0);
    let (mut kx, mut kx_proved, mut kx_refused, mut kx_refused_proved) = (0, 0, 0, 0);
    let start = Instant::now();
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let src = std::fs::read_to_string(f).unwrap_or_default();
        let syntax = if logic::archive::parse_archive_current(&name, &src).is_ok() {
            "current"
        } else {
            "legacy"
        };
        let a = match logic::parse_archive(&name, &src) {
            Ok(a) => a,
            Err(d) => {
                println!("| {name} | — | refused: {} | | | | |", d.message);
                continue;
            }
        };
        let checked = a.entries.iter().all(|e| e.expanded_problem().is_ok());
        let printed = logic::printer::print_archive(&a);
        let round = logic::archive::parse_archive_current("p.kyx", &printed).is_ok_and(|b| b == a);
        archives_ok += usize::from(checked && round);
        let (mut proved, mut with_tactic, mut with_tactic_proved) = (0, 0, 0);
        let mut slowest = 0.0f64;
        for e in &a.entries {
            let t = Instant::now();
            let ok = prove_entry(e, &opts).is_ok_and(|r| r.status == Status::Proved);
            slowest = slowest.max(t.elapsed().as_secs_f64());
            proved += usize::from(ok);
            if e.tactics.iter().any(|t| !t.text.contains("partial")) {
                if e.uses_unsupported_interpretation() {
                    kx_refused += 1;
                    kx_refused_proved += usize::from(ok);
                } else {
                    with_tactic += 1;
                    with_tactic_proved += usize::from(ok);
                }
            }
        }
        n_entries += a.entries.len();
        n_proved += proved;
        kx += with_tactic;
        kx_proved += with_tactic_proved;
        println!(
            "| {name} | {syntax} | {} | {} | {proved} | {} | {slowest:.2} s |",
            if checked && round { "yes" } else { "NO" },
            a.entries.len(),
            if with_tactic > 0 {
                format!("{with_tactic_proved} of {with_tactic}")
            } else {
                "—".into()
            },
        );
    }
    println!();
    println!(
        "{archives_ok} of {} archives parse, check and round-trip; {n_proved} of {n_entries} entries proved; \
         of the entries KeYmaera X proves with a complete tactic, {kx_proved} of {kx} in the supported fragment \
         and {kx_refused_proved} of {kx_refused} that need exp, sin, cos or other implicit functions (refused); {:.1} s",
        files.len(),
        start.elapsed().as_secs_f64()
    );
}
