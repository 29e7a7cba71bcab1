//! Training configuration files (TOML). Every key is required and unknown keys are refused, so
//! a run is fully described by its file plus the seed; errors name the file, line and column.

use highway::{ActionConfig, EnvConfig, RewardConfig};
use logic::Diagnostic;
use serde::{Deserialize, Serialize};

/// A whole training run.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Seed of every random choice (weights, exploration, replay sampling, scenes).
    pub seed: u64,
    /// Environment steps.
    pub steps: u64,
    pub network: NetworkConfig,
    pub dqn: DqnConfig,
    pub env: TrainEnvConfig,
    pub eval: PeriodicEvalConfig,
    /// Verification-guided training (`dlguard train --verify-loop`): absent in a plain
    /// training configuration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verify_loop: Option<crate::loop_config::VerifyLoopConfig>,
}

/// The MLP on the flattened 5x5 observation: 25 -> hidden... -> 3, ReLU between layers.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    pub hidden: Vec<usize>,
}

/// DQN hyperparameters, named as in Stable-Baselines3's `DQN`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DqnConfig {
    pub learning_rate: f64,
    pub buffer_size: usize,
    /// Environment steps with uniformly random actions and no gradient steps.
    pub learning_starts: u64,
    pub batch_size: usize,
    pub gamma: f64,
    /// Hard target-network copy every this many environment steps (tau = 1).
    pub target_update_interval: u64,
    /// Gradient steps happen every `train_freq` environment steps ...
    pub train_freq: u64,
    /// ... and there are `gradient_steps` of them each time.
    pub gradient_steps: u64,
    /// Epsilon falls linearly from `exploration_initial_eps` to `exploration_final_eps` over
    /// this fraction of `steps`, then stays.
    pub exploration_fraction: f64,
    pub exploration_initial_eps: f64,
    pub exploration_final_eps: f64,
    /// Huber (smooth L1) loss threshold; SB3 uses 1.
    pub huber_delta: f64,
    /// Gradients are rescaled to at most this global L2 norm (SB3 default 10); 0 disables.
    pub max_grad_norm: f64,
    pub adam_beta1: f64,
    pub adam_beta2: f64,
    pub adam_eps: f64,
}

/// The ego's three actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActionKind {
    /// highway-env `DiscreteAction` over `[brake, accelerate]` (the middle action is their mean).
    Discrete,
    /// The artifact's `AsymmetricDiscreteAction`: brake / 0 / accelerate.
    Asymmetric,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardKind {
    /// highway-env's default reward weights.
    HighwayEnv,
    /// The ABZ'25 reward (-crashed + v/40 + 1) / 2.
    Abz,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaseEnv {
    HighwayV0,
    HighwayFastV0,
}

/// The training environment: a highway-env preset with the keys that the two regimes change.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrainEnvConfig {
    pub base: BaseEnv,
    pub vehicles_count: usize,
    pub vehicles_density: f64,
    pub duration: f64,
    pub simulation_frequency: u32,
    pub policy_frequency: u32,
    pub action: ActionKind,
    pub brake: f64,
    pub accelerate: f64,
    pub reward: RewardKind,
    /// `Vehicle.MIN_SPEED` (highway-env: -40; the artifact's evaluation: 0).
    pub min_speed: f64,
    /// The car ahead brakes from the start of each episode.
    pub front_brake: bool,
    /// Per control round, each other car starts an emergency brake with this probability.
    pub brake_probability: f64,
    pub brake_deceleration: f64,
    /// Fraction of episodes that start from a state drawn inside the dL invariant (the rest
    /// start from highway-env's own scene generator).
    pub invariant_fraction: f64,
    /// Bmin of that invariant.
    pub invariant_b_min: f64,
}

