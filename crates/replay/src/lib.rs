//! Counterexample replay (the paper's verification table and "Euler crashes").
//!
//! Every certain region of a `dlguard verify --regions` run is seeded into the simulator from its
//! exact witness, with the artifact's observation seeding (only the ego and the observed cars;
//! [`highway::HighwayEnv::reset_from_observation`]), and run with the chosen controller. The
//! always-brake controller runs from the same scene; each of its crashes is re-run at 100 Hz and
//! 1000 Hz, and one that disappears at 1000 Hz is an *Euler crash* (an artefact of the
//! simulator's explicit integration, which the continuous model does not have). Each NN crash is
//! re-run at 1000 Hz as well. Optionally, `K` further points per region are drawn inside the
//! region's exact polytope ([`sample::hit_and_run`], every point exactly checked) and replayed
//! the same way, giving a crash fraction per region.
//!
//! Input checking is in [`input`]: a regions file of another network or specification, or a
//! damaged line, is an error that names the line.

pub mod input;
pub mod plots;
pub mod sample;

use highway::config::{Integrator, Physics, SpecConfig};
use highway::{EnvConfig, EnvError, HighwayEnv};
use input::CheckedRegion;
use serde::Serialize;
use shield::{ActionMonitor, Controller, EvalConfig, EvalEnv, MonitorConstants, QPolicy};

/// Who drives the ego car in a replay.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ReplayController {
    /// The network alone (the paper's replay).
    Nn,
    /// Always brake (the paper's safety check of the fallback).
    Brake,
    /// The VeriPhy-style monitor with braking fallback.
    Monitor,
    /// The JSC shield.
    Shield,
}

#[derive(Clone, Debug)]
pub struct ReplayConfig {
    /// `Idm` (the artifact's default), `WeakBrake` or `Braking`.
    pub env: EvalEnv,
    pub controller: ReplayController,
    pub sim_freq: u32,
    pub samples_per_region: usize,
    /// Seeds of the scenes' random streams (IDM exponents) and of the sampling walks: a region
    /// uses `seed` plus a hash of its exact witness ([`scene_seed`]), so its result does not
    /// depend on where it sits in the file.
    pub seed: u64,
    /// Bmin of the ego's brake in braking traffic, and of the monitors.
    pub b_min: f64,
    /// Monitor and shield with the margin for the simulator's Euler integration.
    pub euler_margin: bool,
    /// Speed bounds of the monitors' invariant (the artifact's relaxed `[-0.5, 40.5]`).
    pub invariant_speeds: (f64, f64),
    /// Run in the simulator's ABZ-spec physics with the exact integrator and the car ahead
    /// braking at Bmax (the dL model's own dynamics and worst case) instead of highway-env's.
    /// Witnesses with a speed outside the model's `[0, V]` cannot be seeded there; they are
    /// skipped and counted as `speed_outside_spec`.
    pub spec_physics: bool,
}

/// The skip reason of regions [`ReplayConfig::spec_physics`] cannot seed.
pub const SKIP_SPEED_OUTSIDE_SPEC: &str = "speed_outside_spec";

/// Rerun frequencies of the Euler check.
pub const EULER_FREQS: [u32; 2] = [100, 1000];

/// The always-brake crash re-run at finer integration.
#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct EulerCheck {
    pub brake_crashed_100hz: bool,
    pub brake_crashed_1000hz: bool,
    /// The crash disappears at 1000 Hz.
    pub euler_crash: bool,
}

/// Replays of the exactly checked points drawn inside the region.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SampleReplay {
    pub drawn: usize,
    pub rejected: usize,
    pub crashed: usize,
    pub crash_fraction: Option<f64>,
}

/// One JSONL line of `dlguard replay --out`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RegionReplay {
    /// 1-based line of the regions file.
    pub region: usize,
    pub crashed: bool,
    /// Policy step (0-based) of the crash.
    pub crash_step: Option<usize>,
    pub brake_crashed: bool,
    /// Present when always-brake crashed.
    pub euler: Option<EulerCheck>,
    /// Present when the controller crashed: whether it crashes at 1000 Hz too.
    pub crash_persists_1000hz: Option<bool>,
    /// The seeded observation satisfies the invariant of the Euler-margin monitor (the model of
    /// the simulator's frames): there always-brake must never crash.
    pub inside_euler_invariant: bool,
    pub samples: Option<SampleReplay>,
}

#[derive(Clone, Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error("{0}")]
    Setup(String),
}

/// Runs replays for one network and configuration.
pub struct Replayer<'a> {
    net: &'a nn::Network,
    policy: QPolicy,
    cfg: ReplayConfig,
    /// The controllers' monitor per frequency (sim_freq, then [`EULER_FREQS`]).
    monitors: Vec<(u32, ActionMonitor)>,
    euler_invariant: ActionMonitor,
    envs: Vec<(u32, EnvConfig)>,
}

const STEPS: usize = 30;

