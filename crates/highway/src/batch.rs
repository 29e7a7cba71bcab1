//! Many episodes in parallel. Every episode depends only on the configuration and its own
//! seed (each worker owns its environment and nothing random is shared), and results are
//! collected in seed-list order, so the output is the same for any number of threads.

use crate::env::{EnvError, HighwayEnv, Observation};
use crate::EnvConfig;
use rayon::prelude::*;
use serde::Serialize;

/// Outcome of one episode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeSummary {
    pub seed: u64,
    pub steps: usize,
    pub total_reward: f64,
    pub crashed: bool,
    /// First policy step after which the ego was crashed.
    pub crash_step: Option<usize>,
    pub truncated: bool,
    pub final_ego_x: f64,
    pub final_ego_v: f64,
}

/// Runs one episode from `reset(seed)` until termination, truncation or `max_steps`.
pub fn run_episode<P>(
    env: &mut HighwayEnv,
    seed: u64,
    policy: &P,
    max_steps: usize,
) -> Result<EpisodeSummary, EnvError>
where
    P: Fn(&Observation) -> usize,
{
    let obs = env.reset(seed);
    play(env, obs, seed, policy, max_steps)
}

/// Like [`run_episode`], but the scene is placed from an observation seed
/// ([`HighwayEnv::reset_from_observation`]), e.g. a verification counterexample.
pub fn run_episode_from_observation<P>(
    env: &mut HighwayEnv,
    seed: u64,
    obs: &[f64; 25],
    policy: &P,
    max_steps: usize,
) -> Result<EpisodeSummary, EnvError>
where
    P: Fn(&Observation) -> usize,
{
    let first = env.reset_from_observation(seed, obs)?;
    play(env, first, seed, policy, max_steps)
}

/// Steps a freshly reset environment with the policy.
fn play<P>(
    env: &mut HighwayEnv,
    mut obs: Observation,
    seed: u64,
    policy: &P,
    max_steps: usize,
) -> Result<EpisodeSummary, EnvError>
where
    P: Fn(&Observation) -> usize,
{
    let mut s = EpisodeSummary {
        seed,
        steps: 0,
        total_reward: 0.0,
        crashed: false,
        crash_step: None,
        truncated: false,
        final_ego_x: env.cars()[0].x,
        final_ego_v: env.cars()[0].v,
    };
    while s.steps < max_steps {
        let r = env.step(policy(&obs))?;
        s.steps += 1;
        s.total_reward += r.reward;
        obs = r.obs;
        if r.terminated {
            s.crashed = true;
            s.crash_step = Some(s.steps);
            break;
        }
        if r.truncated {
            s.truncated = true;
            break;
        }
    }
    s.final_ego_x = env.cars()[0].x;
    s.final_ego_v = env.cars()[0].v;
    Ok(s)
}

/// [`run_episode_from_observation`] for every (seed, observation), in parallel.
pub fn rollouts_from_observations<P>(
    cfg: &EnvConfig,
    starts: &[(u64, [f64; 25])],
    policy: P,
    max_steps: usize,
) -> Result<Vec<EpisodeSummary>, EnvError>
where
    P: Fn(&Observation) -> usize + Sync,
{
    cfg.validate()?;
    starts
        .par_iter()
        .map_init(
            || HighwayEnv::new(cfg.clone()),
            |env, (seed, obs)| match env {
                Ok(env) => run_episode_from_observation(env, *seed, obs, &policy, max_steps),
                Err(e) => Err(e.clone()),
            },
        )
        .collect()
}

/// [`run_episode`] for every seed, in parallel on the current rayon pool.
pub fn rollouts<P>(
    cfg: &EnvConfig,
    seeds: &[u64],
    policy: P,
    max_steps: usize,
) -> Result<Vec<EpisodeSummary>, EnvError>
where
    P: Fn(&Observation) -> usize + Sync,
{
    cfg.validate()?;
    seeds
        .par_iter()
        .map_init(
            || HighwayEnv::new(cfg.clone()),
            |env, &seed| match env {
                Ok(env) => run_episode(env, seed, &policy, max_steps),
                Err(e) => Err(e.clone()),
            },
        )
        .collect()
}
