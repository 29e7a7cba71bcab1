//! Core-loop benchmark: the star-set search on rl_benchmarks instances (when `../shared` is
//! present) and on a fixed random network (always).
//! Run: `cargo bench -p nnv --bench core_loop`.

use criterion::{criterion_group, criterion_main, Criterion};
use nnv::{Mode, Options, Progress, Settings};
use std::path::Path;

fn solve(net: &nn::Network, spec: &nnv::Spec, threads: usize) -> nnv::Outcome {
    let options = Options {
        mode: Mode::FirstCounterexample,
        threads,
        timeout: None,
        settings: Settings::default(),
    };
    nnv::verify(
        net,
        spec,
        &options,
        &nnv::lp::MicroLp,
        &Progress::default(),
        &|_| {},
    )
    .unwrap()
}

fn random_net() -> nn::Network {
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let dims = [4usize, 24, 24, 2];
    let layers = dims
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let ws = (0..w[0] * w[1]).map(|_| next() * 0.8).collect();
            let bs = (0..w[1]).map(|_| next() * 0.2).collect();
            nn::Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    nn::Network::new(layers).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("star_search");
    g.sample_size(10);
    let net = random_net();
    let spec = nnv::vnnlib::parse(
        "random",
        "(declare-const X_0 Real)(declare-const X_1 Real)(declare-const X_2 Real)(declare-const X_3 Real)
         (declare-const Y_0 Real)(declare-const Y_1 Real)
         (assert (<= X_0 1))(assert (>= X_0 -1))(assert (<= X_1 1))(assert (>= X_1 -1))
         (assert (<= X_2 1))(assert (>= X_2 -1))(assert (<= X_3 1))(assert (>= X_3 -1))
         (assert (>= (- Y_0 Y_1) 100))",
    )
    .unwrap();
    g.bench_function("random_4x24x24x2_unsat_1thread", |b| {
        b.iter(|| solve(&net, &spec, 1))
    });
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/vnncomp/rl_benchmarks");
    if !root.is_dir() {
        eprintln!("SKIP: ../shared not present, rl_benchmarks benches skipped");
        return;
    }
    for (onnx, prop) in [
        ("cartpole", "cartpole_case_unsafe_10"),
        ("dubinsrejoin", "dubinsrejoin_case_unsafe_43"),
        ("lunarlander", "lunarlander_case_safe_12"),
    ] {
        let net = nn::onnx::load(&root.join(format!("onnx/{onnx}.onnx"))).unwrap();
        let path = root.join(format!("vnnlib/{prop}.vnnlib"));
        let spec = nnv::vnnlib::parse(prop, &std::fs::read_to_string(&path).unwrap()).unwrap();
        g.bench_function(format!("{prop}_2threads"), |b| {
            b.iter(|| solve(&net, &spec, 2))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
