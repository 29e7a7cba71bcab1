//! highway-env's configuration dict (`env.unwrapped.config`, or the `config=` of `gym.make`)
//! read onto an [`EnvConfig`]: the one reader of it, used by the golden-trace tests and by the
//! Python package (`crates/python`).
//!
//! Every key is either applied, accepted because it only changes rendering, accepted only at
//! the value the port implements (e.g. `controlled_vehicles = 1`), or refused with an error
//! naming it: an unknown or unsupported key never passes silently, so a dict that runs here
//! describes the environment it simulates. Not for the command line's flags
//! (`dlguard sim trace` has its own), nor for training configurations (`rl::config`).

use crate::config::{ActionConfig, EnvConfig, OtherVehicles, DEFAULT_TARGET_SPEEDS};
use serde_json::Value;

/// A dict entry that cannot be read, with the key (dotted inside `action` / `observation`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid environment configuration: {key}: {message}")]
pub struct DictError {
    pub key: String,
    pub message: String,
}

fn err(key: &str, message: impl Into<String>) -> DictError {
    DictError {
        key: key.to_string(),
        message: message.into(),
    }
}

/// The top-level keys that are applied to the configuration.
pub const SIMULATED_KEYS: &[&str] = &[
    "lanes_count",
    "vehicles_count",
    "vehicles_density",
    "ego_spacing",
    "duration",
    "simulation_frequency",
    "policy_frequency",
    "action",
    "observation",
    "other_vehicles_type",
    "collision_reward",
    "right_lane_reward",
    "high_speed_reward",
    "reward_speed_range",
    "normalize_reward",
    // dlguard's extensions (the artifact's class attributes and the worst-case traffic):
    "min_speed",
    "braking_min_speed",
    "front_brake",
    "brake_probability",
    "brake_deceleration",
    // The golden-trace generator's names for `Vehicle.MIN_SPEED` and `BrakingVehicle.MIN_SPEED`.
    "_vehicle_min_speed",
    "_braking_min_speed",
];

/// highway-env keys that change only what is drawn or how a person drives: accepted, ignored.
pub const RENDERING_KEYS: &[&str] = &[
    "screen_width",
    "screen_height",
    "centering_position",
    "scaling",
    "show_trajectories",
    "render_agent",
    "offscreen_rendering",
    "manual_control",
    "real_time_rendering",
];

/// highway-env keys accepted only at the value the port implements.
const FIXED_KEYS: &[(&str, &str)] = &[
    ("controlled_vehicles", "1"),
    ("initial_lane_id", "null"),
    ("offroad_terminal", "false"),
    ("lane_change_reward", "0"),
];

fn number(key: &str, v: &Value) -> Result<f64, DictError> {
    match v {
        Value::Number(n) => n
            .as_f64()
            .ok_or_else(|| err(key, format!("expected a number, got {v}"))),
        _ => Err(err(key, format!("expected a number, got {v}"))),
    }
}

fn finite(key: &str, v: &Value) -> Result<f64, DictError> {
    let x = number(key, v)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(err(key, format!("{x} is not a finite number")))
    }
}

fn count(key: &str, v: &Value) -> Result<u64, DictError> {
    // highway-env casts with int(); an integral float such as 4.0 is the same count.
    if let Some(n) = v.as_u64() {
        return Ok(n);
    }
    match v.as_f64() {
        Some(x) if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x <= u32::MAX as f64 => {
            Ok(x as u64)
        }
        _ => Err(err(
            key,
            format!("expected a non-negative integer, got {v}"),
        )),
    }
}

fn boolean(key: &str, v: &Value) -> Result<bool, DictError> {
    v.as_bool()
        .ok_or_else(|| err(key, format!("expected true or false, got {v}")))
}

fn pair(key: &str, v: &Value) -> Result<(f64, f64), DictError> {
    match v.as_array().map(Vec::as_slice) {
        Some([a, b]) => Ok((finite(key, a)?, finite(key, b)?)),
        _ => Err(err(key, format!("expected two numbers [lo, hi], got {v}"))),
    }
}

fn object<'a>(key: &str, v: &'a Value) -> Result<&'a serde_json::Map<String, Value>, DictError> {
    v.as_object()
        .ok_or_else(|| err(key, format!("expected a dict, got {v}")))
}

