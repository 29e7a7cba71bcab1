//! The `[verify_loop]` section of a training configuration: verification-guided training
//! (crate `repair`). Only the keys live here, so that one configuration file (and one parser
//! with located errors) describes the whole run; the loop itself needs the verifier and is
//! built above this crate.

use serde::{Deserialize, Serialize};

/// How a round's counterexample regions become training signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RepairMethod {
    /// Fine-tune every layer: a hinge loss at the regions' points (and at points sampled in
    /// the input box) pushes each unsafe action's Q-value at least `q_margin` below the best
    /// safe one, while a distillation loss keeps the Q-values at reachable states.
    Margin,
    /// Keep the hidden layers and change only the last layer, by a linear program over the
    /// same points: least total weight change (L1) such that every unsafe action's Q-value
    /// is `q_margin` below the reference safe action's.
    LastLayerLp,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VerifyLoopConfig {
    /// The property: an NCubeV formula file (KeYmaera X syntax is accepted), its `fixed`
    /// definitions and its mapping, as `dlguard verify --spec/--fixed/--mapping` reads them.
    /// Relative paths are relative to the working directory.
    pub formula: String,
    pub fixed: String,
    pub mapping: String,
    pub method: RepairMethod,
    /// Start from this ONNX network instead of training one from scratch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
    /// Verification rounds at most; the loop ends `unsafe` with the last regions after them.
    pub max_rounds: usize,
    /// Required Q-value gap between an unsafe action and the best safe one.
    pub q_margin: f64,
    /// Inputs within this distance (per coordinate, network units) of an unsafe point count as
    /// unsafe for training: the learnt decision boundary keeps away from the true one, so that
    /// the verifier's relaxation (and not only the exact decision) can refute it.
    pub state_margin: f64,
    /// Points sampled in the input box per round where some action is unsafe.
    pub samples: usize,
    /// Points sampled near each region's point.
    pub region_samples: usize,
    /// Gradient steps per round (method `margin`).
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Weight of the distillation loss (mean squared Q-value change at reachable states).
    pub distill_weight: f64,
    /// Episodes of the starting network whose states are kept (the distillation set).
    pub distill_episodes: usize,
    /// Verifier threads (0: all cores) and per-round time limit in seconds.
    pub verify_threads: usize,
    pub verify_timeout_s: f64,
}

/// A key of the section and why its value cannot be used.
pub type BadKey = (&'static str, String);

fn invalid(_section: Option<&str>, key: &'static str, message: &str) -> BadKey {
    (key, message.to_string())
}

impl VerifyLoopConfig {
    pub fn validate(&self) -> Result<(), BadKey> {
        let s = Some("verify_loop");
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if self.max_rounds == 0 {
            return Err(invalid(s, "max_rounds", "must be positive"));
        }
        for (key, v) in [
            ("q_margin", self.q_margin),
            ("learning_rate", self.learning_rate),
            ("verify_timeout_s", self.verify_timeout_s),
        ] {
            if !pos(v) {
                return Err(invalid(s, key, "must be finite and > 0"));
            }
        }
        for (key, v) in [
            ("state_margin", self.state_margin),
            ("distill_weight", self.distill_weight),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(s, key, "must be finite and >= 0"));
            }
        }
        if self.batch_size == 0 {
            return Err(invalid(s, "batch_size", "must be positive"));
        }
        if self.epochs == 0 {
            return Err(invalid(s, "epochs", "must be positive"));
        }
        for (key, v) in [("formula", &self.formula), ("mapping", &self.mapping)] {
            if v.is_empty() {
                return Err(invalid(s, key, "must name a file"));
            }
        }
        Ok(())
    }
}