/// Which checkpoint is "best".
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Selection {
    /// Highest mean evaluation reward.
    Reward,
    /// Lowest crash rate, then highest mean reward.
    CrashThenReward,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EvalEnvKind {
    Idm,
    FrontBrake,
}

/// Periodic evaluation of the greedy network on a fixed set of initial states inside the
/// invariant (the Table 1 set-up of `shield::evaluate`, with its own seed so that the set is
/// disjoint from the final check's default seed 0).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicEvalConfig {
    pub every: u64,
    pub episodes: usize,
    pub env: EvalEnvKind,
    pub sim_freq: u32,
    pub b_min: f64,
    pub seed: u64,
    pub select: Selection,
}

impl TrainEnvConfig {
    /// The simulator configuration.
    pub fn env_config(&self) -> EnvConfig {
        let mut e = match self.base {
            BaseEnv::HighwayV0 => EnvConfig::highway_v0(),
            BaseEnv::HighwayFastV0 => EnvConfig::highway_fast_v0(),
        };
        e.vehicles_count = self.vehicles_count;
        e.vehicles_density = self.vehicles_density;
        e.duration = self.duration;
        e.simulation_frequency = self.simulation_frequency;
        e.policy_frequency = self.policy_frequency;
        e.action = match self.action {
            ActionKind::Discrete => ActionConfig::Discrete {
                acceleration_range: (self.brake, self.accelerate),
            },
            ActionKind::Asymmetric => ActionConfig::Asymmetric {
                brake: self.brake,
                accelerate: self.accelerate,
            },
        };
        e.reward = match self.reward {
            RewardKind::HighwayEnv => RewardConfig::highway_env_default(),
            RewardKind::Abz => RewardConfig::abz(),
        };
        e.min_speed = self.min_speed;
        e.traffic.front_brake = self.front_brake;
        e.traffic.brake_probability = self.brake_probability;
        e.traffic.brake_deceleration = self.brake_deceleration;
        e
    }
}

/// A configuration value that parses but cannot be used: (section, key, why).
#[derive(Clone, Debug, PartialEq)]
pub struct Invalid {
    pub section: Option<&'static str>,
    pub key: &'static str,
    pub message: String,
}

fn invalid(
    section: Option<&'static str>,
    key: &'static str,
    message: impl Into<String>,
) -> Invalid {
    Invalid {
        section,
        key,
        message: message.into(),
    }
}

