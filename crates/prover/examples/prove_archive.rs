//! Proves every entry of an archive in order with lemma reuse, like `dlguard prove --json
//! --profile`, without the CLI crate (for profiling the prover on its own).
//!
//! `cargo run --release -p prover --example prove_archive -- models/highway/abz25.kyx [--profile]`
use prover::{prove_entry, LemmaStore, ProveOptions};
use std::sync::Arc;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.iter().find(|a| !a.starts_with("--")) else {
        eprintln!("usage: prove_archive FILE.kyx [--profile] [--no-reuse]");
        std::process::exit(2);
    };
    let src = std::fs::read_to_string(path).unwrap_or_else(|e| {
        eprintln!("error: {path}: {e}");
        std::process::exit(2)
    });
    let archive = logic::parse_archive(path, &src).unwrap_or_else(|d| {
        eprintln!("{}", d.render());
        std::process::exit(2)
    });
    let opts = ProveOptions {
        lemmas: (!args.iter().any(|a| a == "--no-reuse")).then(|| Arc::new(LemmaStore::new())),
        profile: args.iter().any(|a| a == "--profile"),
        ..ProveOptions::default()
    };
    let start = std::time::Instant::now();
    let cpu = prover::cpu::process_seconds();
    let mut reports = Vec::new();
    for e in &archive.entries {
        let r = prove_entry(e, &opts).unwrap_or_else(|m| {
            eprintln!("{m}");
            std::process::exit(2)
        });
        eprintln!(
            "{:>9?} {:<32} {:6.2} s wall {:6.2} s CPU {:4} goals {:6.2} s solver CPU",
            r.status, r.name, r.time_s, r.cpu_s, r.goals, r.arith_cpu_s
        );
        reports.push(r);
    }
    eprintln!(
        "total {:.2} s wall, {:.2} s CPU",
        start.elapsed().as_secs_f64(),
        prover::cpu::process_seconds() - cpu
    );
    let v = serde_json::json!({ "entries": reports });
    println!("{}", serde_json::to_string_pretty(&v).unwrap());
}
