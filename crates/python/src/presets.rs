//! The environments the package registers, as simulator configurations, and highway-env config
//! dicts read onto them (by `highway::dict`, the one reader of such dicts).
//!
//! * `dlguard/Highway-v0`: the paper's set-up (highway-v0 on one lane, 4 IDM cars,
//!   `DiscreteAction` [-5, 5], the ABZ reward): `highway::EnvConfig::probe(15)`.
//! * `dlguard/HighwayBraking-v0`: the artifact's braking traffic of Table 1, exactly the
//!   environment `dlguard evaluate --env braking` runs (`shield::evaluate::env_config`).
//! * `dlguard/HighwayTraining-v0`: the improved regime's training environment
//!   (`configs/train/improved.toml`'s `[env]`: every other car starts an emergency brake with
//!   probability 0.15 per control round); its invariant starts are not part of the environment.
//! * `highway-v0`, `highway-fast-v0`: highway-env's presets on one lane.

use crate::GlueError;
use highway::{ActionConfig, EnvConfig, RewardConfig};

/// The preset names [`preset`] knows.
pub const PRESETS: &[&str] = &[
    "dlguard/Highway-v0",
    "dlguard/HighwayBraking-v0",
    "dlguard/HighwayTraining-v0",
    "highway-v0",
    "highway-fast-v0",
];

/// The emergency-brake probability per control round of the training variant.
pub const TRAINING_BRAKE_PROBABILITY: f64 = 0.15;

/// A preset by name.
pub fn preset(name: &str) -> Result<EnvConfig, GlueError> {
    match name {
        "dlguard/Highway-v0" => Ok(EnvConfig::probe(15)),
        "dlguard/HighwayBraking-v0" => {
            let cfg = shield::EvalConfig {
                env: shield::EvalEnv::Braking,
                sampler: shield::Sampler::Artifact,
                controller: shield::Controller::Nn,
                episodes: 1,
                sim_freq: 15,
                seed: 0,
                b_min: 5.0,
            };
            shield::evaluate::env_config(&cfg).map_err(|e| GlueError::value(e.to_string()))
        }
        "dlguard/HighwayTraining-v0" => {
            let mut e = EnvConfig::highway_fast_v0();
            e.vehicles_count = 20;
            e.vehicles_density = 0.5;
            e.duration = 30.0;
            e.simulation_frequency = 15;
            e.policy_frequency = 1;
            e.action = ActionConfig::Asymmetric {
                brake: -5.0,
                accelerate: 5.0,
            };
            e.reward = RewardConfig::abz();
            e.min_speed = 0.0;
            e.traffic.brake_probability = TRAINING_BRAKE_PROBABILITY;
            e.traffic.brake_deceleration = 5.0;
            Ok(e)
        }
        other => EnvConfig::preset(other).ok_or_else(|| {
            GlueError::value(format!(
                "unknown preset {other:?} (expected one of {})",
                PRESETS.join(", ")
            ))
        }),
    }
}

/// `preset` with a highway-env config dict (as JSON) applied, validated.
pub fn config_for(name: &str, dict: Option<&serde_json::Value>) -> Result<EnvConfig, GlueError> {
    let base = preset(name)?;
    match dict {
        None => {
            base.validate()
                .map_err(|e| GlueError::value(e.to_string()))?;
            Ok(base)
        }
        Some(d) => Ok(highway::dict::apply(&base, d)?),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_is_valid() {
        for p in PRESETS {
            preset(p).unwrap().validate().unwrap();
        }
        assert!(preset("highway-v1")
            .unwrap_err()
            .message
            .contains("unknown preset"));
    }

    /// The training preset is the committed improved regime's environment, key for key.
    #[test]
    fn training_preset_is_the_improved_regime() {
        let text = include_str!("../../../configs/train/improved.toml");
        let cfg = rl::TrainConfig::parse("improved.toml", text).unwrap();
        assert_eq!(
            preset("dlguard/HighwayTraining-v0").unwrap(),
            cfg.env.env_config()
        );
        assert_eq!(cfg.env.brake_probability, TRAINING_BRAKE_PROBABILITY);
    }

    #[test]
    fn braking_preset_is_the_artifacts_braking_traffic() {
        let c = preset("dlguard/HighwayBraking-v0").unwrap();
        assert_eq!(c.traffic.others, highway::config::OtherVehicles::Braking);
        assert_eq!(c.traffic.braking_min_speed, 1.0);
        assert_eq!(c.min_speed, 0.0);
    }

    #[test]
    fn dicts_apply_onto_presets() {
        let d = serde_json::json!({"vehicles_count": 7});
        let c = config_for("dlguard/Highway-v0", Some(&d)).unwrap();
        assert_eq!(c.vehicles_count, 7);
        let d = serde_json::json!({"vehicles_cont": 7});
        let e = config_for("dlguard/Highway-v0", Some(&d)).unwrap_err();
        assert!(e.message.contains("vehicles_cont"), "{}", e.message);
    }
}