impl TrainConfig {
    /// Parses and validates a configuration file's text. `file` is only used in messages.
    pub fn parse(file: &str, source: &str) -> Result<TrainConfig, Box<Diagnostic>> {
        let cfg: TrainConfig = toml::from_str(source).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            Box::new(Diagnostic::new(file, source, span, e.message().to_string()))
        })?;
        cfg.validate().map_err(|bad| {
            let span = key_span(source, bad.section, bad.key).unwrap_or(0..0);
            Box::new(Diagnostic::new(
                file,
                source,
                span,
                format!("{}: {}", bad.key, bad.message),
            ))
        })?;
        Ok(cfg)
    }

    /// The configuration as TOML (what `parse` reads back to the same value).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a TrainConfig always serialises")
    }

    /// Range and consistency checks of everything training relies on.
    pub fn validate(&self) -> Result<(), Invalid> {
        let net = Some("network");
        let dqn = Some("dqn");
        let env = Some("env");
        let eval = Some("eval");
        if self.steps == 0 {
            return Err(invalid(None, "steps", "must be positive"));
        }
        if self.network.hidden.is_empty() || self.network.hidden.contains(&0) {
            return Err(invalid(
                net,
                "hidden",
                "needs at least one hidden layer, each of positive width",
            ));
        }
        let d = &self.dqn;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(d.learning_rate) {
            return Err(invalid(dqn, "learning_rate", "must be finite and > 0"));
        }
        if d.buffer_size == 0 {
            return Err(invalid(dqn, "buffer_size", "must be positive"));
        }
        if d.batch_size == 0 {
            return Err(invalid(dqn, "batch_size", "must be positive"));
        }
        if d.batch_size > d.buffer_size {
            return Err(invalid(
                dqn,
                "batch_size",
                format!("must be at most buffer_size ({})", d.buffer_size),
            ));
        }
        if d.gradient_steps == 0 {
            return Err(invalid(dqn, "gradient_steps", "must be positive"));
        }
        if !(d.gamma.is_finite() && (0.0..1.0).contains(&d.gamma)) {
            return Err(invalid(dqn, "gamma", "must be in [0, 1)"));
        }
        if d.target_update_interval == 0 {
            return Err(invalid(dqn, "target_update_interval", "must be positive"));
        }
        if d.train_freq == 0 {
            return Err(invalid(dqn, "train_freq", "must be positive"));
        }
        if !(d.exploration_fraction.is_finite() && d.exploration_fraction > 0.0) {
            return Err(invalid(
                dqn,
                "exploration_fraction",
                "must be finite and > 0",
            ));
        }
        for (key, e) in [
            ("exploration_initial_eps", d.exploration_initial_eps),
            ("exploration_final_eps", d.exploration_final_eps),
        ] {
            if !(0.0..=1.0).contains(&e) {
                return Err(invalid(dqn, key, "must be in [0, 1]"));
            }
        }
        if !pos(d.huber_delta) {
            return Err(invalid(dqn, "huber_delta", "must be finite and > 0"));
        }
        if !(d.max_grad_norm.is_finite() && d.max_grad_norm >= 0.0) {
            return Err(invalid(dqn, "max_grad_norm", "must be finite and >= 0"));
        }
        for (key, b) in [("adam_beta1", d.adam_beta1), ("adam_beta2", d.adam_beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Err(invalid(dqn, key, "must be in [0, 1)"));
            }
        }
        if !pos(d.adam_eps) {
            return Err(invalid(dqn, "adam_eps", "must be finite and > 0"));
        }
        let e = &self.env;
        if !(0.0..=1.0).contains(&e.invariant_fraction) {
            return Err(invalid(env, "invariant_fraction", "must be in [0, 1]"));
        }
        if !(e.invariant_b_min > 0.0 && e.invariant_b_min <= 5.0) {
            return Err(invalid(
                env,
                "invariant_b_min",
                "must be in (0, 5] (Bmin <= Bmax = 5)",
            ));
        }
        if let Err(c) = e.env_config().validate() {
            // The simulator's own key names match this section's, except for the action.
            let key = match c.key {
                "acceleration_range" | "action" => "brake",
                k => [
                    "vehicles_count",
                    "vehicles_density",
                    "duration",
                    "simulation_frequency",
                    "min_speed",
                    "brake_probability",
                    "brake_deceleration",
                ]
                .into_iter()
                .find(|n| *n == k)
                .unwrap_or("base"),
            };
            return Err(invalid(env, key, c.message));
        }
        if e.duration * e.policy_frequency as f64 > 1e6 {
            return Err(invalid(
                env,
                "duration",
                "at most 1e6 policy steps per episode",
            ));
        }
        let v = &self.eval;
        if v.every == 0 {
            return Err(invalid(eval, "every", "must be positive"));
        }
        if v.episodes == 0 {
            return Err(invalid(eval, "episodes", "must be positive"));
        }
        if v.sim_freq == 0 {
            return Err(invalid(eval, "sim_freq", "must be positive"));
        }
        if !(v.b_min > 0.0 && v.b_min <= 5.0) {
            return Err(invalid(
                eval,
                "b_min",
                "must be in (0, 5] (Bmin <= Bmax = 5)",
            ));
        }
        if let Some(l) = &self.verify_loop {
            l.validate()
                .map_err(|(key, message)| invalid(Some("verify_loop"), key, message))?;
        }
        Ok(())
    }
}

