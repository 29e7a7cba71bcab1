//! Benchmark: proving the paper's model theorems (`models/highway/abz25.kyx`).
use criterion::{criterion_group, criterion_main, Criterion};
use std::time::Duration;

fn model() -> Option<logic::Archive> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/highway/abz25.kyx"
    );
    let src = std::fs::read_to_string(path).ok()?;
    logic::parse_archive(path, &src).ok()
}

fn bench(c: &mut Criterion) {
    let Some(archive) = model() else {
        eprintln!("SKIP: model not found");
        return;
    };
    let mut g = c.benchmark_group("prove");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for e in &archive.entries {
        g.bench_function(&e.name, |b| {
            b.iter(|| {
                let r = prover::prove_entry(e, &prover::ProveOptions::default()).unwrap();
                assert_eq!(r.status, prover::Status::Proved, "{}", e.name);
            })
        });
    }
    // The whole archive as `dlguard prove` runs it: entries in order, lemmas shared (the safety
    // theorems reuse the ODE lemma, the NN theorem goes through the refinement rule).
    g.bench_function("whole archive, lemmas shared", |b| {
        b.iter(|| {
            let opts = prover::ProveOptions {
                lemmas: Some(std::sync::Arc::new(prover::LemmaStore::new())),
                ..prover::ProveOptions::default()
            };
            for e in &archive.entries {
                let r = prover::prove_entry(e, &opts).unwrap();
                assert_eq!(r.status, prover::Status::Proved, "{}", e.name);
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
