//! DQN training of highway Q-networks in Rust: the paper's two training regimes (the first
//! 25-256-256-3 network on the default environment, the improved 25-16-16-3 network with
//! initial states inside the dL invariant and braking front cars), shielded training (JSC
//! during learning), periodic evaluation with the best checkpoint, a CSV log, a PNG learning
//! curve, and ONNX export in the paper's adjusted shape (input `[1, 25]`, Gemm/Relu, 3 Q-values).
//!
//! Tensors and gradients come from `candle` (CPU, f32). The hyperparameters are those of the
//! artifact's Stable-Baselines3 `DQN`, each a key of the TOML configuration ([`config`]).
//!
//! Floats: training is ordinary f32 arithmetic; it only produces a candidate network. Nothing
//! safety-relevant is decided here: the evaluation uses `shield`'s exactly decided invariant
//! for the initial states, and verification of the exported network is done by `nnv` on the
//! exact rational meaning of its (f32) weights.

pub mod config;
pub mod log;
pub mod loop_config;
pub mod plot;
pub mod qnet;
pub mod replay;
pub mod schedule;
pub mod td;
pub mod train;

pub use config::TrainConfig;
pub use loop_config::{RepairMethod, VerifyLoopConfig};
pub use train::{train, visited_states, Checkpoint, LogRow, TrainOptions, TrainOutcome};

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error(transparent)]
    Env(#[from] highway::EnvError),
    #[error("evaluation: {0}")]
    Eval(String),
    #[error("network: {0}")]
    Network(String),
    #[error("tensor library: {0}")]
    Tensor(#[from] candle_core::Error),
    #[error("{path}: {message}")]
    Output { path: String, message: String },
}
