//! Policies over the 25-value observation and the three ways to run them.

use crate::monitor::ActionMonitor;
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
                    let acc = layer.b[o] + dot(row, cur);
                    *out = if layer.relu && acc < 0.0 { 0.0 } else { acc };
                }
                std::mem::swap(cur, next);
            }
            [cur[0], cur[1], cur[2]]
        })
    }
}

/// A dot product with eight independent partial sums, which the compiler turns into SIMD code
/// (a single running sum cannot be vectorised without reassociating it).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            lanes[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    lanes.iter().sum::<f64>() + tail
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
    /// The VeriPhy-style decision: the network's action if the monitor allows it, else brake.
    fn monitored(nn: usize, obs: &[f32; 25], monitor: &ActionMonitor) -> Decision {
        if monitor.observe(obs).is_some_and(|s| monitor.allows(nn, &s)) {
            Decision {
                action: nn,
                intervened: false,
            }
        } else {
            Decision {
                action: BRAKE,
                intervened: nn != BRAKE,
            }
        }
    }

    pub fn decide(self, q: &[f64; 3], obs: &[f32; 25], monitor: &ActionMonitor) -> Decision {
        let nn = argmax_brake_first(q);
        let keep = Decision {
            action: nn,
            intervened: false,
        };
        match self {
            Controller::Nn => keep,
            Controller::Monitor => Self::monitored(nn, obs, monitor),
            Controller::Shield => {
                let Some(s) = monitor.observe(obs) else {
                    return keep;
                };
                if !monitor.inside_invariant(&s) {
                    // JSC hands the car to the network outside the invariant. With an Euler
                    // margin the invariant is smaller than the continuous one, and states between
                    // the two are where the counterexamples lie (handing them to the network
                    // crashed 596 of 2,534 replayed counterexamples of the artifact's improved
                    // network, against 62 with the check): there the shield checks the network's
                    // action and brakes otherwise, as the monitor does.
                    if monitor.euler.is_some() {
                        return Self::monitored(nn, obs, monitor);
                    }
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
    fn q_values_match_the_network_forward_pass() {
        // 25-30-3 with varied weights: the SIMD dot product equals the plain forward pass up
        // to reassociation error.
        let w1: Vec<f64> = (0..750)
            .map(|i| ((i * 37 % 101) as f64 - 50.0) / 77.0)
            .collect();
        let b1: Vec<f64> = (0..30).map(|i| (i as f64 - 15.0) / 9.0).collect();
        let w2: Vec<f64> = (0..90)
            .map(|i| ((i * 53 % 89) as f64 - 44.0) / 31.0)
            .collect();
        let l1 = nn::Layer::from_f64(25, 30, w1, b1, true).unwrap();
        let l2 = nn::Layer::from_f64(30, 3, w2, vec![0.1, -0.2, 0.3], false).unwrap();
        let net = Network::new(vec![l1, l2]).unwrap();
        let obs: [f32; 25] = std::array::from_fn(|i| (i as f32 - 12.0) / 13.0);
        let x: Vec<f64> = obs.iter().map(|&v| v as f64).collect();
        let want = net.forward_f64(&x);
        let got = QPolicy::new(net).unwrap().q_values(&obs);
        for k in 0..3 {
            assert!(
                (want[k] - got[k]).abs() <= 1e-9 * (1.0 + want[k].abs()),
                "{want:?} {got:?}"
            );
        }
    }

    #[test]
    fn ties_go_to_the_lowest_speed() {
        assert_eq!(argmax_brake_first(&[1.0, 1.0, 1.0]), 0);
        assert_eq!(argmax_brake_first(&[0.0, 2.0, 2.0]), 1);
        assert_eq!(argmax_brake_first(&[0.0, 1.0, 2.0]), 2);
        assert_eq!(argmax_brake_first(&[3.0, 1.0, 2.0]), 0);
    }
}
