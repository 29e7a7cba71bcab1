//! The Q-network: an MLP 25 -> hidden... -> 3 with ReLU between layers, held as candle `Var`s
//! (f32, CPU) so that candle's autodiff computes the gradients.

use candle_core::{DType, Device, Tensor, Var};
use highway::rng::Pcg64;

/// One dense layer in PyTorch's layout: `w` is `[outputs, inputs]`, `b` is `[outputs]`.
pub struct Dense {
    pub w: Var,
    pub b: Var,
}

pub struct QNet {
    pub layers: Vec<Dense>,
    pub sizes: Vec<usize>,
}

pub const N_INPUTS: usize = 25;
pub const N_ACTIONS: usize = 3;

impl QNet {
    /// PyTorch's default `nn.Linear` initialisation (what SB3's `QNetwork` gets): weights and
    /// biases uniform in `[-1/sqrt(fan_in), 1/sqrt(fan_in)]`, drawn from `rng` in layer order,
    /// weights row by row, then biases.
    pub fn new(hidden: &[usize], rng: &mut Pcg64) -> candle_core::Result<QNet> {
        let mut sizes = vec![N_INPUTS];
        sizes.extend_from_slice(hidden);
        sizes.push(N_ACTIONS);
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        for pair in sizes.windows(2) {
            let (fan_in, fan_out) = (pair[0], pair[1]);
            let bound = 1.0 / (fan_in as f64).sqrt();
            let w: Vec<f32> = (0..fan_in * fan_out)
                .map(|_| rng.uniform(-bound, bound) as f32)
                .collect();
            let b: Vec<f32> = (0..fan_out)
                .map(|_| rng.uniform(-bound, bound) as f32)
                .collect();
            layers.push(Dense {
                w: Var::from_vec(w, (fan_out, fan_in), &Device::Cpu)?,
                b: Var::from_vec(b, fan_out, &Device::Cpu)?,
            });
        }
        Ok(QNet { layers, sizes })
    }

    /// A Q-network holding `net`'s weights (rounded to f32, exact for networks this crate
    /// exported), for fine-tuning a trained network: an MLP with ReLU on every layer but the
    /// last (any input and output sizes; the highway networks have 25 and 3).
    pub fn from_network(net: &nn::Network) -> Result<QNet, crate::TrainError> {
        let bad = |m: String| crate::TrainError::Network(m);
        let last = net.layers.len() - 1;
        let mut sizes = vec![net.input_dim()];
        let mut layers = Vec::with_capacity(net.layers.len());
        for (k, l) in net.layers.iter().enumerate() {
            if l.relu != (k < last) {
                return Err(bad(format!(
                    "layer {k}: expected ReLU on every layer but the last"
                )));
            }
            sizes.push(l.outputs);
            let w: Vec<f32> = l.w.iter().map(|v| *v as f32).collect();
            let b: Vec<f32> = l.b.iter().map(|v| *v as f32).collect();
            layers.push(Dense {
                w: Var::from_vec(w, (l.outputs, l.inputs), &Device::Cpu)?,
                b: Var::from_vec(b, l.outputs, &Device::Cpu)?,
            });
        }
        Ok(QNet { layers, sizes })
    }

    /// A network with the same weights (for the target network).
    pub fn duplicate(&self) -> candle_core::Result<QNet> {
        let layers = self
            .layers
            .iter()
            .map(|l| {
                Ok(Dense {
                    w: Var::from_tensor(&l.w.as_tensor().copy()?)?,
                    b: Var::from_tensor(&l.b.as_tensor().copy()?)?,
                })
            })
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(QNet {
            layers,
            sizes: self.sizes.clone(),
        })
    }

    /// Overwrites this network's weights with `src`'s (the hard target update, tau = 1).
    pub fn copy_from(&self, src: &QNet) -> candle_core::Result<()> {
        for (dst, s) in self.layers.iter().zip(&src.layers) {
            dst.w.set(&s.w.as_tensor().copy()?)?;
            dst.b.set(&s.b.as_tensor().copy()?)?;
        }
        Ok(())
    }

