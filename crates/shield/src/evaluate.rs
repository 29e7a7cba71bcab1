//! The paper's Table 1: the network alone, monitored (VeriPhy) and shielded (JSC), from initial
//! states inside the dL invariant, in the artifact's environments.
//!
//! Set-up as the artifact's `monitoring_evaluation-relaxed.py`: single-lane highway-fast-v0, the
//! ABZ reward, vehicle density 0.5, 30 policy steps, `Vehicle.MIN_SPEED = 0` (a soft floor as in
//! highway-env's clip). Environments ([`EvalEnv`]): IDM traffic with `DiscreteAction` [-5, 5];
//! braking traffic (every other car the artifact's `BrakingVehicle`, minimum speed 1 m/s, the ego's
//! brake -Bmin); the weak ego brake (-3 / 0 / +5 in IDM traffic); and the older variant where only
//! the front car brakes. Initial states ([`Sampler`]): the artifact's (scenes of the braking
//! environment kept under the monitor's relaxed invariant and increasing speeds, then seeded into
//! each environment as observations), or scenes of the evaluated environment that satisfy the
//! exact NCubeV precondition, replayed from their seed.

use crate::monitor::ActionMonitor;
use crate::policy::{Controller, QPolicy};
use highway::config::OtherVehicles;
use highway::invariant::{rejection_sample, rejection_sample_by, DlConstants};
use highway::{ActionConfig, EnvConfig, HighwayEnv, RewardConfig};
use rayon::prelude::*;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum EvalEnv {
    /// highway-env's IDM traffic; the ego brakes at -5 (the artifact's "default").
    Idm,
    /// The artifact's braking traffic: every other car brakes at -5 m/s² from reset and ignores
    /// IDM, down to 1 m/s (`BrakingVehicle.MIN_SPEED` as the Table 1 script sets it); the ego's
    /// brake achieves only -Bmin. The paper's "frontBrake" rows.
    Braking,
    /// The artifact's weak ego brake: IDM traffic, the ego's actions -3 / 0 / +5.
    WeakBrake,
    /// Only the car ahead brakes (-5 m/s², never below 0); the ego's brake is -Bmin.
    FrontBrake,
}

impl EvalEnv {
    /// The environment's name in tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            EvalEnv::Idm => "IDM traffic",
            EvalEnv::Braking => "braking traffic",
            EvalEnv::WeakBrake => "weak ego brake",
            EvalEnv::FrontBrake => "front car brakes",
        }
    }
}

/// How an evaluation's initial states are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Sampler {
    /// The artifact's Table 1 set-up: `reset()` scenes of the braking-traffic environment for
    /// consecutive seeds, kept when the monitor's relaxed invariant holds and the other cars'
    /// relative speeds increase (`obs[8] < obs[13] < obs[18] < obs[23]`); every environment then
    /// starts from the same observations, seeded as the artifact's `set_observation_seed` does
    /// (only the ego and the observed cars).
    Artifact,
    /// The artifact's states (the same acceptance rule and seeds), each episode replaying its
    /// whole braking-traffic scene from the seed instead of seeding the observation (in the
    /// braking environment only: another environment would generate another scene). Isolates
    /// what observation seeding changes.
    ArtifactScenes,
    /// Scenes of the evaluated environment whose observation satisfies the exact NCubeV
    /// precondition (Hback, cars 3-5 ordered), each episode replaying its scene from the seed.
    Scenes,
}

