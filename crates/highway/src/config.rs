//! Environment configuration: the highway-env keys that matter for the single-lane setup,
//! plus the worst-case traffic and ABZ-spec physics switches.

use serde::Serialize;

/// Largest acceleration magnitude a configuration may ask for, m/s² (about 100 g; highway-env's
/// own are at most 6). Larger ones overflow the kinematics into infinities and NaN rows.
pub const MAX_ACCELERATION: f64 = 1e3;

/// The highway-env `DiscreteMetaAction` default target speeds (`MDPVehicle.DEFAULT_TARGET_SPEEDS`).
pub const DEFAULT_TARGET_SPEEDS: [f64; 3] = [20.0, 25.0, 30.0];

/// How the policy's action index is turned into ego control.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum ActionConfig {
    /// `DiscreteAction`, longitudinal only, 3 actions: index 0/1/2 = lo / mid / hi of the range.
    Discrete { acceleration_range: (f64, f64) },
    /// The LS-Lab artifact's `AsymmetricDiscreteAction`: 3 actions with accelerations
    /// `brake` / 0 / `accelerate` (e.g. an ego that brakes at only -Bmin but idles at exactly 0,
    /// which a `DiscreteAction` range such as [-3, 5] cannot express: its middle is 1).
    Asymmetric { brake: f64, accelerate: f64 },
    /// `DiscreteMetaAction`: 5 actions (LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER) when
    /// `lateral`, else 3 (SLOWER, IDLE, FASTER). The ego is an `MDPVehicle`.
    Meta {
        target_speeds: Vec<f64>,
        lateral: bool,
    },
}

impl ActionConfig {
    pub fn n_actions(&self) -> usize {
        match self {
            ActionConfig::Discrete { .. } | ActionConfig::Asymmetric { .. } => 3,
            ActionConfig::Meta { lateral: true, .. } => 5,
            ActionConfig::Meta { lateral: false, .. } => 3,
        }
    }
}

/// `HighwayEnv._reward` weights.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RewardConfig {
    pub collision_reward: f64,
    pub right_lane_reward: f64,
    pub high_speed_reward: f64,
    pub reward_speed_range: (f64, f64),
    pub normalize_reward: bool,
}

impl RewardConfig {
    /// highway-env's defaults (`HighwayEnv.default_config`).
    pub fn highway_env_default() -> Self {
        RewardConfig {
            collision_reward: -1.0,
            right_lane_reward: 0.1,
            high_speed_reward: 0.4,
            reward_speed_range: (20.0, 30.0),
            normalize_reward: true,
        }
    }
    /// The ABZ'25 case study / LS-Lab artifact reward: (-crashed + clip(v/40) + 1) / 2.
    pub fn abz() -> Self {
        RewardConfig {
            collision_reward: -1.0,
            right_lane_reward: 0.0,
            high_speed_reward: 1.0,
            reward_speed_range: (0.0, 40.0),
            normalize_reward: true,
        }
    }
}

/// The two integrators of the ABZ-spec physics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Integrator {
    /// Closed-form constant-acceleration motion per sub-step, with the speed clamp hit at the
    /// exact time it happens; collisions are detected continuously inside the sub-step.
    Exact,
    /// Explicit Euler (`x += v h`, then the clamped speed update); collisions at sub-step ends.
    Euler,
}

/// The physics the dL model assumes (ABZ spec): speeds in [0, V] exactly, ego braking force
/// drawn per control cycle from [b_min, b_max], other cars' accelerations in [-b_max, a_max].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpecConfig {
    pub v_max: f64,
    pub a_max: f64,
    pub b_min: f64,
    pub b_max: f64,
    pub integrator: Integrator,
    /// Control-cycle length drawn per cycle from (0, T] ("reaction time up to T") instead of T.
    /// `HighwayEnv::time` still counts nominal periods, so truncation comes after
    /// `duration * policy_frequency` cycles.
    pub random_cycle: bool,
}

