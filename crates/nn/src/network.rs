//! The network type and its `f64` forward pass.

use crate::rational::{rational_to_f64_enclosure, to_rational};
use crate::Rational;

/// Errors building or evaluating networks (shape mismatches, non-finite weights).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NetworkError {
    #[error("{0}")]
    Shape(String),
    #[error("non-finite weight {value} in {context}")]
    NonFinite { value: f64, context: String },
}

/// One dense layer `y = W x + b`, optionally followed by a ReLU.
///
/// The exact weights are authoritative; `w`/`b` are their nearest `f64` values. When the
/// conversion was not exact (weights produced by folding e.g. a division by 3), `w_enclosure`
/// holds per-weight `[lo, hi]` bounds so interval passes stay sound.
#[derive(Clone, Debug)]
pub struct Layer {
    pub inputs: usize,
    pub outputs: usize,
    /// Row-major `outputs x inputs`.
    pub w: Vec<f64>,
    pub b: Vec<f64>,
    pub w_exact: Vec<Rational>,
    pub b_exact: Vec<Rational>,
    pub relu: bool,
    /// `Some((w_lo, w_hi, b_lo, b_hi))` when some `f64` weight differs from its exact value.
    pub enclosure: Option<Enclosure>,
    /// Integer form of the exact weights for the exact pass, built on first use.
    integer: std::sync::OnceLock<crate::rational::IntegerLayer>,
    /// Dyadic form of the exact weights (`None` inside when one is not dyadic), built on first use.
    dyadic: std::sync::OnceLock<Option<crate::dyadic::DyadicLayer>>,
}

/// Outward `f64` bounds on inexactly represented weights.
#[derive(Clone, Debug)]
pub struct Enclosure {
    pub w_lo: Vec<f64>,
    pub w_hi: Vec<f64>,
    pub b_lo: Vec<f64>,
    pub b_hi: Vec<f64>,
}

impl Layer {
    /// A layer from `f64` weights (each converted exactly to a rational).
    pub fn from_f64(
        inputs: usize,
        outputs: usize,
        w: Vec<f64>,
        b: Vec<f64>,
        relu: bool,
    ) -> Result<Layer, NetworkError> {
        if w.len() != inputs * outputs || b.len() != outputs {
            return Err(NetworkError::Shape(format!(
                "layer {outputs}x{inputs}: got {} weights and {} biases",
                w.len(),
                b.len()
            )));
        }
        let conv = |v: &[f64], what: &str| -> Result<Vec<Rational>, NetworkError> {
            v.iter()
                .map(|&x| {
                    to_rational(x).ok_or_else(|| NetworkError::NonFinite {
                        value: x,
                        context: what.to_string(),
                    })
                })
                .collect()
        };
        let w_exact = conv(&w, "weights")?;
        let b_exact = conv(&b, "biases")?;
        Ok(Layer {
            inputs,
            outputs,
            w,
            b,
            w_exact,
            b_exact,
            relu,
            enclosure: None,
            integer: Default::default(),
            dyadic: Default::default(),
        })
    }

    /// A layer from exact weights; `f64` copies are rounded to nearest, with enclosures when
    /// rounding happened.
    pub fn from_exact(
        inputs: usize,
        outputs: usize,
        w_exact: Vec<Rational>,
        b_exact: Vec<Rational>,
        relu: bool,
    ) -> Result<Layer, NetworkError> {
        if w_exact.len() != inputs * outputs || b_exact.len() != outputs {
            return Err(NetworkError::Shape(format!(
                "layer {outputs}x{inputs}: got {} weights and {} biases",
                w_exact.len(),
                b_exact.len()
            )));
        }
        let mut exact = true;
        type Approx = (Vec<f64>, Vec<f64>, Vec<f64>);
        let mut approx = |v: &[Rational]| -> Result<Approx, NetworkError> {
            let mut mid = Vec::with_capacity(v.len());
            let mut lo = Vec::with_capacity(v.len());
            let mut hi = Vec::with_capacity(v.len());
            for r in v {
                let (l, m, h) = rational_to_f64_enclosure(r);
                if !m.is_finite() {
                    return Err(NetworkError::NonFinite {
                        value: m,
                        context: "folded weights".into(),
                    });
                }
                if l != h {
                    exact = false;
                }
                mid.push(m);
                lo.push(l);
                hi.push(h);
            }
            Ok((mid, lo, hi))
        };
        let (w, w_lo, w_hi) = approx(&w_exact)?;
        let (b, b_lo, b_hi) = approx(&b_exact)?;
        let enclosure = (!exact).then_some(Enclosure {
            w_lo,
            w_hi,
            b_lo,
            b_hi,
        });
        Ok(Layer {
            inputs,
            outputs,
            w,
            b,
            w_exact,
            b_exact,
            relu,
            enclosure,
            integer: Default::default(),
            dyadic: Default::default(),
        })
    }

