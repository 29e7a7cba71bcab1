//! One environment with gymnasium's seeding and the checks on what Python hands in.
//!
//! `reset(seed)` seeds the scene generator exactly as highway-env's `reset(seed=...)` (so the
//! golden traces replay bit for bit); `reset()` without a seed continues the generator's stream
//! as gymnasium's `np_random` does, and a first reset without a seed draws one from the
//! operating system, as gymnasium does. An observation seed (`options={"observation": obs}`)
//! places the scene as the artifact's `set_observation_seed` (`shield::evaluate`'s seeding).

use crate::GlueError;
use highway::{EnvConfig, HighwayEnv, Observation, StepResult};
use std::hash::{BuildHasher, Hasher};

/// An action as Python gave it, classified by the binding.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionValue {
    /// An integer (`int`, `numpy.integer`).
    Int(i128),
    /// A float (including NaN), refused: the action space is discrete.
    Float(f64),
    /// Anything else, by its type name.
    Other(String),
}

/// The action index, or the error Python raises: `TypeError` for a non-integer, `ValueError`
/// (the simulator's own message) for an index outside the action space.
pub fn action_index(a: &ActionValue, n: usize) -> Result<usize, GlueError> {
    match a {
        ActionValue::Int(i) if *i >= 0 && (*i as u128) < n as u128 => Ok(*i as usize),
        ActionValue::Int(i) => Err(GlueError::value(out_of_range(&i.to_string(), n))),
        ActionValue::Float(x) => Err(GlueError::type_error(format!(
            "action must be an integer index of Discrete({n}), got the float {}",
            py_float(*x)
        ))),
        ActionValue::Other(t) => Err(GlueError::type_error(format!(
            "action must be an integer index of Discrete({n}), got {t}"
        ))),
    }
}

/// The simulator's out-of-range message (`highway::EnvError::ActionOutOfRange`) for any integer.
fn out_of_range(action: &str, n: usize) -> String {
    match action.parse::<usize>() {
        Ok(a) => highway::EnvError::ActionOutOfRange { action: a, n }.to_string(),
        Err(_) => highway::EnvError::ActionOutOfRange { action: 0, n }
            .to_string()
            .replacen("action 0 ", &format!("action {action} "), 1),
    }
}

/// Python's `repr` of a float for messages (`nan`, `inf`, `1.5`).
fn py_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:?}")
    }
}

/// A seed from the operating system's randomness (std's hasher keys), for a first reset
/// without a seed.
pub fn entropy_seed() -> u64 {
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(0x5eed);
    h.finish()
}

/// An observation seed from Python: exactly 25 values (the flattened 5x5 observation).
pub fn observation_seed(values: &[f64]) -> Result<[f64; 25], GlueError> {
    values
        .try_into()
        .map_err(|_| highway::EnvError::ObservationSeedLength(values.len()).into())
}

/// One environment and its seeding state.
pub struct Single {
    env: HighwayEnv,
    /// The seed of the last seeded reset, `None` before any.
    last_seed: Option<u64>,
    /// Resets since then (derives the seeds of observation-seeded resets without a seed).
    since_seed: u64,
}

impl Single {
    pub fn new(cfg: EnvConfig) -> Result<Self, GlueError> {
        Ok(Single {
            env: HighwayEnv::new(cfg)?,
            last_seed: None,
            since_seed: 0,
        })
    }

    pub fn env(&self) -> &HighwayEnv {
        &self.env
    }

    pub fn n_actions(&self) -> usize {
        self.env.n_actions()
    }

    /// `reset(seed, options)`. The observation seed needs a seed for the IDM exponents it
    /// draws: the given one, else one derived from the last seed and the resets since.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        observation: Option<&[f64; 25]>,
    ) -> Result<Observation, GlueError> {
        let seed = match (seed, self.last_seed) {
            (Some(s), _) => Some(s),
            (None, None) => Some(entropy_seed()),
            (None, Some(_)) => None,
        };
        match (seed, observation) {
            (Some(s), obs) => {
                let first = match obs {
                    Some(o) => self.env.reset_from_observation(s, o)?,
                    None => self.env.reset(s),
                };
                self.last_seed = Some(s);
                self.since_seed = 0;
                Ok(first)
            }
            (None, Some(o)) => {
                self.since_seed += 1;
                let base = self.last_seed.unwrap_or(0);
                let s = splitmix(base ^ splitmix(self.since_seed));
                Ok(self.env.reset_from_observation(s, o)?)
            }
            (None, None) => {
                self.since_seed += 1;
                Ok(self.env.reset_continue())
            }
        }
    }

    pub fn step(&mut self, action: usize) -> Result<StepResult, GlueError> {
        Ok(self.env.step(action)?)
    }
}

/// SplitMix64's finaliser: a well-mixed seed from a counter.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env() -> Single {
        Single::new(EnvConfig::probe(15)).unwrap()
    }

    #[test]
    fn seeded_resets_are_the_simulators() {
        let mut s = env();
        let mut raw = HighwayEnv::new(EnvConfig::probe(15)).unwrap();
        assert_eq!(s.reset(Some(7), None).unwrap(), raw.reset(7));
        for a in [0, 1, 2, 2, 1] {
            assert_eq!(s.step(a).unwrap(), raw.step(a).unwrap());
        }
        // Without a seed the stream continues: the same as the simulator's own continuation.
        assert_eq!(s.reset(None, None).unwrap(), raw.reset_continue());
        // ... and differs from a fresh seeded scene.
        let again = s.reset(Some(7), None).unwrap();
        assert_eq!(
            again,
            HighwayEnv::new(EnvConfig::probe(15)).unwrap().reset(7)
        );
    }

    #[test]
    fn unseeded_sequences_repeat_after_the_same_seed() {
        let run = || {
            let mut s = env();
            let mut out = vec![s.reset(Some(3), None).unwrap()];
            for _ in 0..3 {
                out.push(s.reset(None, None).unwrap());
            }
            out
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn actions_are_checked_with_the_simulators_message() {
        assert_eq!(action_index(&ActionValue::Int(2), 3).unwrap(), 2);
        let e = action_index(&ActionValue::Int(3), 3).unwrap_err();
        assert_eq!(e.kind, crate::ErrorKind::Value);
        assert_eq!(
            e.message,
            "action 3 out of range: this action space has 3 actions (0..3)"
        );
        let e = action_index(&ActionValue::Int(-1), 3).unwrap_err();
        assert_eq!(
            e.message,
            "action -1 out of range: this action space has 3 actions (0..3)"
        );
        let e = action_index(&ActionValue::Float(f64::NAN), 3).unwrap_err();
        assert_eq!(e.kind, crate::ErrorKind::Type);
        assert!(e.message.ends_with("got the float nan"), "{}", e.message);
        let e = action_index(&ActionValue::Other("str".into()), 3).unwrap_err();
        assert_eq!(e.kind, crate::ErrorKind::Type);
    }

    #[test]
    fn observation_seeds_are_checked() {
        let e = observation_seed(&[0.0; 24]).unwrap_err();
        assert_eq!(e.message, "expected 25 values, got 24");
        let mut o = [0.0; 25];
        o[0] = 1.0;
        o[1] = f64::NAN;
        let mut s = env();
        let e = s.reset(Some(0), Some(&o)).unwrap_err();
        assert_eq!(
            e.message,
            "observation seed value 1 (row 0, column 1): not a finite number"
        );
    }
}