    pub fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|l| [l.w.clone(), l.b.clone()])
            .collect()
    }

    /// Q-values `[batch, 3]` of observations `[batch, 25]`.
    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        let last = self.layers.len() - 1;
        for (k, l) in self.layers.iter().enumerate() {
            h = h
                .matmul(&l.w.as_tensor().t()?)?
                .broadcast_add(l.b.as_tensor())?;
            if k < last {
                h = h.relu()?;
            }
        }
        Ok(h)
    }

    /// Q-values of a batch given as a flat row-major `f32` slice (no gradient tracking needed
    /// by the caller; the result is detached).
    pub fn q_values(&self, obs: &[f32]) -> candle_core::Result<Vec<f32>> {
        let n = obs.len() / self.sizes[0];
        let x = Tensor::from_slice(obs, (n, self.sizes[0]), &Device::Cpu)?;
        self.forward(&x)?.detach().flatten_all()?.to_vec1::<f32>()
    }

    /// The weights as plain vectors: for each layer `(w [out*in, row-major], b)`.
    pub fn weights(&self) -> candle_core::Result<Vec<(Vec<f32>, Vec<f32>)>> {
        self.layers
            .iter()
            .map(|l| {
                Ok((
                    l.w.as_tensor().flatten_all()?.to_vec1::<f32>()?,
                    l.b.as_tensor().to_vec1::<f32>()?,
                ))
            })
            .collect()
    }

    /// Little-endian bytes of every weight and bias (the reproducibility fingerprint).
    pub fn weight_bytes(&self) -> candle_core::Result<Vec<u8>> {
        let mut out = Vec::new();
        for (w, b) in self.weights()? {
            for v in w.iter().chain(&b) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        Ok(out)
    }

    /// The network as an [`nn::Network`] (f32 weights widened exactly to f64), in the paper's
    /// adjusted form: Gemm/ReLU layers, the last one without ReLU, 3 Q-value outputs.
    pub fn to_network(&self) -> Result<nn::Network, crate::TrainError> {
        let weights = self.weights()?;
        let last = weights.len() - 1;
        let layers = weights
            .into_iter()
            .enumerate()
            .map(|(k, (w, b))| {
                let (inputs, outputs) = (self.sizes[k], self.sizes[k + 1]);
                nn::Layer::from_f64(
                    inputs,
                    outputs,
                    w.into_iter().map(f64::from).collect(),
                    b.into_iter().map(f64::from).collect(),
                    k < last,
                )
                .map_err(|e| crate::TrainError::Network(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        nn::Network::new(layers).map_err(|e| crate::TrainError::Network(e.to_string()))
    }
}

/// Gradient L2 norm over all parameters and, when it exceeds `max_norm > 0`, the gradients
/// rescaled by `max_norm / (norm + 1e-6)` (PyTorch's `clip_grad_norm_`, which SB3 applies).
pub fn clip_grad_norm(
    grads: &mut candle_core::backprop::GradStore,
    vars: &[Var],
    max_norm: f64,
) -> candle_core::Result<f64> {
    let mut sq = 0.0f64;
    for v in vars {
        if let Some(g) = grads.get(v.as_tensor()) {
            sq += g
                .sqr()?
                .sum_all()?
                .to_dtype(DType::F64)?
                .to_scalar::<f64>()?;
        }
    }
    let norm = sq.sqrt();
    if max_norm > 0.0 {
        let coef = max_norm / (norm + 1e-6);
        if coef < 1.0 {
            for v in vars {
                if let Some(g) = grads.remove(v.as_tensor()) {
                    grads.insert(v.as_tensor(), (g * coef)?);
                }
            }
        }
    }
    Ok(norm)
}