    pub(crate) fn integer_form(&self) -> &crate::rational::IntegerLayer {
        self.integer
            .get_or_init(|| crate::rational::IntegerLayer::new(&self.w_exact, &self.b_exact))
    }

    /// Dyadic form of the exact weights for the fast exact passes (`None` when some weight is
    /// not a dyadic rational).
    pub fn dyadic_form(&self) -> Option<&crate::dyadic::DyadicLayer> {
        self.dyadic
            .get_or_init(|| crate::dyadic::DyadicLayer::new(&self.w_exact, &self.b_exact))
            .as_ref()
    }

    /// Row `i` of the `f64` weight matrix.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.w[i * self.inputs..(i + 1) * self.inputs]
    }

    /// `f64` pre-activation `W x + b` (no ReLU).
    pub fn affine_f64(&self, x: &[f64]) -> Vec<f64> {
        (0..self.outputs)
            .map(|i| {
                self.row(i)
                    .iter()
                    .zip(x)
                    .fold(self.b[i], |acc, (w, xv)| acc + w * xv)
            })
            .collect()
    }
}

/// A feed-forward network: layers applied in order, flat input and output vectors (row-major
/// flattening of the ONNX tensors, batch dimension dropped).
#[derive(Clone, Debug)]
pub struct Network {
    pub layers: Vec<Layer>,
    /// Shape of the original input tensor (without a leading batch dimension of 1), for
    /// export and reporting; its product is the input dimension.
    pub input_shape: Vec<usize>,
    /// True when a trailing ArgMax (and its reshapes) was removed on import: the outputs are
    /// then the scores whose argmax the original graph returned.
    pub argmax_stripped: bool,
}

impl Network {
    /// Builds a network, checking that consecutive layer dimensions agree.
    pub fn new(layers: Vec<Layer>) -> Result<Network, NetworkError> {
        if layers.is_empty() {
            return Err(NetworkError::Shape(
                "a network needs at least one layer".into(),
            ));
        }
        for (k, pair) in layers.windows(2).enumerate() {
            if pair[0].outputs != pair[1].inputs {
                return Err(NetworkError::Shape(format!(
                    "layer {k} has {} outputs but layer {} has {} inputs",
                    pair[0].outputs,
                    k + 1,
                    pair[1].inputs
                )));
            }
        }
        let n = layers[0].inputs;
        Ok(Network {
            layers,
            input_shape: vec![n],
            argmax_stripped: false,
        })
    }

    pub fn input_dim(&self) -> usize {
        self.layers[0].inputs
    }

    pub fn output_dim(&self) -> usize {
        self.layers.last().map(|l| l.outputs).unwrap_or(0)
    }

    /// Number of ReLU neurons.
    pub fn relu_count(&self) -> usize {
        self.layers
            .iter()
            .filter(|l| l.relu)
            .map(|l| l.outputs)
            .sum()
    }

    /// Approximate forward pass in `f64` (nearest rounding everywhere).
    pub fn forward_f64(&self, x: &[f64]) -> Vec<f64> {
        assert_eq!(x.len(), self.input_dim(), "input dimension");
        let mut v = x.to_vec();
        for layer in &self.layers {
            v = layer.affine_f64(&v);
            if layer.relu {
                for e in &mut v {
                    if *e < 0.0 {
                        *e = 0.0;
                    }
                }
            }
        }
        v
    }

    /// A copy whose weights are rounded to `f32` (for export to tools that only read floats).
    pub fn is_f32_exact(&self) -> bool {
        self.layers.iter().all(|l| {
            l.enclosure.is_none() && l.w.iter().chain(&l.b).all(|&v| (v as f32) as f64 == v)
        })
    }

    /// Largest absolute weight (used to scale tolerances).
    pub fn max_abs_weight(&self) -> f64 {
        self.layers
            .iter()
            .flat_map(|l| l.w.iter().chain(&l.b))
            .fold(0.0f64, |m, v| m.max(v.abs()))
    }
}