impl<'a> Replayer<'a> {
    /// `entry` is the model entry that defines `NNctrl` (the monitors' source).
    pub fn new(
        net: &'a nn::Network,
        entry: &logic::Entry,
        cfg: ReplayConfig,
    ) -> Result<Self, ReplayError> {
        if !matches!(
            cfg.env,
            EvalEnv::Idm | EvalEnv::WeakBrake | EvalEnv::Braking
        ) {
            return Err(ReplayError::Setup(
                "replay runs in the artifact's environments: default (IDM), weak-brake or braking"
                    .into(),
            ));
        }
        let policy = QPolicy::new(net.clone()).map_err(|e| ReplayError::Setup(e.to_string()))?;
        let consts = MonitorConstants::paper(cfg.b_min);
        let setup = |e: shield::monitor::MonitorBuildError| ReplayError::Setup(e.to_string());
        let mut monitors = Vec::new();
        let mut envs = Vec::new();
        for f in std::iter::once(cfg.sim_freq).chain(EULER_FREQS) {
            if envs.iter().any(|(g, _)| *g == f) {
                continue;
            }
            let m = if cfg.euler_margin {
                ActionMonitor::from_entry_euler(entry, consts, cfg.invariant_speeds, f)
            } else {
                ActionMonitor::from_entry(entry, consts, cfg.invariant_speeds)
            }
            .map_err(setup)?;
            monitors.push((f, m));
            let e = shield::evaluate::env_config(&EvalConfig {
                env: cfg.env,
                sampler: shield::Sampler::Artifact,
                controller: Controller::Nn,
                episodes: 1,
                sim_freq: f,
                seed: cfg.seed,
                b_min: cfg.b_min,
            })
            .map_err(|e| ReplayError::Setup(e.to_string()))?;
            let e = if cfg.spec_physics {
                let mut e = e;
                e.physics = Physics::Spec(SpecConfig::paper(cfg.b_min, Integrator::Exact));
                e.traffic.front_brake = true;
                e.validate()
                    .map_err(|c| ReplayError::Setup(EnvError::Config(c).to_string()))?;
                e
            } else {
                e
            };
            envs.push((f, e));
        }
        let euler_invariant =
            ActionMonitor::from_entry_euler(entry, consts, cfg.invariant_speeds, cfg.sim_freq)
                .map_err(setup)?;
        Ok(Replayer {
            net,
            policy,
            cfg,
            monitors,
            euler_invariant,
            envs,
        })
    }

    pub fn config(&self) -> &ReplayConfig {
        &self.cfg
    }

    /// One episode from `obs` at frequency `freq`: the step of the first crash, if any.
    pub fn episode(
        &self,
        controller: ReplayController,
        freq: u32,
        seed: u64,
        obs: &[f64; 25],
    ) -> Result<Option<usize>, ReplayError> {
        Ok(self.simulate(controller, freq, seed, obs, false)?.0)
    }

    /// [`Self::episode`] with every frame recorded (for the trajectory figures).
    pub fn trajectory(
        &self,
        controller: ReplayController,
        freq: u32,
        seed: u64,
        obs: &[f64; 25],
    ) -> Result<Vec<highway::Frame>, ReplayError> {
        Ok(self.simulate(controller, freq, seed, obs, true)?.1)
    }

    /// The episode: the step of the first crash and, when `record`, every frame.
    fn simulate(
        &self,
        controller: ReplayController,
        freq: u32,
        seed: u64,
        obs: &[f64; 25],
        record: bool,
    ) -> Result<(Option<usize>, Vec<highway::Frame>), ReplayError> {
        let env_cfg = &self.envs.iter().find(|(f, _)| *f == freq).expect("built").1;
        let monitor = &self
            .monitors
            .iter()
            .find(|(f, _)| *f == freq)
            .expect("built")
            .1;
        let mut env = HighwayEnv::new(env_cfg.clone())?;
        let mut o = env.reset_from_observation(seed, obs)?;
        env.record_frames(record);
        let mut crash = None;
        for step in 0..STEPS {
            let action = self.action(controller, &o, monitor);
            let r = env.step(action)?;
            if r.info.crashed {
                crash = Some(step);
                break;
            }
            if r.terminated || r.truncated {
                break;
            }
            o = r.obs;
        }
        Ok((crash, env.take_frames()))
    }

    fn action(
        &self,
        controller: ReplayController,
        o: &[f32; 25],
        monitor: &ActionMonitor,
    ) -> usize {
        let c = match controller {
            ReplayController::Brake => return shield::policy::BRAKE,
            ReplayController::Monitor => Controller::Monitor,
            ReplayController::Shield => Controller::Shield,
            ReplayController::Nn => Controller::Nn,
        };
        c.decide(&self.policy.q_values(o), o, monitor).action
    }

    /// The seed a region's scenes use ([`scene_seed`] with this configuration's seed).
    pub fn seed_of(&self, region: &CheckedRegion) -> u64 {
        scene_seed(self.cfg.seed, region)
    }

