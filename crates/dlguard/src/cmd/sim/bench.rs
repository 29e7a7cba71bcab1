//! `dlguard sim bench`: policy steps per second, one thread and all threads.

use crate::cmd::{CmdResult, Failure};
use highway::config::EnvConfig;
use highway::HighwayEnv;
use std::time::Instant;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard sim bench\n  dlguard sim bench --steps 100000 --threads 2 --json\n\nRecorded figures and the command that produced them: BENCHMARKS.md."
)]
pub struct BenchArgs {
    /// Print machine-readable JSON.
    #[arg(long)]
    json: bool,
    /// Policy steps per measurement and thread.
    #[arg(long, default_value_t = 300_000)]
    steps: u64,
    /// Threads for the parallel measurement (default: all available).
    #[arg(long)]
    threads: Option<usize>,
    /// Measurement rounds; each figure is the best round.
    #[arg(long, default_value_t = 3)]
    rounds: usize,
}

/// Policy steps per second of `steps` steps on one environment: random actions from a
/// cheap generator, resets (new seed) on termination or truncation included.
fn steps_per_second(cfg: &EnvConfig, steps: u64, stream: u64) -> Result<(u64, f64), Failure> {
    let mut env =
        HighwayEnv::new(cfg.clone()).map_err(|e| Failure::input(format!("error: {e}")))?;
    let mut seed = stream << 32;
    env.reset(seed);
    let mut state = stream.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut checksum = 0u64;
    let t0 = Instant::now();
    for _ in 0..steps {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let r = env
            .step((state % 3) as usize)
            .map_err(|e| Failure::input(format!("error: {e}")))?;
        checksum = checksum.wrapping_add(r.obs[6].to_bits() as u64);
        if r.terminated || r.truncated {
            seed += 1;
            env.reset(seed);
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    Ok((std::hint::black_box(checksum), steps as f64 / secs))
}

/// Total policy steps per second of `threads` OS threads, each stepping its own environment
/// `steps` times, all started together (wall time covers all of them).
fn parallel_steps_per_second(
    cfg: &EnvConfig,
    steps: u64,
    threads: usize,
    round: u64,
) -> Result<f64, Failure> {
    let t0 = Instant::now();
    let results: Vec<Result<(u64, f64), Failure>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads as u64)
            .map(|k| scope.spawn(move || steps_per_second(cfg, steps, (round << 8) + k + 1)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(Failure::input("error: a benchmark thread panicked")))
            })
            .collect()
    });
    let wall = t0.elapsed().as_secs_f64();
    for r in results {
        r?;
    }
    Ok((steps * threads as u64) as f64 / wall)
}

pub(super) fn bench(a: BenchArgs) -> CmdResult {
    if a.steps == 0 {
        return Err(Failure::input("error: --steps must be positive"));
    }
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        return Err(Failure::input("error: --threads must be positive"));
    }
    if a.rounds == 0 {
        return Err(Failure::input("error: --rounds must be positive"));
    }
    let cfg15 = EnvConfig::probe(15);
    let cfg100 = EnvConfig::probe(100);
    let progress = indicatif::ProgressBar::new(3 * a.rounds as u64);
    if a.json {
        progress.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    // Warm-up so the first measurement does not pay for page faults and frequency ramp-up.
    steps_per_second(&cfg15, (a.steps / 10).max(1), 99)?;
    // Each figure is the best of `rounds` measurements: interference from other processes
    // only ever slows a round down.
    let (mut one15, mut all15, mut one100) = (0.0f64, 0.0f64, 0.0f64);
    for round in 0..a.rounds as u64 {
        progress.set_message("15 Hz, 1 thread");
        one15 = one15.max(steps_per_second(&cfg15, a.steps, round << 8)?.1);
        progress.inc(1);
        progress.set_message(format!("15 Hz, {threads} threads"));
        all15 = all15.max(parallel_steps_per_second(&cfg15, a.steps, threads, round)?);
        progress.inc(1);
        progress.set_message("100 Hz, 1 thread");
        one100 = one100.max(steps_per_second(&cfg100, (a.steps / 5).max(1), round << 8)?.1);
        progress.inc(1);
    }
    progress.finish_and_clear();
    if a.json {
        let doc = serde_json::json!({
            "steps_per_s_15hz_1thread": one15,
            "steps_per_s_15hz_all_threads": all15,
            "steps_per_s_100hz_1thread": one100,
            "threads": threads,
        });
        println!("{doc}");
    } else {
        println!("highway-v0, 1 lane, 4 IDM cars, DiscreteAction, observation included, random actions with resets");
        println!("  15 Hz,  1 thread : {one15:>12.0} policy steps/s");
        println!(
            "  15 Hz, {threads:>2} threads: {all15:>12.0} policy steps/s ({:.2}x)",
            all15 / one15
        );
        println!("  100 Hz, 1 thread : {one100:>12.0} policy steps/s");
    }
    Ok(0)
}
