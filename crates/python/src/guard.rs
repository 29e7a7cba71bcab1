//! The JSC shield and the VeriPhy-style monitor for an action chosen in Python: the monitor
//! is synthesised by ModelPlex from the model's NN controller entry exactly as `dlguard
//! evaluate` builds it (`shield::ActionMonitor::from_entry`, the same constants and invariant
//! speeds), and each decision is `shield::Controller::decide`.
//!
//! A wrapped policy gives an action, not Q-values; it is ranked first and the other actions
//! after it in index order (brake first), which is how `Controller::decide` ranks a one-hot
//! score vector. So the shield keeps the action where the monitor allows it (or outside the
//! invariant, where JSC hands the car to the policy) and brakes otherwise; the monitor keeps
//! it where allowed and brakes otherwise. Q-values, when given, rank as in the command line.

use crate::GlueError;
use highway::Observation;
use shield::{ActionMonitor, Controller, Decision, MonitorConstants};

/// Where the model comes from.
pub enum Model {
    /// `models/highway/abz25.kyx`, compiled in.
    Bundled,
    /// A `.kyx` file.
    Path(std::path::PathBuf),
}

/// The default invariant speeds of `dlguard evaluate` (`--invariant-speeds`).
pub const INVARIANT_SPEEDS: (f64, f64) = (-0.5, 40.5);

pub struct Guard {
    monitor: ActionMonitor,
    controller: Controller,
}

impl Guard {
    /// `controller` is [`Controller::Shield`] or [`Controller::Monitor`]; `euler_sim_freq`
    /// adds the proved Euler margin for that simulation frequency (`--euler-margin`).
    pub fn new(
        controller: Controller,
        model: &Model,
        bmin: f64,
        invariant_speeds: (f64, f64),
        euler_sim_freq: Option<u32>,
    ) -> Result<Self, GlueError> {
        if controller == Controller::Nn {
            return Err(GlueError::value("a guard is a shield or a monitor"));
        }
        if !(bmin.is_finite() && bmin > 0.0 && bmin <= 5.0) {
            return Err(GlueError::value(format!(
                "bmin must be in (0, 5] (Bmin <= Bmax = 5), got {bmin}"
            )));
        }
        let (lo, hi) = invariant_speeds;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(GlueError::value(format!(
                "invariant_speeds {lo},{hi}: need finite bounds with lo <= hi"
            )));
        }
        let archive = match model {
            Model::Bundled => shield::model::bundled().map_err(|d| GlueError::from(*d))?,
            Model::Path(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| GlueError::value(format!("cannot read {}: {e}", p.display())))?;
                logic::parse_archive(&p.display().to_string(), &text)?
            }
        };
        let entry = shield::model::nn_controller_entry(&archive).map_err(GlueError::value)?;
        let consts = MonitorConstants::paper(bmin);
        let monitor = match euler_sim_freq {
            None => ActionMonitor::from_entry(entry, consts, invariant_speeds),
            Some(f) => ActionMonitor::from_entry_euler(entry, consts, invariant_speeds, f),
        }
        .map_err(|e| GlueError::value(e.to_string()))?;
        Ok(Guard {
            monitor,
            controller,
        })
    }

    /// The decision for the policy's `action` (ranked by `q` when given) at `obs`.
    pub fn decide(&self, action: usize, obs: &Observation, q: Option<[f64; 3]>) -> Decision {
        let q = q.unwrap_or_else(|| {
            let mut s = [0.0; 3];
            s[action.min(2)] = 1.0;
            s
        });
        self.controller.decide(&q, obs, &self.monitor)
    }

    /// Which of the three actions the monitor allows at `obs` (`None` without a car ahead, where
    /// the monitor reads nothing).
    pub fn allowed(&self, obs: &Observation) -> Option<[bool; 3]> {
        let s = self.monitor.observe(obs)?;
        Some([0, 1, 2].map(|a| self.monitor.allows(a, &s)))
    }

    /// Whether `obs` is definitely inside the monitor's invariant.
    pub fn inside_invariant(&self, obs: &Observation) -> bool {
        self.monitor
            .observe(obs)
            .is_some_and(|s| self.monitor.inside_invariant(&s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use highway::{EnvConfig, HighwayEnv};

    /// Over many random steps, an action the shield lets through inside the invariant is one
    /// the monitor allows, and the monitor wrapper passes only allowed actions (or brakes).
    #[test]
    fn guards_pass_only_allowed_actions() {
        let shield = Guard::new(
            Controller::Shield,
            &Model::Bundled,
            5.0,
            INVARIANT_SPEEDS,
            None,
        )
        .unwrap();
        let monitor = Guard::new(
            Controller::Monitor,
            &Model::Bundled,
            5.0,
            INVARIANT_SPEEDS,
            None,
        )
        .unwrap();
        let mut env = HighwayEnv::new(EnvConfig::probe(15)).unwrap();
        let (mut interventions, mut inside) = (0, 0);
        let mut state = 0x1234_5678u64;
        for ep in 0..20 {
            let mut obs = env.reset(ep);
            for _ in 0..30 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let want = (state % 3) as usize;
                let d = shield.decide(want, &obs, None);
                if shield.inside_invariant(&obs) {
                    inside += 1;
                    let ok = shield.allowed(&obs).unwrap();
                    assert!(d.action == 0 || ok[d.action], "{obs:?}");
                }
                let m = monitor.decide(want, &obs, None);
                let allowed = monitor.allowed(&obs);
                assert!(
                    m.action == want && allowed.is_some_and(|a| a[want]) || m.action == 0,
                    "{obs:?}"
                );
                interventions += u64::from(d.intervened);
                assert_eq!(d.intervened, d.action != want);
                let r = env.step(d.action).unwrap();
                obs = r.obs;
                if r.terminated || r.truncated {
                    break;
                }
            }
        }
        assert!(inside > 0 && interventions > 0, "{inside} {interventions}");
    }

    #[test]
    fn bad_settings_are_refused() {
        let e = Guard::new(
            Controller::Shield,
            &Model::Bundled,
            7.0,
            INVARIANT_SPEEDS,
            None,
        )
        .err()
        .unwrap();
        assert_eq!(
            e.message,
            "bmin must be in (0, 5] (Bmin <= Bmax = 5), got 7"
        );
        let e = Guard::new(
            Controller::Shield,
            &Model::Path("/nonexistent.kyx".into()),
            5.0,
            INVARIANT_SPEEDS,
            None,
        )
        .err()
        .unwrap();
        assert!(
            e.message.starts_with("cannot read /nonexistent.kyx"),
            "{}",
            e.message
        );
    }
}
