//! Run-time safety for a neural highway controller, from the ModelPlex monitor of the model.
//!
//! * [`ActionMonitor`] — the controller monitor that ModelPlex synthesises for `NNctrl` in
//!   `models/highway/abz25.kyx`, specialised per discrete action and evaluated in outward-rounded
//!   interval arithmetic: an action is *allowed* only if the monitor is definitely true.
//! * [`QPolicy`] — a network's Q-values over the 25-value observation, argmax with ties to the
//!   lowest speed (brake first), as the paper's `NNctrl` resolves them.
//! * [`Controller`] — the NN alone, the VeriPhy-style monitor (fallback: brake), and the JSC
//!   shield (best-ranked allowed action inside the invariant; the NN outside it).
//! * [`evaluate`] — the paper's Table 1 experiment on the highway simulator.
//! * [`model`] — the bundled dL model and its NN controller entry, the monitors' source.

pub mod evaluate;
pub mod model;
pub mod monitor;
pub mod policy;

pub use evaluate::{
    evaluate, evaluate_from, initial_states, EvalConfig, EvalEnv, EvalReport, InitialStates,
    Sampler,
};
pub use monitor::{ActionMonitor, EulerMargin, MonitorConstants, PhysicalState};
pub use policy::{argmax_brake_first, Controller, Decision, QPolicy};