impl SpecConfig {
    /// The paper's constants (V=40, A=5, B_max=5) with the given B_min.
    pub fn paper(b_min: f64, integrator: Integrator) -> Self {
        SpecConfig {
            v_max: 40.0,
            a_max: 5.0,
            b_min,
            b_max: 5.0,
            integrator,
            random_cycle: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Physics {
    /// highway-env 1.12.1 exactly (explicit Euler, soft speed clip, MIN_SPEED = -40, impacts).
    HighwayEnv,
    /// The ABZ-spec physics.
    Spec(SpecConfig),
}

/// Who the other cars are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum OtherVehicles {
    /// highway-env's `IDMVehicle` (its default `other_vehicles_type`).
    Idm,
    /// The ABZ'25 artifact's `BrakingVehicle`: -5 m/s² on every step from reset (the traffic's
    /// `brake_deceleration`), no IDM; its `randomize_behavior` is a no-op, so scene generation
    /// draws no IDM exponent for it; its own `MIN_SPEED` ([`TrafficConfig::braking_min_speed`]).
    Braking,
}

/// Worst-case traffic switches.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrafficConfig {
    /// `other_vehicles_type`.
    pub others: OtherVehicles,
    /// `BrakingVehicle.MIN_SPEED` (the class: 0; the artifact's Table 1 script: 1.0).
    pub braking_min_speed: f64,
    /// The first other car (directly ahead of the ego at reset) brakes from the start.
    pub front_brake: bool,
    /// Per control round, each non-braking other car starts (and keeps) an emergency brake
    /// with this probability (the paper's training variant uses 0.15).
    pub brake_probability: f64,
    /// Emergency braking deceleration magnitude (m/s^2); the speed never goes below 0.
    pub brake_deceleration: f64,
}

impl Default for TrafficConfig {
    fn default() -> Self {
        TrafficConfig {
            others: OtherVehicles::Idm,
            braking_min_speed: 0.0,
            front_brake: false,
            brake_probability: 0.0,
            brake_deceleration: 5.0,
        }
    }
}

/// One environment configuration (highway-env config keys + our extensions).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnvConfig {
    pub lanes_count: usize,
    pub vehicles_count: usize,
    pub vehicles_density: f64,
    pub ego_spacing: f64,
    pub duration: f64,
    pub simulation_frequency: u32,
    pub policy_frequency: u32,
    /// `check_collisions` of the non-ego cars (highway-fast-v0 turns it off).
    pub others_check_collisions: bool,
    pub action: ActionConfig,
    pub reward: RewardConfig,
    pub physics: Physics,
    pub traffic: TrafficConfig,
    /// `Vehicle.MIN_SPEED` for every car (highway-env: -40; the artifact's evaluation sets 0).
    pub min_speed: f64,
}

/// A configuration that cannot be simulated, with the offending key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid environment configuration: {key}: {message}")]
pub struct ConfigError {
    pub key: &'static str,
    pub message: String,
}

fn bad(key: &'static str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        key,
        message: message.into(),
    }
}

impl EnvConfig {
    /// `highway-v0` defaults restricted to one lane (highway-env's default has 4 lanes).
    pub fn highway_v0() -> Self {
        EnvConfig {
            lanes_count: 1,
            vehicles_count: 50,
            vehicles_density: 1.0,
            ego_spacing: 2.0,
            duration: 40.0,
            simulation_frequency: 15,
            policy_frequency: 1,
            others_check_collisions: true,
            action: ActionConfig::Meta {
                target_speeds: DEFAULT_TARGET_SPEEDS.to_vec(),
                lateral: true,
            },
            reward: RewardConfig::highway_env_default(),
            physics: Physics::HighwayEnv,
            traffic: TrafficConfig::default(),
            min_speed: crate::physics::MIN_SPEED,
        }
    }

