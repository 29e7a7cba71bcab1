//! Core-loop benchmark: the star-set search on rl_benchmarks instances (when `../shared` is
//! present) with the dense simplex (and once with the microlp library backend), on a fixed
//! random network (always), and the all-regions enumeration on a 25-16-16-3 network (the size
//! of the polynomial-spec targets). The rl_benchmarks instances include the two that only
//! input splitting proves (`dubinsrejoin_case_unsafe_25`, `_53`).
//! Run: `cargo bench -p nnv --bench core_loop`.

use criterion::{criterion_group, criterion_main, Criterion};
use nnv::lp::LpSolver;
use nnv::{Mode, Options, Progress, Settings};
use std::path::Path;

fn solve(
    net: &nn::Network,
    spec: &nnv::Spec,
    mode: Mode,
    threads: usize,
    lp: &dyn LpSolver,
) -> nnv::Outcome {
    let options = Options {
        mode,
        threads,
        timeout: None,
        settings: Settings::default(),
        certificate: false,
    };
    nnv::verify(net, spec, &options, lp, &Progress::default(), &|_| {}).unwrap()
}

fn random_net(dims: &[usize], seed: u64) -> nn::Network {
    let mut state: u64 = seed;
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
            let scale = 1.0 / (w[0] as f64).sqrt() * 1.6;
            let ws = (0..w[0] * w[1]).map(|_| next() * scale).collect();
            let bs = (0..w[1]).map(|_| next() * 0.2).collect();
            nn::Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    nn::Network::new(layers).unwrap()
}

/// A box `[-r, r]^n` and the unsafe output condition `Y_0 >= Y_1` (as VNN-LIB text).
fn box_spec(n_in: usize, n_out: usize, r: f64, post: &str) -> nnv::Spec {
    let mut text = String::new();
    for i in 0..n_in {
        text += &format!("(declare-const X_{i} Real)");
    }
    for j in 0..n_out {
        text += &format!("(declare-const Y_{j} Real)");
    }
    for i in 0..n_in {
        text += &format!("(assert (<= X_{i} {r}))(assert (>= X_{i} -{r}))");
    }
    text += post;
    nnv::vnnlib::parse("bench", &text).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("star_search");
    g.sample_size(10);
    let net = random_net(&[4, 24, 24, 2], 0x2545_F491_4F6C_DD1D);
    let spec = box_spec(4, 2, 1.0, "(assert (>= (- Y_0 Y_1) 100))");
    g.bench_function("random_4x24x24x2_unsat_1thread", |b| {
        b.iter(|| {
            solve(
                &net,
                &spec,
                Mode::FirstCounterexample,
                1,
                &nnv::simplex::DenseSimplex,
            )
        })
    });
    // All regions where Y_0 >= Y_1 on a 25-16-16-3 network.
    let net = random_net(&[25, 16, 16, 3], 0x9E37_79B9_7F4A_7C15);
    let spec = box_spec(25, 3, 0.05, "(assert (>= Y_0 Y_1))");
    let regions = solve(
        &net,
        &spec,
        Mode::AllRegions,
        2,
        &nnv::simplex::DenseSimplex,
    );
    eprintln!(
        "all-regions 25x16x16x3: {} certain + {} uncertain regions, {} LPs",
        regions.regions_certain, regions.regions_uncertain, regions.lps
    );
    g.bench_function("random_25x16x16x3_all_regions_2threads", |b| {
        b.iter(|| {
            solve(
                &net,
                &spec,
                Mode::AllRegions,
                2,
                &nnv::simplex::DenseSimplex,
            )
        })
    });
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/vnncomp/rl_benchmarks");
    if !root.is_dir() {
        eprintln!("SKIP: ../shared not present, rl_benchmarks benches skipped");
        return;
    }
    for (onnx, prop) in [
        ("cartpole", "cartpole_case_unsafe_10"),
        ("dubinsrejoin", "dubinsrejoin_case_unsafe_43"),
        ("dubinsrejoin", "dubinsrejoin_case_unsafe_18"),
        // Proved only with input splitting (nnenum timed out on both).
        ("dubinsrejoin", "dubinsrejoin_case_unsafe_25"),
        ("dubinsrejoin", "dubinsrejoin_case_unsafe_53"),
        ("lunarlander", "lunarlander_case_safe_12"),
    ] {
        let net = nn::onnx::load(&root.join(format!("onnx/{onnx}.onnx"))).unwrap();
        let path = root.join(format!("vnnlib/{prop}.vnnlib"));
        let spec = nnv::vnnlib::parse(prop, &std::fs::read_to_string(&path).unwrap()).unwrap();
        g.bench_function(format!("{prop}_2threads"), |b| {
            b.iter(|| {
                solve(
                    &net,
                    &spec,
                    Mode::FirstCounterexample,
                    2,
                    &nnv::simplex::DenseSimplex,
                )
            })
        });
        if prop == "dubinsrejoin_case_unsafe_18" {
            // The library backend on the same instance (certificates from the dense simplex).
            g.bench_function(format!("{prop}_2threads_microlp"), |b| {
                b.iter(|| solve(&net, &spec, Mode::FirstCounterexample, 2, &nnv::lp::MicroLp))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