#[derive(Clone, Debug)]
pub struct EvalConfig {
    pub env: EvalEnv,
    pub sampler: Sampler,
    pub controller: Controller,
    pub episodes: usize,
    pub sim_freq: u32,
    /// The first reset seed tried by the initial-state sampler.
    pub seed: u64,
    /// Bmin of the monitor and of the initial-state invariant.
    pub b_min: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    pub episodes: usize,
    pub reward_mean: f64,
    pub reward_std: f64,
    pub crash_rate: f64,
    pub crashes: usize,
    /// Counts of brake, idle, accelerate over all steps.
    pub actions: [u64; 3],
    /// Steps where the monitor or shield changed the network's action.
    pub interventions: u64,
    /// Those of them at a state definitely inside the monitor's invariant (interval
    /// arithmetic on the observation): where a network verified against the NN property has
    /// no reason to be overruled. The others are outside, where the property says nothing.
    pub interventions_inside_invariant: u64,
    /// Reset seeds tried to find the initial states inside the invariant.
    pub sampled_scenes: u64,
    /// Wall time of the episodes (plus the initial-state sampling for [`evaluate`]).
    pub time_s: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Env(#[from] highway::EnvError),
    #[error("{0}")]
    Setup(String),
}

/// The environment configuration of the evaluation.
pub fn env_config(cfg: &EvalConfig) -> Result<EnvConfig, EvalError> {
    let mut e = EnvConfig::highway_fast_v0();
    e.vehicles_density = 0.5;
    e.duration = 30.0;
    e.simulation_frequency = cfg.sim_freq;
    e.action = match cfg.env {
        // highway-env's DiscreteAction [-5, 5]: brake -5, idle 0, accelerate 5.
        EvalEnv::Idm => ActionConfig::Discrete {
            acceleration_range: (-5.0, 5.0),
        },
        // The worst case the model allows: the ego's brake achieves only -Bmin.
        EvalEnv::Braking | EvalEnv::FrontBrake => ActionConfig::Asymmetric {
            brake: -cfg.b_min,
            accelerate: 5.0,
        },
        EvalEnv::WeakBrake => ActionConfig::Asymmetric {
            brake: -3.0,
            accelerate: 5.0,
        },
    };
    e.reward = RewardConfig::abz();
    e.traffic.front_brake = cfg.env == EvalEnv::FrontBrake;
    if cfg.env == EvalEnv::Braking {
        e.traffic.others = OtherVehicles::Braking;
        e.traffic.braking_min_speed = 1.0;
    }
    // The artifact's evaluation patches `Vehicle.MIN_SPEED = 0` so that braking never reverses.
    e.min_speed = 0.0;
    e.validate()
        .map_err(|c| EvalError::Env(highway::EnvError::Config(c)))?;
    Ok(e)
}

struct Episode {
    reward: f64,
    crashed: bool,
    actions: [u64; 3],
    interventions: u64,
    interventions_inside: u64,
}

/// Runs the evaluation. Episodes run in parallel; each depends only on its seed, so the report
/// is the same for every thread count.
pub fn evaluate(
    policy: &QPolicy,
    monitor: &ActionMonitor,
    cfg: &EvalConfig,
) -> Result<EvalReport, EvalError> {
    let init = initial_states(cfg, monitor)?;
    let mut r = evaluate_from(policy, monitor, cfg, &init)?;
    r.time_s += init.time_s;
    Ok(r)
}

/// The initial states of an evaluation: they depend only on the sampler, the scene generator
/// (seed, density, simulation settings, and for [`Sampler::Scenes`] the evaluated environment's
/// traffic) and the invariant, not on the controller, so one set serves every row of the table
/// that shares them.
pub struct InitialStates {
    pub states: Vec<highway::invariant::InitialState>,
    pub scenes: u64,
    pub time_s: f64,
}

pub fn initial_states(
    cfg: &EvalConfig,
    monitor: &ActionMonitor,
) -> Result<InitialStates, EvalError> {
    let started = std::time::Instant::now();
    let max_proposals = (cfg.episodes as u64).saturating_mul(1000).max(10_000);
    let (initial, stats) = match cfg.sampler {
        Sampler::Scenes => {
            let env_cfg = env_config(cfg)?;
            let consts = DlConstants::paper(cfg.b_min);
            rejection_sample(&env_cfg, &consts, cfg.seed, cfg.episodes, max_proposals)?
        }
        Sampler::Artifact | Sampler::ArtifactScenes => {
            if cfg.sampler == Sampler::ArtifactScenes && cfg.env != EvalEnv::Braking {
                return Err(EvalError::Setup(
                    "the artifact-scenes sampler replays braking-traffic scenes: use it with the braking environment".into(),
                ));
            }
            let braking = env_config(&EvalConfig {
                env: EvalEnv::Braking,
                ..cfg.clone()
            })?;
            rejection_sample_by(&braking, cfg.seed, cfg.episodes, max_proposals, |obs| {
                artifact_accepts(monitor, obs)
            })?
        }
    };
    if initial.len() < cfg.episodes {
        return Err(EvalError::Setup(format!(
            "only {} of {} initial states inside the invariant after {} scenes",
            initial.len(),
            cfg.episodes,
            stats.proposals
        )));
    }
    Ok(InitialStates {
        states: initial,
        scenes: stats.proposals,
        time_s: started.elapsed().as_secs_f64(),
    })
}

/// [`Sampler::Artifact`]'s acceptance rule on a `reset()` observation of the braking traffic:
/// the invariant, decided in outward-rounded intervals on the f32 observation the network reads
/// (undecided counts as outside) with the monitor's relaxed speed bounds, and increasing relative
/// speeds of the other cars.
fn artifact_accepts(monitor: &ActionMonitor, obs: &highway::Observation) -> bool {
    let inside = monitor
        .observe(obs)
        .is_some_and(|s| monitor.inside_invariant(&s));
    inside && obs[8] < obs[13] && obs[13] < obs[18] && obs[18] < obs[23]
}

/// [`evaluate`] from initial states sampled before (with the same seed, density and Bmin).
pub fn evaluate_from(
    policy: &QPolicy,
    monitor: &ActionMonitor,
    cfg: &EvalConfig,
    init: &InitialStates,
) -> Result<EvalReport, EvalError> {
    let started = std::time::Instant::now();
    let env_cfg = env_config(cfg)?;
    let initial = &init.states[..cfg.episodes.min(init.states.len())];
    let steps = (env_cfg.duration * env_cfg.policy_frequency as f64) as usize;
    let results: Vec<Result<Episode, EvalError>> = initial
        .par_iter()
        .map_init(
            || HighwayEnv::new(env_cfg.clone()),
            |env, init| {
                let env = env.as_mut().map_err(|e| EvalError::Env(e.clone()))?;
                let mut obs = match cfg.sampler {
                    Sampler::Scenes | Sampler::ArtifactScenes => env.reset(init.seed),
                    Sampler::Artifact => env.reset_from_observation(init.seed, &init.obs)?,
                };
                let mut ep = Episode {
                    reward: 0.0,
                    crashed: false,
                    actions: [0; 3],
                    interventions: 0,
                    interventions_inside: 0,
                };
                for _ in 0..steps {
                    let q = policy.q_values(&obs);
                    let d = cfg.controller.decide(&q, &obs, monitor);
                    ep.actions[d.action] += 1;
                    ep.interventions += u64::from(d.intervened);
                    if d.intervened
                        && monitor
                            .observe(&obs)
                            .is_some_and(|s| monitor.inside_invariant(&s))
                    {
                        ep.interventions_inside += 1;
                    }
                    let r = env.step(d.action)?;
                    ep.reward += r.reward;
                    obs = r.obs;
                    if r.info.crashed {
                        ep.crashed = true;
                    }
                    if r.terminated || r.truncated {
                        break;
                    }
                }
                Ok(ep)
            },
        )
        .collect();
    let mut rewards = Vec::with_capacity(results.len());
    let mut actions = [0u64; 3];
    let mut interventions = 0;
    let mut interventions_inside_invariant = 0;
    let mut crashes = 0;
    for r in results {
        let ep = r?;
        rewards.push(ep.reward);
        for (total, n) in actions.iter_mut().zip(ep.actions) {
            *total += n;
        }
        interventions += ep.interventions;
        interventions_inside_invariant += ep.interventions_inside;
        crashes += usize::from(ep.crashed);
    }
    let n = rewards.len() as f64;
    let mean = rewards.iter().sum::<f64>() / n;
    // Population standard deviation (numpy's default `np.std`, as the artifact reports it).
    let std = (rewards.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    Ok(EvalReport {
        episodes: rewards.len(),
        reward_mean: mean,
        reward_std: std,
        crash_rate: crashes as f64 / n,
        crashes,
        actions,
        interventions,
        interventions_inside_invariant,
        sampled_scenes: init.scenes,
        time_s: started.elapsed().as_secs_f64(),
    })
}

/// Table 1 as two bar charts: reward (± standard deviation) and crash rate per controller, one
/// bar series per environment. `rows` are (environment, controller, report) in table order.
pub fn table_figures(rows: &[(EvalEnv, Controller, &EvalReport)]) -> [figures::Figure; 2] {
    let mut controllers: Vec<Controller> = Vec::new();
    let mut envs: Vec<EvalEnv> = Vec::new();
    for (e, c, _) in rows {
        if !controllers.contains(c) {
            controllers.push(*c);
        }
        if !envs.contains(e) {
            envs.push(*e);
        }
    }
    let names: Vec<String> = controllers
        .iter()
        .map(|c| match c {
            Controller::Nn => "NN alone".to_string(),
            Controller::Monitor => "monitor (VeriPhy)".to_string(),
            Controller::Shield => "shield (JSC)".to_string(),
        })
        .collect();
    let cats: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut reward = figures::Figure::new(
        "Table 1: reward per episode (mean ± std)",
        "controller",
        "reward",
    )
    .categories(&cats);
    let mut crash = figures::Figure::new("Table 1: crash rate", "controller", "crash rate (%)")
        .categories(&cats);
    for e in &envs {
        let pick = |c: &Controller| rows.iter().find(|(re, rc, _)| re == e && rc == c);
        // A controller missing in one environment gets no bar there (height 0, no error).
        let means: Vec<f64> = controllers
            .iter()
            .map(|c| pick(c).map_or(0.0, |r| r.2.reward_mean))
            .collect();
        let stds: Vec<f64> = controllers
            .iter()
            .map(|c| pick(c).map_or(0.0, |r| r.2.reward_std))
            .collect();
        let rates: Vec<f64> = controllers
            .iter()
            .map(|c| pick(c).map_or(0.0, |r| 100.0 * r.2.crash_rate))
            .collect();
        let name = e.label().to_string();
        reward = reward.with(figures::Series::bars(&name, &means, &stds));
        crash = crash.with(figures::Series::bars(&name, &rates, &[]));
    }
    [reward, crash]
}
