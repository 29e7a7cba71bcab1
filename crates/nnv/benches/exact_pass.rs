//! The exact passes on a network of the first ABZ network's shape (25-256-256-3, `f32` weights):
//! the 256-bit dyadic fast path against the `BigInt` reference it falls back to, for the forward
//! pass with its activation pattern (a witness check) and for a leaf's exact phase rows and
//! output map. The network is generated here, so the benchmark needs no `../shared`.
//! Run: `cargo bench -p nnv --bench exact_pass`.

use criterion::{criterion_group, criterion_main, Criterion};
use nnv::exact::ExactNetwork;
use nnv::Rational;

fn network(dims: &[usize], seed: u64) -> nn::Network {
    let mut state = seed;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let layers = dims
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let scale = 1.0 / (w[0] as f64).sqrt();
            // `f32` values, as in ONNX files: dyadic with 24-bit mantissas.
            let ws = (0..w[0] * w[1])
                .map(|_| (next() * scale) as f32 as f64)
                .collect();
            let bs = (0..w[1]).map(|_| (next() * 0.1) as f32 as f64).collect();
            nn::Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    nn::Network::new(layers).unwrap()
}

fn bench(c: &mut Criterion) {
    let net = network(&[25, 256, 256, 3], 7);
    let x: Vec<Rational> = (0..25)
        .map(|i| Rational::from_float(0.1 + 0.037 * i as f64).unwrap())
        .collect();
    let pattern = nnv::exact::pattern_at(&net, &x);
    let exact = ExactNetwork::new(&net);
    assert_eq!(
        nn::exact::forward_with_pattern(&net, &x),
        nn::exact::forward_bigint(&net, &x)
    );
    let mut g = c.benchmark_group("exact pass 25-256-256-3");
    g.sample_size(10);
    g.bench_function("forward + pattern, dyadic", |b| {
        b.iter(|| nn::exact::forward_with_pattern(&net, &x))
    });
    g.bench_function("forward + pattern, BigInt", |b| {
        b.iter(|| nn::exact::forward_bigint(&net, &x))
    });
    g.bench_function("region rows and map, dyadic", |b| {
        b.iter(|| exact.region(&pattern).unwrap())
    });
    g.bench_function("region rows and map, BigInt", |b| {
        b.iter(|| exact.region_bigint(&pattern))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
