//! `cargo bench -p highway`: one policy step (observation included) in the configurations
//! of `dlguard sim bench`, plus highway-fast-v0 with 20 cars and the spec physics.

use criterion::{criterion_group, criterion_main, Criterion};
use highway::config::{ActionConfig, EnvConfig, Integrator, Physics, SpecConfig};
use highway::HighwayEnv;
use std::hint::black_box;

fn bench_config(c: &mut Criterion, name: &str, cfg: EnvConfig) {
    let mut env = HighwayEnv::new(cfg).expect("valid config");
    let n = env.n_actions();
    let mut seed = 0;
    env.reset(seed);
    let mut k = 0usize;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let r = env.step((k * 2_654_435_761) % n).expect("valid action");
            if r.terminated || r.truncated {
                seed += 1;
                env.reset(seed);
            }
            black_box(r.obs)
        })
    });
}

fn benches(c: &mut Criterion) {
    bench_config(
        c,
        "step 15 Hz, 4 cars, DiscreteAction",
        EnvConfig::probe(15),
    );
    bench_config(
        c,
        "step 100 Hz, 4 cars, DiscreteAction",
        EnvConfig::probe(100),
    );
    bench_config(
        c,
        "step highway-fast-v0 15 Hz, 20 cars, 5 meta actions",
        EnvConfig {
            simulation_frequency: 15,
            action: ActionConfig::Meta {
                target_speeds: (0..=8).map(|k| 5.0 * k as f64).collect(),
                lateral: true,
            },
            ..EnvConfig::highway_fast_v0()
        },
    );
    bench_config(
        c,
        "step spec exact 15 Hz, 4 cars",
        EnvConfig {
            physics: Physics::Spec(SpecConfig::paper(3.0, Integrator::Exact)),
            ..EnvConfig::probe(15)
        },
    );
}

criterion_group!(step, benches);
criterion_main!(step);