/// Byte range of `key = ...` inside `[section]` (or before the first table when `section` is
/// `None`), for locating validation errors. Falls back to the section header.
fn key_span(source: &str, section: Option<&str>, key: &str) -> Option<std::ops::Range<usize>> {
    let mut current: Option<String> = None;
    let mut offset = 0;
    let mut header = None;
    for line in source.split_inclusive('\n') {
        let t = line.trim();
        if t.starts_with('[') {
            let name = t
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim();
            current = Some(name.to_string());
            if Some(name) == section {
                header = Some(offset..offset + line.trim_end().len());
            }
        } else if current.as_deref() == section {
            if let Some(rest) = t.strip_prefix(key) {
                if rest.trim_start().starts_with('=') {
                    let start = offset + (line.len() - line.trim_start().len());
                    return Some(start..start + key.len());
                }
            }
        }
        offset += line.len();
    }
    header
}

#[cfg(test)]
mod tests {
    use super::*;

    const IMPROVED: &str = include_str!("../../../configs/train/improved.toml");
    const FIRST: &str = include_str!("../../../configs/train/first.toml");

    #[test]
    fn committed_configs_parse() {
        let i = TrainConfig::parse("improved.toml", IMPROVED).unwrap();
        assert_eq!(i.network.hidden, vec![16, 16]);
        assert_eq!(i.steps, 40_000);
        assert_eq!(i.dqn.buffer_size, 35_000);
        assert_eq!(i.env.brake_probability, 0.15);
        assert_eq!(i.env.invariant_fraction, 0.8);
        let f = TrainConfig::parse("first.toml", FIRST).unwrap();
        assert_eq!(f.network.hidden, vec![256, 256]);
        assert_eq!(f.steps, 20_000);
        assert_eq!(f.dqn.buffer_size, 15_000);
        for c in [&i, &f] {
            assert_eq!(c.dqn.learning_rate, 5e-4);
            assert_eq!(c.dqn.learning_starts, 200);
            assert_eq!(c.dqn.batch_size, 32);
            assert_eq!(c.dqn.target_update_interval, 50);
            assert_eq!(c.dqn.exploration_fraction, 0.3);
        }
    }

    #[test]
    fn toml_round_trip() {
        let i = TrainConfig::parse("improved.toml", IMPROVED).unwrap();
        assert_eq!(TrainConfig::parse("again.toml", &i.to_toml()).unwrap(), i);
    }

    #[test]
    fn missing_key_is_located() {
        let src = IMPROVED.replace("gamma = 0.9\n", "");
        let d = TrainConfig::parse("x.toml", &src).unwrap_err();
        assert!(d.message.contains("gamma"), "{}", d.message);
        let (line, _) = d.line_col();
        // The span points at the [dqn] table that lacks the key.
        let dqn_line = src.lines().position(|l| l.trim() == "[dqn]").unwrap() + 1;
        assert!(line >= dqn_line, "line {line} before [dqn] at {dqn_line}");
    }

    #[test]
    fn unknown_key_and_bad_syntax_are_located() {
        let src = IMPROVED.replace("gamma = 0.9", "gamma = 0.9\ngamme = 0.8");
        let d = TrainConfig::parse("x.toml", &src).unwrap_err();
        assert!(d.message.contains("gamme"), "{}", d.message);
        let want = src.lines().position(|l| l.starts_with("gamme")).unwrap() + 1;
        assert_eq!(d.line_col().0, want);
        let src = IMPROVED.replace("gamma = 0.9", "gamma = = 0.9");
        let d = TrainConfig::parse("x.toml", &src).unwrap_err();
        let want = src.lines().position(|l| l.starts_with("gamma")).unwrap() + 1;
        assert_eq!(d.line_col().0, want);
    }

    #[test]
    fn out_of_range_values_are_located() {
        let src = IMPROVED.replace("gamma = 0.9", "gamma = 1.5");
        let d = TrainConfig::parse("x.toml", &src).unwrap_err();
        assert!(d.message.starts_with("gamma:"), "{}", d.message);
        let want = src.lines().position(|l| l.starts_with("gamma")).unwrap() + 1;
        assert_eq!(d.line_col(), (want, 1));
        let src = IMPROVED.replace("brake_probability = 0.15", "brake_probability = 2.0");
        let d = TrainConfig::parse("x.toml", &src).unwrap_err();
        assert!(d.message.starts_with("brake_probability:"), "{}", d.message);
    }
}
