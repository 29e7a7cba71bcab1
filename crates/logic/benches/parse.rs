//! Parser throughput: a long conjunction, the highway model archive, print + reparse.
//! Run: `cargo bench -p logic --bench parse`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;

fn conjunction(n: usize) -> String {
    (0..n)
        .map(|i| format!("x{i} + 2*y^2 >= {i}.5"))
        .collect::<Vec<_>>()
        .join(" & ")
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("parse");
    for n in [1000usize, 10_000] {
        let src = conjunction(n);
        g.throughput(Throughput::Bytes(src.len() as u64));
        g.bench_function(format!("conjunction_{n}"), |b| {
            b.iter(|| logic::parse_formula(black_box(&src)).unwrap())
        });
    }
    let model =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/highway/abz25.kyx");
    if let Ok(src) = std::fs::read_to_string(&model) {
        g.throughput(Throughput::Bytes(src.len() as u64));
        g.bench_function("abz25_archive", |b| {
            b.iter(|| logic::parse_archive("abz25.kyx", black_box(&src)).unwrap())
        });
        let a = logic::parse_archive("abz25.kyx", &src).unwrap();
        g.bench_function("abz25_check_expand", |b| {
            b.iter(|| {
                for e in &a.entries {
                    black_box(e.expanded_problem().unwrap());
                }
            })
        });
    }
    g.finish();
}

criterion_group!(parse, benches);
criterion_main!(parse);