    /// Replays one region: the controller, always-brake, their finer-integration reruns, and
    /// the samples. `Ok(None)`: the region cannot be seeded in the spec physics (a speed
    /// outside `[0, V]`; counted as [`SKIP_SPEED_OUTSIDE_SPEC`]).
    pub fn replay(&self, region: &CheckedRegion) -> Result<Option<RegionReplay>, ReplayError> {
        let seed = scene_seed(self.cfg.seed, region);
        let f = self.cfg.sim_freq;
        let obs = &region.seed_observation;
        let crash_step = match self.episode(self.cfg.controller, f, seed, obs) {
            Err(ReplayError::Env(EnvError::SpeedOutsideSpec { .. })) if self.cfg.spec_physics => {
                return Ok(None)
            }
            r => r?,
        };
        let brake = self.episode(ReplayController::Brake, f, seed, obs)?;
        let euler = match brake {
            None => None,
            Some(_) => {
                let c100 = self
                    .episode(ReplayController::Brake, 100, seed, obs)?
                    .is_some();
                let c1000 = self
                    .episode(ReplayController::Brake, 1000, seed, obs)?
                    .is_some();
                Some(EulerCheck {
                    brake_crashed_100hz: c100,
                    brake_crashed_1000hz: c1000,
                    euler_crash: !c1000,
                })
            }
        };
        let crash_persists_1000hz = match crash_step {
            None => None,
            Some(_) => Some(
                self.episode(self.cfg.controller, 1000, seed, obs)?
                    .is_some(),
            ),
        };
        let inside_euler_invariant = {
            let o32 = obs.map(|v| v as f32);
            self.euler_invariant
                .observe(&o32)
                .is_some_and(|s| self.euler_invariant.inside_invariant(&s))
        };
        let samples = if self.cfg.samples_per_region == 0 {
            None
        } else {
            let s = sample::hit_and_run(self.net, region, self.cfg.samples_per_region, seed);
            let mut crashed = 0;
            for (k, p) in s.points.iter().enumerate() {
                let scene = seed.wrapping_mul(31).wrapping_add(k as u64 + 1);
                crashed += usize::from(self.episode(self.cfg.controller, f, scene, p)?.is_some());
            }
            Some(SampleReplay {
                drawn: s.points.len(),
                rejected: s.rejected,
                crashed,
                crash_fraction: (!s.points.is_empty())
                    .then(|| crashed as f64 / s.points.len() as f64),
            })
        };
        Ok(Some(RegionReplay {
            region: region.line,
            crashed: crash_step.is_some(),
            crash_step,
            brake_crashed: brake.is_some(),
            euler,
            crash_persists_1000hz,
            inside_euler_invariant,
            samples,
        }))
    }
}

/// The seed of a region's scene: `seed` plus the 64-bit FNV-1a hash of its exact witness
/// strings, so that a region replays the same in any file and any order.
pub fn scene_seed(seed: u64, region: &CheckedRegion) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for s in region.record.witness_input_exact.iter().flatten() {
        for b in s.bytes().chain(std::iter::once(b',')) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    seed.wrapping_add(h)
}

/// The JSON summary of `dlguard replay`.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Summary {
    /// Lines read (every line is a region).
    pub regions: usize,
    pub replayed: usize,
    /// Regions not replayed, by reason (their status).
    pub skipped: std::collections::BTreeMap<String, usize>,
    pub crashes: usize,
    pub brake_crashes: usize,
    pub euler_crashes: usize,
    /// NN (controller) crashes that remain at 1000 Hz.
    pub nn_crash_persists_1000hz: usize,
    /// Replayed regions whose seed satisfies the Euler-margin invariant, and always-brake
    /// crashes among them (0 is what the Euler lemmas promise).
    pub inside_euler_invariant: usize,
    pub brake_crashes_inside_euler_invariant: usize,
    pub samples_drawn: usize,
    pub samples_rejected: usize,
    pub samples_crashed: usize,
    pub time_s: f64,
}

impl Summary {
    pub fn add(&mut self, r: &RegionReplay) {
        self.replayed += 1;
        self.crashes += usize::from(r.crashed);
        self.brake_crashes += usize::from(r.brake_crashed);
        self.euler_crashes += usize::from(r.euler.as_ref().is_some_and(|e| e.euler_crash));
        self.nn_crash_persists_1000hz += usize::from(r.crash_persists_1000hz == Some(true));
        self.inside_euler_invariant += usize::from(r.inside_euler_invariant);
        self.brake_crashes_inside_euler_invariant +=
            usize::from(r.inside_euler_invariant && r.brake_crashed);
        if let Some(s) = &r.samples {
            self.samples_drawn += s.drawn;
            self.samples_rejected += s.rejected;
            self.samples_crashed += s.crashed;
        }
    }

    /// A region not replayed because of its status (not certain).
    pub fn skip(&mut self, status: nnv::region::RecordStatus) {
        let key = serde_json::to_value(status)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_else(|| format!("{status:?}"));
        self.skip_because(&key);
    }

    pub fn skip_because(&mut self, reason: &str) {
        *self.skipped.entry(reason.to_string()).or_default() += 1;
    }
}
