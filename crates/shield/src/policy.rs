//! Policies over the 25-value observation and the three ways to run them.

use crate::monitor::{ActionMonitor, PhysicalState};
use nn::Network;

/// A Q-network over the flattened 5x5 Kinematics observation with 3 outputs
/// (brake, idle, accelerate).
pub struct QPolicy {
    net: Network,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the network must map 25 inputs to 3 Q-values, this one maps {inputs} to {outputs}")]
pub struct ShapeError {
    pub inputs: usize,
    pub outputs: usize,
}

impl QPolicy {
    pub fn new(net: Network) -> Result<Self, ShapeError> {
        if net.input_dim() != 25 || net.output_dim() != 3 {
            return Err(ShapeError {
                inputs: net.input_dim(),
                outputs: net.output_dim(),
            });
        }
        Ok(QPolicy { net })
    }

    /// Q-values in f64 (the observation is widened exactly from f32). The decision is a ranking
    /// heuristic; safety comes from the monitor, so f64 rounding here is harmless. Uses
    /// per-thread scratch buffers: this runs once per simulated step.
    pub fn q_values(&self, obs: &[f32; 25]) -> [f64; 3] {
        thread_local! {
            static SCRATCH: std::cell::RefCell<(Vec<f64>, Vec<f64>)> =
                const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
        }
        SCRATCH.with(|cell| {
            let (cur, next) = &mut *cell.borrow_mut();
            cur.clear();
            cur.extend(obs.iter().map(|&v| v as f64));
            for layer in &self.net.layers {
                next.clear();
                next.resize(layer.outputs, 0.0);
                for (o, out) in next.iter_mut().enumerate() {
                    let row = &layer.w[o * layer.inputs..(o + 1) * layer.inputs];
                    let mut acc = layer.b[o];
                    for (w, x) in row.iter().zip(cur.iter()) {
                        acc += w * x;
                    }
                    *out = if layer.relu && acc < 0.0 { 0.0 } else { acc };
                }
                std::mem::swap(cur, next);
            }
            [cur[0], cur[1], cur[2]]
        })
    }
}

/// The action with the largest Q-value; ties go to the lowest index, i.e. the lowest speed
/// (brake before idle before accelerate), as `NNctrl` resolves them.
pub fn argmax_brake_first(q: &[f64; 3]) -> usize {
    let mut best = 0;
    for a in 1..3 {
        if q[a] > q[best] {
            best = a;
        }
    }
    best
}

/// How the network's decision reaches the car.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Controller {
    /// The network alone.
    Nn,
    /// VeriPhy-style: if the controller monitor rejects the network's action, take the verified
    /// fallback (brake).
    Monitor,
    /// Justified speculative control: inside the invariant, the best-ranked action the monitor
    /// allows (brake is always among them there); outside, the network's own action.
    Shield,
}

/// The chosen action and whether the monitor or shield changed the network's choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decision {
    pub action: usize,
    pub intervened: bool,
}

pub const BRAKE: usize = 0;

impl Controller {
    pub fn decide(self, q: &[f64; 3], obs: &[f32; 25], monitor: &ActionMonitor) -> Decision {
        let nn = argmax_brake_first(q);
        let keep = Decision {
            action: nn,
            intervened: false,
        };
        match self {
            Controller::Nn => keep,
            Controller::Monitor => {
                let ok =
                    PhysicalState::from_observation(obs).is_some_and(|s| monitor.allows(nn, &s));
                if ok {
                    keep
                } else {
                    Decision {
                        action: BRAKE,
                        intervened: nn != BRAKE,
                    }
                }
            }
            Controller::Shield => {
                let Some(s) = PhysicalState::from_observation(obs) else {
                    return keep;
                };
                if !monitor.inside_invariant(&s) {
                    return keep;
                }
                let mut order = [0usize, 1, 2];
                // Rank by Q-value, ties to the lower speed (stable sort keeps index order).
                order
                    .sort_by(|&a, &b| q[b].partial_cmp(&q[a]).unwrap_or(std::cmp::Ordering::Equal));
                let action = order
                    .into_iter()
                    .find(|&a| a == BRAKE || monitor.allows(a, &s))
                    .unwrap_or(BRAKE);
                Decision {
                    action,
                    intervened: action != nn,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ties_go_to_the_lowest_speed() {
        assert_eq!(argmax_brake_first(&[1.0, 1.0, 1.0]), 0);
        assert_eq!(argmax_brake_first(&[0.0, 2.0, 2.0]), 1);
        assert_eq!(argmax_brake_first(&[0.0, 1.0, 2.0]), 2);
        assert_eq!(argmax_brake_first(&[3.0, 1.0, 2.0]), 0);
    }
}
