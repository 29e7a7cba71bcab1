//! A bit-exact port of highway-env 1.12.1's single-lane highway (`highway-v0`,
//! `highway-fast-v0`), plus worst-case traffic and the physics the ABZ'25 dL model assumes.
//!
//! * [`HighwayEnv`]: `reset(seed) -> obs`, `step(action) -> StepResult`, allocation-free
//!   stepping. In [`Physics::HighwayEnv`] mode it reproduces highway-env number for number:
//!   numpy's SeedSequence + PCG64 scene draws ([`rng`]), explicit Euler with the in-place
//!   acceleration clip, IDM, the separating-axis collision test with pending impacts carried
//!   across steps ([`physics`]), the Kinematics observation and the reward ([`env`]).
//! * [`Physics::Spec`]: speeds clamped exactly to [0, V], braking force drawn per control
//!   cycle from [B_min, B_max], closed-form or Euler integration ([`spec`]).
//! * [`dict`]: highway-env's configuration dict read onto an [`EnvConfig`] (unknown keys refused).
//! * [`invariant`]: the dL invariant (Hback), checked in exact rationals, and two samplers of
//!   initial states inside it; [`batch`]: parallel, thread-count-independent rollouts.
//!
//! **Floating point.** highway-env computes `np.exp(-0.125)` (spawn spacing) and
//! `np.power(x, DELTA)` (IDM). numpy evaluates both with the C library unless it dispatches to
//! its AVX-512 SVML kernels, which differ from glibc in the last bit for about 5% of
//! arguments. This port uses the platform libm (glibc on Linux), so it is bit-exact against
//! highway-env running on CPUs without AVX-512 or with
//! `NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"` (how the golden traces in
//! `tests/data` were made); on AVX-512 hosts results agree to rounding error only.

pub mod batch;
pub mod config;
pub mod dict;
pub mod env;
pub mod invariant;
pub mod physics;
pub mod rng;
pub mod spec;
pub mod trace;

pub use config::{
    ActionConfig, EnvConfig, Integrator, Physics, RewardConfig, SpecConfig, TrafficConfig,
};
pub use env::{EnvError, Frame, HighwayEnv, Info, Observation, StepResult};