    /// `highway-fast-v0` defaults restricted to one lane.
    pub fn highway_fast_v0() -> Self {
        EnvConfig {
            vehicles_count: 20,
            ego_spacing: 1.5,
            duration: 30.0,
            simulation_frequency: 5,
            others_check_collisions: false,
            ..Self::highway_v0()
        }
    }

    /// The probe / LS-Lab setup: highway-v0, 1 lane, 4 IDM cars, DiscreteAction [-5, 5], ABZ reward.
    pub fn probe(simulation_frequency: u32) -> Self {
        EnvConfig {
            vehicles_count: 4,
            simulation_frequency,
            action: ActionConfig::Discrete {
                acceleration_range: (-5.0, 5.0),
            },
            reward: RewardConfig::abz(),
            ..Self::highway_v0()
        }
    }

    /// Look up a preset by its gymnasium id.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "highway-v0" => Some(Self::highway_v0()),
            "highway-fast-v0" => Some(Self::highway_fast_v0()),
            _ => None,
        }
    }

    /// Sub-steps per policy step: `int(simulation_frequency // policy_frequency)`.
    pub fn frames(&self) -> usize {
        (self.simulation_frequency / self.policy_frequency) as usize
    }

    /// Checks everything `reset`/`step` rely on, so that they cannot fail later.
    /// Checks every setting (a bad one is an input error, never a NaN trace).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.lanes_count != 1 {
            return Err(bad(
                "lanes_count",
                format!(
                    "only the single-lane road is ported, got {}",
                    self.lanes_count
                ),
            ));
        }
        if !(self.vehicles_density.is_finite() && self.vehicles_density > 0.0) {
            return Err(bad("vehicles_density", "must be finite and > 0"));
        }
        if !(self.ego_spacing.is_finite() && self.ego_spacing > 0.0) {
            return Err(bad("ego_spacing", "must be finite and > 0"));
        }
        if !(self.duration.is_finite() && self.duration >= 0.0) {
            return Err(bad("duration", "must be finite and >= 0"));
        }
        if !self.min_speed.is_finite() || self.min_speed > 0.0 {
            return Err(bad(
                "min_speed",
                format!("must be finite and <= 0, got {}", self.min_speed),
            ));
        }
        if self.simulation_frequency == 0 || self.policy_frequency == 0 {
            return Err(bad(
                "simulation_frequency",
                "simulation and policy frequencies must be positive",
            ));
        }
        if self.simulation_frequency < self.policy_frequency {
            return Err(bad(
                "simulation_frequency",
                "must be at least the policy frequency (otherwise a policy step simulates nothing)",
            ));
        }
        if self.vehicles_count > 10_000 {
            return Err(bad("vehicles_count", "at most 10000 cars"));
        }
        match &self.action {
            ActionConfig::Discrete {
                acceleration_range: (lo, hi),
            } => {
                if !(lo < hi && lo.abs() <= MAX_ACCELERATION && hi.abs() <= MAX_ACCELERATION) {
                    return Err(bad(
                        "acceleration_range",
                        format!("need lo < hi within [-{MAX_ACCELERATION}, {MAX_ACCELERATION}] m/s², got {lo}, {hi}"),
                    ));
                }
            }
            ActionConfig::Asymmetric { brake, accelerate } => {
                if !(*brake <= 0.0
                    && *accelerate >= 0.0
                    && brake.abs() <= MAX_ACCELERATION
                    && accelerate.abs() <= MAX_ACCELERATION)
                {
                    return Err(bad(
                        "action",
                        format!("asymmetric accelerations need brake <= 0 <= accelerate within [-{MAX_ACCELERATION}, {MAX_ACCELERATION}] m/s², got {brake}, {accelerate}"),
                    ));
                }
            }
            ActionConfig::Meta { target_speeds, .. } => {
                if target_speeds.len() < 2 {
                    return Err(bad("target_speeds", "need at least 2 target speeds"));
                }
                if target_speeds.iter().any(|s| !s.is_finite()) {
                    return Err(bad("target_speeds", "must be finite"));
                }
                if target_speeds.windows(2).any(|w| w[0] >= w[1]) {
                    return Err(bad("target_speeds", "must be strictly increasing"));
                }
            }
        }
        let r = &self.reward;
        for (key, v) in [
            ("collision_reward", r.collision_reward),
            ("right_lane_reward", r.right_lane_reward),
            ("high_speed_reward", r.high_speed_reward),
            ("reward_speed_range", r.reward_speed_range.0),
            ("reward_speed_range", r.reward_speed_range.1),
        ] {
            if !v.is_finite() {
                return Err(bad(key, "must be finite"));
            }
        }
        if r.reward_speed_range.0 == r.reward_speed_range.1 {
            return Err(bad("reward_speed_range", "empty range"));
        }
        let t = &self.traffic;
        if !(0.0..=1.0).contains(&t.brake_probability) {
            return Err(bad("brake_probability", "must be in [0, 1]"));
        }
        if !(t.brake_deceleration.is_finite() && t.brake_deceleration >= 0.0) {
            return Err(bad("brake_deceleration", "must be finite and >= 0"));
        }
        if !(crate::physics::MIN_SPEED..=crate::physics::MAX_SPEED).contains(&t.braking_min_speed) {
            return Err(bad(
                "braking_min_speed",
                format!(
                    "must be within [{}, {}] m/s, got {}",
                    crate::physics::MIN_SPEED,
                    crate::physics::MAX_SPEED,
                    t.braking_min_speed
                ),
            ));
        }
        if let Physics::Spec(s) = &self.physics {
            if !matches!(
                self.action,
                ActionConfig::Discrete { .. } | ActionConfig::Asymmetric { .. }
            ) {
                return Err(bad(
                    "action",
                    "the ABZ-spec physics drives the 3-action DiscreteAction controller (brake/idle/accelerate)",
                ));
            }
            let ok = |v: f64| v.is_finite() && v > 0.0;
            if !(ok(s.v_max) && ok(s.a_max) && ok(s.b_min) && ok(s.b_max)) {
                return Err(bad("spec", "V, A, B_min, B_max must be finite and > 0"));
            }
            if s.b_min > s.b_max {
                return Err(bad("spec", "B_min must not exceed B_max"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Accelerations beyond [`MAX_ACCELERATION`] (which overflow the kinematics into NaN rows),
    /// reversed ranges and non-finite values are configuration errors on every path.
    #[test]
    fn accelerations_are_bounded() {
        let with = |action: ActionConfig| {
            let mut c = EnvConfig::highway_v0();
            c.action = action;
            c.validate()
        };
        for (lo, hi) in [(-5.0, 5.0), (-MAX_ACCELERATION, MAX_ACCELERATION)] {
            assert!(with(ActionConfig::Discrete {
                acceleration_range: (lo, hi)
            })
            .is_ok());
        }
        for (lo, hi) in [
            (-1e308, 1e308),
            (5.0, -5.0),
            (1.0, 1.0),
            (f64::NAN, 1.0),
            (-5.0, f64::INFINITY),
        ] {
            let e = with(ActionConfig::Discrete {
                acceleration_range: (lo, hi),
            })
            .unwrap_err();
            assert_eq!(e.key, "acceleration_range", "{lo}, {hi}");
        }
        assert!(with(ActionConfig::Asymmetric {
            brake: -5.0,
            accelerate: 3.0
        })
        .is_ok());
        for (brake, accelerate) in [(-1e308, 3.0), (-5.0, 1e308), (1.0, 3.0), (f64::NAN, 1.0)] {
            assert!(
                with(ActionConfig::Asymmetric { brake, accelerate }).is_err(),
                "{brake}, {accelerate}"
            );
        }
    }
}
