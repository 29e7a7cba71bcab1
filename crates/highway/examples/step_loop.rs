//! A fixed stepping loop for instruction-count profiling (e.g. under `valgrind --tool=callgrind`):
//! `cargo run --release -p highway --example step_loop -- [steps] [sim_freq] [vehicles]`.

use highway::{EnvConfig, HighwayEnv};

fn main() {
    let arg = |i: usize, default: u64| {
        std::env::args()
            .nth(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or(default)
    };
    let (steps, sim_freq, vehicles) = (arg(1, 100_000), arg(2, 15) as u32, arg(3, 4) as usize);
    let cfg = EnvConfig {
        vehicles_count: vehicles,
        ..EnvConfig::probe(sim_freq)
    };
    let mut env = match HighwayEnv::new(cfg) {
        Ok(env) => env,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let mut seed = 0;
    env.reset(seed);
    let mut checksum = 0u32;
    for k in 0..steps {
        let r = env.step((k % 3) as usize).expect("actions 0..3 are valid");
        checksum = checksum.wrapping_add(r.obs[6].to_bits());
        if r.terminated || r.truncated {
            seed += 1;
            env.reset(seed);
        }
    }
    println!("{checksum}");
}