/// The dict's keys, applied in order onto `base` (a preset), then validated
/// ([`EnvConfig::validate`], whose errors name the simulator's key).
pub fn apply(base: &EnvConfig, dict: &Value) -> Result<EnvConfig, DictError> {
    let mut cfg = base.clone();
    let map = object("config", dict)?;
    for (key, v) in map {
        let k = key.as_str();
        match k {
            "lanes_count" => {
                let n = count(k, v)?;
                if n != 1 {
                    return Err(err(
                        k,
                        format!("only the single-lane road is ported, got {n}"),
                    ));
                }
                cfg.lanes_count = 1;
            }
            "vehicles_count" => {
                cfg.vehicles_count =
                    usize::try_from(count(k, v)?).map_err(|_| err(k, "too many cars"))?;
            }
            "vehicles_density" => cfg.vehicles_density = finite(k, v)?,
            "ego_spacing" => cfg.ego_spacing = finite(k, v)?,
            "duration" => cfg.duration = finite(k, v)?,
            "simulation_frequency" | "policy_frequency" => {
                let f =
                    u32::try_from(count(k, v)?).map_err(|_| err(k, format!("{v} is too large")))?;
                if k == "simulation_frequency" {
                    cfg.simulation_frequency = f;
                } else {
                    cfg.policy_frequency = f;
                }
            }
            "action" => cfg.action = action(v)?,
            "observation" => observation(v)?,
            "other_vehicles_type" => cfg.traffic.others = others(v)?,
            "collision_reward" => cfg.reward.collision_reward = finite(k, v)?,
            "right_lane_reward" => cfg.reward.right_lane_reward = finite(k, v)?,
            "high_speed_reward" => cfg.reward.high_speed_reward = finite(k, v)?,
            "reward_speed_range" => cfg.reward.reward_speed_range = pair(k, v)?,
            "normalize_reward" => cfg.reward.normalize_reward = boolean(k, v)?,
            "min_speed" | "_vehicle_min_speed" => cfg.min_speed = finite(k, v)?,
            "braking_min_speed" | "_braking_min_speed" => {
                cfg.traffic.braking_min_speed = finite(k, v)?
            }
            "front_brake" => cfg.traffic.front_brake = boolean(k, v)?,
            "brake_probability" => cfg.traffic.brake_probability = finite(k, v)?,
            "brake_deceleration" => cfg.traffic.brake_deceleration = finite(k, v)?,
            _ if RENDERING_KEYS.contains(&k) => {}
            _ => {
                if let Some((_, want)) = FIXED_KEYS.iter().find(|(n, _)| *n == k) {
                    let ok = match *want {
                        "null" => v.is_null(),
                        "false" => v == &Value::Bool(false),
                        w => v.as_f64() == w.parse::<f64>().ok(),
                    };
                    if !ok {
                        return Err(err(
                            k,
                            format!("unsupported value {v}: the port simulates only {want}"),
                        ));
                    }
                } else {
                    return Err(err(
                        k,
                        format!(
                            "unknown or unsupported key (supported: {}; ignored: {}; fixed: {})",
                            SIMULATED_KEYS.join(", "),
                            RENDERING_KEYS.join(", "),
                            FIXED_KEYS
                                .iter()
                                .map(|(n, w)| format!("{n} = {w}"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
            }
        }
    }
    cfg.validate().map_err(|c| err(c.key, c.message))?;
    Ok(cfg)
}

/// `other_vehicles_type`: highway-env's IDM class, or the artifact's `BrakingVehicle` (by its
/// class name in whatever module the script defined it).
fn others(v: &Value) -> Result<OtherVehicles, DictError> {
    let key = "other_vehicles_type";
    let s = v
        .as_str()
        .ok_or_else(|| err(key, format!("expected a class path, got {v}")))?;
    match s {
        "highway_env.vehicle.behavior.IDMVehicle" | "IDMVehicle" => Ok(OtherVehicles::Idm),
        _ if s == "BrakingVehicle" || s.ends_with(".BrakingVehicle") => {
            Ok(OtherVehicles::Braking)
        }
        _ => Err(err(
            key,
            format!(
                "{s:?} is not ported (highway_env.vehicle.behavior.IDMVehicle or the artifact's BrakingVehicle)"
            ),
        )),
    }
}

/// The `action` dict: `DiscreteAction` (longitudinal only), the artifact's
/// `AsymmetricDiscreteAction`, or `DiscreteMetaAction`.
fn action(v: &Value) -> Result<ActionConfig, DictError> {
    let map = object("action", v)?;
    let ty = map.get("type").and_then(Value::as_str).ok_or_else(|| {
        err(
            "action.type",
            "missing (DiscreteAction, AsymmetricDiscreteAction or DiscreteMetaAction)",
        )
    })?;
    let flag = |name: &str, default: bool| -> Result<bool, DictError> {
        map.get(name)
            .map(|x| boolean(&format!("action.{name}"), x))
            .unwrap_or(Ok(default))
    };
    if !flag("longitudinal", true)? {
        return Err(err(
            "action.longitudinal",
            "only longitudinal control is ported",
        ));
    }
    let discrete_keys: &[&str] = &[
        "type",
        "longitudinal",
        "lateral",
        "acceleration_range",
        "steering_range",
        "actions_per_axis",
        "clip",
        "dynamical",
    ];
    match ty {
        "DiscreteAction" | "AsymmetricDiscreteAction" => {
            unknown_keys("action", map, discrete_keys)?;
            // highway-env's DiscreteAction steers too unless told not to.
            if flag("lateral", true)? {
                return Err(err(
                    "action.lateral",
                    "only the longitudinal DiscreteAction is ported: set \"lateral\": false",
                ));
            }
            if flag("dynamical", false)? {
                return Err(err("action.dynamical", "the bicycle model is not ported"));
            }
            if !flag("clip", true)? {
                return Err(err("action.clip", "only clipped actions are ported"));
            }
            if let Some(n) = map.get("actions_per_axis") {
                if count("action.actions_per_axis", n)? != 3 {
                    return Err(err(
                        "action.actions_per_axis",
                        format!("only 3 actions are ported, got {n}"),
                    ));
                }
            }
            let (lo, hi) = match map.get("acceleration_range") {
                Some(r) => pair("action.acceleration_range", r)?,
                None => (-5.0, 5.0),
            };
            Ok(if ty == "DiscreteAction" {
                ActionConfig::Discrete {
                    acceleration_range: (lo, hi),
                }
            } else {
                // Its range is checked by `EnvConfig::validate` (key `action`).
                ActionConfig::Asymmetric {
                    brake: lo,
                    accelerate: hi,
                }
            })
        }
        "DiscreteMetaAction" => {
            unknown_keys(
                "action",
                map,
                &["type", "longitudinal", "lateral", "target_speeds"],
            )?;
            let target_speeds = match map.get("target_speeds") {
                Some(t) => t
                    .as_array()
                    .ok_or_else(|| {
                        err("action.target_speeds", format!("expected a list, got {t}"))
                    })?
                    .iter()
                    .map(|x| finite("action.target_speeds", x))
                    .collect::<Result<Vec<f64>, _>>()?,
                None => DEFAULT_TARGET_SPEEDS.to_vec(),
            };
            Ok(ActionConfig::Meta {
                target_speeds,
                lateral: flag("lateral", true)?,
            })
        }
        other => Err(err(
            "action.type",
            format!("{other:?} is not ported (DiscreteAction, AsymmetricDiscreteAction or DiscreteMetaAction)"),
        )),
    }
}

fn unknown_keys(
    section: &str,
    map: &serde_json::Map<String, Value>,
    known: &[&str],
) -> Result<(), DictError> {
    match map.keys().find(|k| !known.contains(&k.as_str())) {
        Some(k) => Err(err(
            &format!("{section}.{k}"),
            format!(
                "unknown or unsupported key (supported: {})",
                known.join(", ")
            ),
        )),
        None => Ok(()),
    }
}

/// The `observation` dict: only highway-env's default Kinematics observation (5 cars, presence
/// x y vx vy, normalised, clipped, sorted, relative) is ported; each key may be given at its
/// default.
fn observation(v: &Value) -> Result<(), DictError> {
    let map = object("observation", v)?;
    let defaults: [(&str, Value); 9] = [
        ("type", Value::from("Kinematics")),
        ("vehicles_count", Value::from(5)),
        (
            "features",
            Value::from(vec!["presence", "x", "y", "vx", "vy"]),
        ),
        ("absolute", Value::Bool(false)),
        ("normalize", Value::Bool(true)),
        ("clip", Value::Bool(true)),
        ("see_behind", Value::Bool(false)),
        ("observe_intentions", Value::Bool(false)),
        ("order", Value::from("sorted")),
    ];
    for (k, given) in map {
        let key = format!("observation.{k}");
        match defaults.iter().find(|(n, _)| n == k) {
            Some((_, want)) => {
                let same = given == want || (given.is_number() && given.as_f64() == want.as_f64());
                if !same {
                    return Err(err(
                        &key,
                        format!("only the default Kinematics observation is ported ({k} = {want}), got {given}"),
                    ));
                }
            }
            None if k == "features_range" && given.is_null() => {}
            None => return Err(err(
                &key,
                "unknown or unsupported key (only the default Kinematics observation is ported)",
            )),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn base() -> EnvConfig {
        EnvConfig::highway_v0()
    }

    #[test]
    fn keys_apply_and_unknown_ones_are_named() {
        let c = apply(
            &base(),
            &json!({"vehicles_count": 4, "simulation_frequency": 5, "duration": 10,
                    "action": {"type": "DiscreteAction", "lateral": false, "acceleration_range": [-3, 2]},
                    "screen_width": 600, "controlled_vehicles": 1}),
        )
        .unwrap();
        assert_eq!(c.vehicles_count, 4);
        assert_eq!(c.simulation_frequency, 5);
        assert_eq!(c.duration, 10.0);
        assert_eq!(
            c.action,
            ActionConfig::Discrete {
                acceleration_range: (-3.0, 2.0)
            }
        );
        let e = apply(&base(), &json!({"vehicle_count": 4})).unwrap_err();
        assert_eq!(e.key, "vehicle_count");
        assert!(e.to_string().starts_with(
            "invalid environment configuration: vehicle_count: unknown or unsupported key"
        ));
        let e = apply(&base(), &json!({"controlled_vehicles": 2})).unwrap_err();
        assert_eq!(e.key, "controlled_vehicles");
        let e = apply(&base(), &json!({"lanes_count": 4})).unwrap_err();
        assert_eq!(e.key, "lanes_count");
        let e = apply(&base(), &json!({"action": {"type": "DiscreteAction"}})).unwrap_err();
        assert_eq!(e.key, "action.lateral");
        let e = apply(&base(), &json!({"action": {"type": "ContinuousAction"}})).unwrap_err();
        assert_eq!(e.key, "action.type");
        let e = apply(
            &base(),
            &json!({"observation": {"type": "GrayscaleObservation"}}),
        )
        .unwrap_err();
        assert_eq!(e.key, "observation.type");
        assert!(apply(
            &base(),
            &json!({"observation": {"type": "Kinematics", "vehicles_count": 5}})
        )
        .is_ok());
    }

    #[test]
    fn values_are_checked_by_the_simulator_rules() {
        // The simulator's own validation names its key, with the CLI's text.
        let e = apply(&base(), &json!({"vehicles_density": 0})).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid environment configuration: vehicles_density: must be finite and > 0"
        );
        let e = apply(&base(), &json!({"vehicles_count": -1})).unwrap_err();
        assert_eq!(e.key, "vehicles_count");
        let e = apply(&base(), &json!({"vehicles_count": 2.5})).unwrap_err();
        assert_eq!(e.key, "vehicles_count");
        let e = apply(&base(), &json!({"normalize_reward": 1})).unwrap_err();
        assert_eq!(e.key, "normalize_reward");
        let e = apply(&base(), &json!({"brake_probability": 2})).unwrap_err();
        assert_eq!(e.key, "brake_probability");
        let e = apply(&base(), &json!([1, 2])).unwrap_err();
        assert_eq!(e.key, "config");
    }

    #[test]
    fn braking_traffic_and_meta_actions() {
        let c = apply(
            &base(),
            &json!({"other_vehicles_type": "__main__.BrakingVehicle", "_braking_min_speed": 1,
                    "action": {"type": "DiscreteMetaAction", "lateral": false}}),
        )
        .unwrap();
        assert_eq!(c.traffic.others, OtherVehicles::Braking);
        assert_eq!(c.traffic.braking_min_speed, 1.0);
        assert_eq!(c.action.n_actions(), 3);
        let e = apply(
            &base(),
            &json!({"other_vehicles_type": "highway_env.vehicle.behavior.LinearVehicle"}),
        )
        .unwrap_err();
        assert_eq!(e.key, "other_vehicles_type");
    }
}
