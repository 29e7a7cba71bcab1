//! `dlguard sim euler-crash`: an initial state inside the dL invariant from which always-brake
//! crashes at the simulation frequency but not at a finer one (the paper's "Euler crash"), with
//! the figure of the gap over time at both.

use super::{CmdResult, Failure};
use highway::invariant::{DirectSampler, DlConstants};
use highway::{Frame, HighwayEnv};
use shield::{Controller, EvalConfig, EvalEnv, Sampler};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct EulerCrashArgs {
    /// Directory for euler-crash.png and .svg.
    #[arg(long)]
    pub out: PathBuf,
    /// The coarse simulation frequency (highway-env's 15 Hz).
    #[arg(long, default_value_t = 15)]
    pub sim_freq: u32,
    /// The fine one, where the crash must be gone.
    #[arg(long, default_value_t = 100)]
    pub fine_freq: u32,
    /// Seed of the invariant sampler.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// States tried before giving up.
    #[arg(long, default_value_t = 20_000)]
    pub max_states: u64,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Always-brake from `obs` in front-brake traffic (the car ahead brakes to a stop, the model's
/// worst case): the frames, and whether the ego crashed.
fn brake_run(freq: u32, seed: u64, obs: &[f64; 25]) -> Result<(Vec<Frame>, bool), Failure> {
    let cfg = shield::evaluate::env_config(&EvalConfig {
        env: EvalEnv::FrontBrake,
        sampler: Sampler::Artifact,
        controller: Controller::Nn,
        episodes: 1,
        sim_freq: freq,
        seed,
        b_min: 5.0,
    })
    .map_err(|e| Failure::input(format!("error: {e}")))?;
    let mut env = HighwayEnv::new(cfg).map_err(|e| Failure::input(format!("error: {e}")))?;
    env.reset_from_observation(seed, obs)
        .map_err(|e| Failure::input(format!("error: {e}")))?;
    env.record_frames(true);
    let mut crashed = false;
    for _ in 0..30 {
        let r = env
            .step(0)
            .map_err(|e| Failure::input(format!("error: {e}")))?;
        if r.info.crashed {
            crashed = true;
            break;
        }
        if r.truncated {
            break;
        }
    }
    Ok((env.take_frames(), crashed))
}

pub fn run(a: EulerCrashArgs) -> CmdResult {
    if a.sim_freq == 0 || a.fine_freq <= a.sim_freq || a.fine_freq > 10_000 {
        return Err(Failure::input(format!(
            "error: need 0 < --sim-freq < --fine-freq <= 10000, got {} and {}",
            a.sim_freq, a.fine_freq
        )));
    }
    let mut sampler = DirectSampler::new(a.seed, DlConstants::paper(5.0));
    for k in 0..a.max_states {
        let obs = sampler.sample();
        let (coarse, crashed) = brake_run(a.sim_freq, k, &obs)?;
        if !crashed {
            continue;
        }
        let (fine, crashed_fine) = brake_run(a.fine_freq, k, &obs)?;
        if crashed_fine {
            continue;
        }
        let (c, f) = (format!("{} Hz", a.sim_freq), format!("{} Hz", a.fine_freq));
        let figs = replay::plots::euler_crash(
            &[(c.as_str(), &coarse), (f.as_str(), &fine)],
            &format!("Euler crash: always-brake inside the invariant, the car ahead braking to a stop (state {k})"),
        );
        std::fs::create_dir_all(&a.out).map_err(|e| {
            Failure::input(format!("error: cannot create {}: {e}", a.out.display()))
        })?;
        let (png, svg) = figures::save_stacked(&figs, &a.out, "euler-crash")
            .map_err(|e| Failure::input(format!("error: {e}")))?;
        if a.json {
            println!(
                "{}",
                serde_json::json!({"found": true, "states_tried": k + 1, "state": k, "observation": obs.to_vec(), "png": png, "svg": svg})
            );
        } else {
            println!(
                "Euler crash at state {k} (of {} tried): {}",
                k + 1,
                png.display()
            );
        }
        return Ok(0);
    }
    if a.json {
        println!(
            "{}",
            serde_json::json!({"found": false, "states_tried": a.max_states})
        );
    } else {
        println!("no Euler crash in {} states", a.max_states);
    }
    Ok(1)
}
