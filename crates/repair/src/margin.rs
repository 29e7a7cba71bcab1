//! Method `margin`: fine-tune every layer with a hinge loss at the unsafe points and a
//! distillation loss at reachable states.
//!
//! At a point `x` with unsafe actions `U` and safe ones `S`, the hinge is
//! `sum over a in U of max(0, Q_a(x) - max over s in S of Q_s(x) + q_margin)`: zero exactly
//! when every unsafe action is `q_margin` below the best safe one, so that the network's
//! argmax is safe with room for the verifier's relaxations. The distillation term is the mean
//! squared change of the Q-values at states the starting network visits, which keeps its
//! driving (and its reward) where the property does not force a change.

use crate::points::Point;
use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use highway::rng::Pcg64;
use rl::qnet::QNet;

pub struct MarginSettings {
    pub q_margin: f64,
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub distill_weight: f64,
}

/// What one fine-tuning phase did.
#[derive(Clone, Debug, Default)]
pub struct MarginReport {
    /// Points whose hinge is positive after the phase (evaluated on all points).
    pub violated_points: usize,
}

/// A `[rows, width]` tensor of equally long rows.
fn rows<R: AsRef<[f32]>>(xs: &[R], width: usize) -> candle_core::Result<Tensor> {
    let flat: Vec<f32> = xs.iter().flat_map(|x| x.as_ref().iter().copied()).collect();
    Tensor::from_vec(flat, (xs.len(), width), &Device::Cpu)
}

/// `(hinge per point [n], mean hinge)` of `net` at `xs` with unsafe masks `masks`.
fn hinge(net: &QNet, xs: &Tensor, masks: &Tensor, margin: f64) -> candle_core::Result<Tensor> {
    let q = net.forward(xs)?;
    // Unsafe actions get -1e4 before the max: the reference is the best safe action.
    let safe_q = (&q - (masks * 1e4)?)?;
    let reference = safe_q.max_keepdim(1)?;
    let gap = ((q.broadcast_sub(&reference))? + margin)?.relu()?;
    (gap * masks)?.sum(1)
}

/// One phase on `net` (in place). `distill` pairs a state with the starting network's outputs
/// there.
pub fn fine_tune(
    net: &QNet,
    points: &[Point],
    distill: &[(Vec<f32>, Vec<f32>)],
    s: &MarginSettings,
    rng: &mut Pcg64,
) -> Result<MarginReport, candle_core::Error> {
    let mut opt = AdamW::new(
        net.vars(),
        ParamsAdamW {
            lr: s.learning_rate,
            weight_decay: 0.0,
            ..ParamsAdamW::default()
        },
    )?;
    let xs: Vec<Vec<f32>> = points
        .iter()
        .map(|p| p.x.iter().map(|v| *v as f32).collect())
        .collect();
    let (n_in, n_out) = (net.sizes[0], net.sizes[net.sizes.len() - 1]);
    let ms: Vec<Vec<f32>> = points
        .iter()
        .map(|p| {
            p.unsafe_actions
                .iter()
                .map(|u| f32::from(u8::from(*u)))
                .collect()
        })
        .collect();
    let pick = |n: usize, rng: &mut Pcg64| -> Vec<usize> {
        (0..s.batch_size.min(n))
            .map(|_| (rng.next_u64() % n as u64) as usize)
            .collect()
    };
    for _ in 0..s.epochs {
        let mut loss = Tensor::zeros((), candle_core::DType::F32, &Device::Cpu)?;
        if !points.is_empty() {
            let idx = pick(points.len(), rng);
            let x = rows(&idx.iter().map(|&i| &xs[i]).collect::<Vec<_>>(), n_in)?;
            let m = rows(&idx.iter().map(|&i| &ms[i]).collect::<Vec<_>>(), n_out)?;
            let h = hinge(net, &x, &m, s.q_margin)?.mean_all()?;
            loss = (loss + h)?;
        }
        if !distill.is_empty() && s.distill_weight > 0.0 {
            let idx = pick(distill.len(), rng);
            let x = rows(
                &idx.iter().map(|&i| &distill[i].0).collect::<Vec<_>>(),
                n_in,
            )?;
            let t = rows(
                &idx.iter().map(|&i| &distill[i].1).collect::<Vec<_>>(),
                n_out,
            )?;
            let d = (net.forward(&x)? - t)?.sqr()?.mean_all()?;
            loss = (loss + (d * s.distill_weight)?)?;
        }
        opt.backward_step(&loss)?;
    }
    // The phase's result on every point (in chunks: the point set may be large).
    let mut violated = 0;
    for chunk in (0..points.len()).collect::<Vec<_>>().chunks(4096) {
        let x = rows(&chunk.iter().map(|&i| &xs[i]).collect::<Vec<_>>(), n_in)?;
        let m = rows(&chunk.iter().map(|&i| &ms[i]).collect::<Vec<_>>(), n_out)?;
        let h = hinge(net, &x, &m, s.q_margin)?.to_vec1::<f32>()?;
        violated += h.iter().filter(|v| **v > 0.0).count();
    }
    Ok(MarginReport {
        violated_points: violated,
    })
}
