//! Environment steps per second of [`VectorEnv::step`] (the loop `HighwayVectorEnv.step` runs
//! in Rust), without Python: on one thread, and on `threads` threads with the default spinning
//! helpers and with a rayon pool (the reference):
//! `cargo run --release -p dlguard-python --example vector_step -- [num_envs] [calls] [threads]`.

use _dlguard::presets::preset;
use _dlguard::vector::{Buffers, VectorEnv, Workers};
use std::time::Instant;

fn main() {
    let arg = |i: usize, d: usize| {
        std::env::args()
            .nth(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (n, calls, threads) = (arg(1, 64), arg(2, 5000), arg(3, 2));
    let cfg = match preset("dlguard/Highway-v0") {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {}", e.message);
            std::process::exit(2);
        }
    };
    let actions: Vec<Vec<i64>> = (0..calls)
        .map(|k| (0..n).map(|i| ((k * 7 + i * 3) % 3) as i64).collect())
        .collect();
    let runs = [
        (1, Workers::Spin),
        (threads, Workers::Spin),
        (threads, Workers::Rayon),
    ];
    for (t, workers) in runs {
        let mut v = VectorEnv::with_workers(&cfg, n, t, workers).expect("valid");
        let (mut obs, mut fin) = (vec![0f32; 25 * n], vec![0f32; 25 * n]);
        let (mut r, mut s) = (vec![0f64; n], vec![0f64; n]);
        let (mut te, mut tr, mut c, mut z) = (
            vec![false; n],
            vec![false; n],
            vec![false; n],
            vec![false; n],
        );
        let mut best = 0f64;
        for round in 0..3 {
            let seeds: Vec<u64> = (0..n as u64).map(|i| i + 1000 * round).collect();
            v.reset(Some(&seeds), &mut obs).expect("reset");
            let t0 = Instant::now();
            for a in &actions {
                let out = Buffers {
                    obs: &mut obs,
                    reward: &mut r,
                    terminated: &mut te,
                    truncated: &mut tr,
                    speed: &mut s,
                    crashed: &mut c,
                    reset: &mut z,
                    final_obs: &mut fin,
                };
                v.step(a, out).expect("step");
            }
            best = best.max((calls * n) as f64 / t0.elapsed().as_secs_f64());
        }
        let kind = if t == 1 {
            ""
        } else if workers == Workers::Spin {
            " (spinning helpers)"
        } else {
            " (rayon)"
        };
        println!("VectorEnv({n}) threads {t}{kind}: {best:.0} steps/s");
    }
}
