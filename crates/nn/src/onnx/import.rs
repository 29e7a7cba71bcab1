//! ONNX import: symbolic execution of the graph over "affine function of the current layer's
//! input" values. Each ReLU closes the pending affine map into a [`Layer`]; constants are folded
//! into the maps in exact rational arithmetic (so `Sub`/`Div` normalisation stays exact).

use super::proto::{attribute_type, data_type, ModelProto, NodeProto, TensorProto};
use super::OnnxError;
use crate::network::{Layer, Network};
use crate::Rational;
use num_traits::{One, ToPrimitive, Zero};
use prost::Message;
use std::collections::HashMap;

/// Loads an ONNX file.
pub fn load(path: &std::path::Path) -> Result<Network, OnnxError> {
    let bytes = std::fs::read(path).map_err(|source| OnnxError::Io {
        path: path.display().to_string(),
        source,
    })?;
    from_bytes(&bytes)
}

/// A constant tensor with exact values.
#[derive(Clone, Debug)]
struct Const {
    dims: Vec<usize>,
    vals: Vec<Rational>,
}

/// The pending linear part of an affine map from the current layer input (dimension `n_in`).
#[derive(Clone, Debug)]
enum Linear {
    Identity,
    Diag(Vec<Rational>),
    /// Row-major `n_out x n_in`.
    Dense(Vec<Rational>),
}

/// A tensor that is an affine function `L x + b` of the current layer input `x`.
#[derive(Clone, Debug)]
struct Sym {
    shape: Vec<usize>,
    n_in: usize,
    lin: Linear,
    b: Vec<Rational>,
}

impl Sym {
    fn len(&self) -> usize {
        self.b.len()
    }

    fn identity(shape: Vec<usize>) -> Sym {
        let n = shape.iter().product();
        Sym {
            shape,
            n_in: n,
            lin: Linear::Identity,
            b: vec![Rational::zero(); n],
        }
    }

    /// Dense row-major matrix of the linear part.
    fn dense(&self) -> Vec<Rational> {
        let (n, m) = (self.len(), self.n_in);
        match &self.lin {
            Linear::Dense(w) => w.clone(),
            Linear::Identity | Linear::Diag(_) => {
                let mut w = vec![Rational::zero(); n * m];
                for i in 0..n {
                    w[i * m + i] = match &self.lin {
                        Linear::Diag(d) => d[i].clone(),
                        _ => Rational::one(),
                    };
                }
                w
            }
        }
    }

    /// `W · self + c` for a constant `W` (`rows x self.len()`, row-major).
    fn left_multiply(&self, w: &[Rational], rows: usize, c: Vec<Rational>) -> Sym {
        let k = self.len();
        let m = self.n_in;
        let mut b = c;
        for (i, bi) in b.iter_mut().enumerate() {
            for j in 0..k {
                let wij = &w[i * k + j];
                if !wij.is_zero() && !self.b[j].is_zero() {
                    *bi += wij * &self.b[j];
                }
            }
        }
        let lin = match &self.lin {
            Linear::Identity => Linear::Dense(w.to_vec()),
            Linear::Diag(d) => {
                Linear::Dense((0..rows * k).map(|idx| &w[idx] * &d[idx % k]).collect())
            }
            Linear::Dense(l) => {
                let mut out = vec![Rational::zero(); rows * m];
                for i in 0..rows {
                    for j in 0..k {
                        let wij = &w[i * k + j];
                        if wij.is_zero() {
                            continue;
                        }
                        for t in 0..m {
                            let l_jt = &l[j * m + t];
                            if !l_jt.is_zero() {
                                out[i * m + t] += wij * l_jt;
                            }
                        }
                    }
                }
                Linear::Dense(out)
            }
        };
        Sym {
            shape: vec![rows],
            n_in: m,
            lin,
            b,
        }
    }

    /// Elementwise scaling of the outputs by `s` (same length).
    fn scale(&mut self, s: &[Rational]) {
        for (bi, si) in self.b.iter_mut().zip(s) {
            *bi *= si;
        }
        let m = self.n_in;
        self.lin = match std::mem::replace(&mut self.lin, Linear::Identity) {
            Linear::Identity => Linear::Diag(s.to_vec()),
            Linear::Diag(d) => Linear::Diag(d.iter().zip(s).map(|(a, b)| a * b).collect()),
            Linear::Dense(mut w) => {
                for (idx, wv) in w.iter_mut().enumerate() {
                    *wv *= &s[idx / m];
                }
                Linear::Dense(w)
            }
        };
    }

    fn is_identity(&self) -> bool {
        matches!(self.lin, Linear::Identity) && self.b.iter().all(|v| v.is_zero())
    }
}

#[derive(Clone, Debug)]
enum Val {
    Const(Const),
    Sym(Sym),
    /// The argmax of a symbolic value: only allowed to flow (through reshapes) to the output.
    ArgMax(Sym),
}

struct Ctx<'a> {
    node: &'a NodeProto,
    index: usize,
}

impl Ctx<'_> {
    fn err(&self, reason: impl Into<String>) -> OnnxError {
        let name = if self.node.name.is_empty() {
            match self.node.output.first() {
                Some(out) => format!("#{} (output `{out}`)", self.index),
                None => format!("#{}", self.index),
            }
        } else {
            format!("`{}`", self.node.name)
        };
        OnnxError::Node {
            node: name,
            op: self.node.op_type.clone(),
            reason: reason.into(),
        }
    }

    fn attr_i(&self, name: &str) -> Option<i64> {
        self.node
            .attribute
            .iter()
            .find(|a| a.name == name)
            .map(|a| a.i)
    }

    fn attr_f(&self, name: &str) -> Option<f32> {
        self.node
            .attribute
            .iter()
            .find(|a| a.name == name && a.r#type == attribute_type::FLOAT)
            .map(|a| a.f)
    }

    fn attr_ints(&self, name: &str) -> Option<Vec<i64>> {
        self.node
            .attribute
            .iter()
            .find(|a| a.name == name && a.r#type == attribute_type::INTS)
            .map(|a| a.ints.clone())
    }
}

fn rat(x: f64, ctx: &dyn Fn() -> String) -> Result<Rational, OnnxError> {
    Rational::from_float(x)
        .ok_or_else(|| OnnxError::Graph(format!("non-finite value {x} in {}", ctx())))
}

/// Decodes a tensor's data into exact rationals.
fn tensor_values(t: &TensorProto) -> Result<Const, OnnxError> {
    let dims: Vec<usize> = t
        .dims
        .iter()
        .map(|&d| usize::try_from(d))
        .collect::<Result<_, _>>()
        .map_err(|_| OnnxError::Graph(format!("tensor {:?} has a negative dimension", t.name)))?;
    let n: usize = dims.iter().product();
    if t.data_location == 1 {
        return Err(OnnxError::Graph(format!(
            "tensor {:?} uses external data, which is not supported",
            t.name
        )));
    }
    let what = || format!("tensor {:?}", t.name);
    let raw = &t.raw_data;
    let vals: Vec<Rational> = match t.data_type {
        data_type::FLOAT => {
            let v: Vec<f32> = if !raw.is_empty() {
                raw.chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect()
            } else {
                t.float_data.clone()
            };
            v.into_iter()
                .map(|x| rat(x as f64, &what))
                .collect::<Result<_, _>>()?
        }
        data_type::DOUBLE => {
            let v: Vec<f64> = if !raw.is_empty() {
                raw.chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect()
            } else {
                t.double_data.clone()
            };
            v.into_iter()
                .map(|x| rat(x, &what))
                .collect::<Result<_, _>>()?
        }
        data_type::INT64 => {
            let v: Vec<i64> = if !raw.is_empty() {
                raw.chunks_exact(8)
                    .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect()
            } else {
                t.int64_data.clone()
            };
            v.into_iter()
                .map(|x| Rational::from_integer(x.into()))
                .collect()
        }
        data_type::INT32 => {
            let v: Vec<i32> = if !raw.is_empty() {
                raw.chunks_exact(4)
                    .map(|c| i32::from_le_bytes(c.try_into().expect("4 bytes")))
                    .collect()
            } else {
                t.int32_data.clone()
            };
            v.into_iter()
                .map(|x| Rational::from_integer(x.into()))
                .collect()
        }
        other => {
            return Err(OnnxError::Graph(format!(
                "tensor {:?} has unsupported data type {other}",
                t.name
            )))
        }
    };
    if vals.len() != n {
        return Err(OnnxError::Graph(format!(
            "tensor {:?}: dims {:?} need {n} values but {} are stored",
            t.name,
            dims,
            vals.len()
        )));
    }
    Ok(Const { dims, vals })
}

/// Numpy-style broadcast of constant `c` onto shape `target`; `None` if `c` would expand it.
fn broadcast_to(c: &Const, target: &[usize]) -> Option<Vec<Rational>> {
    let n: usize = target.iter().product();
    if c.dims.len() > target.len() {
        // Extra leading dimensions are allowed only if they are all 1.
        let extra = c.dims.len() - target.len();
        if c.dims[..extra].iter().any(|&d| d != 1) {
            return None;
        }
        return broadcast_to(
            &Const {
                dims: c.dims[extra..].to_vec(),
                vals: c.vals.clone(),
            },
            target,
        );
    }
    let offset = target.len() - c.dims.len();
    for (k, &d) in c.dims.iter().enumerate() {
        if d != 1 && d != target[offset + k] {
            return None;
        }
    }
    let mut out = Vec::with_capacity(n);
    let mut idx = vec![0usize; target.len()];
    for _ in 0..n {
        let mut flat = 0;
        for (k, &d) in c.dims.iter().enumerate() {
            let i = if d == 1 { 0 } else { idx[offset + k] };
            flat = flat * d + i;
        }
        out.push(c.vals[flat].clone());
        for k in (0..target.len()).rev() {
            idx[k] += 1;
            if idx[k] < target[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    Some(out)
}

/// Decodes an ONNX model from bytes.
pub fn from_bytes(bytes: &[u8]) -> Result<Network, OnnxError> {
    let model = ModelProto::decode(bytes).map_err(|e| OnnxError::Decode(e.to_string()))?;
    let graph = model
        .graph
        .ok_or_else(|| OnnxError::Graph("model has no graph".into()))?;
    let mut vals: HashMap<String, Val> = HashMap::new();
    for t in &graph.initializer {
        vals.insert(t.name.clone(), Val::Const(tensor_values(t)?));
    }
    let real_inputs: Vec<_> = graph
        .input
        .iter()
        .filter(|i| !vals.contains_key(&i.name))
        .collect();
    if real_inputs.len() != 1 {
        return Err(OnnxError::Graph(format!(
            "expected exactly one non-constant graph input, found {}: {:?}",
            real_inputs.len(),
            real_inputs.iter().map(|i| &i.name).collect::<Vec<_>>()
        )));
    }
    let input = real_inputs[0];
    // Symbolic dimensions (batch) are taken as 1.
    let input_shape: Vec<usize> = input
        .r#type
        .as_ref()
        .and_then(|t| t.tensor_type.as_ref())
        .and_then(|t| t.shape.as_ref())
        .map(|s| {
            s.dim
                .iter()
                .map(|d| match d.dim_value {
                    Some(v) if v > 0 => v as usize,
                    _ => 1,
                })
                .collect()
        })
        .ok_or_else(|| OnnxError::Graph(format!("input {:?} has no tensor shape", input.name)))?;
    vals.insert(
        input.name.clone(),
        Val::Sym(Sym::identity(input_shape.clone())),
    );

    let mut layers: Vec<Layer> = Vec::new();
    for (index, node) in graph.node.iter().enumerate() {
        let ctx = Ctx { node, index };
        let get = |k: usize| -> Result<&Val, OnnxError> {
            let name = node
                .input
                .get(k)
                .ok_or_else(|| ctx.err(format!("missing input {k}")))?;
            vals.get(name)
                .ok_or_else(|| ctx.err(format!("input {name:?} is not defined before use")))
        };
        let out = apply(&ctx, &get, &mut layers)?;
        let name = node
            .output
            .first()
            .ok_or_else(|| ctx.err("node has no output"))?;
        vals.insert(name.clone(), out);
    }
    if graph.output.len() != 1 {
        return Err(OnnxError::Graph(format!(
            "expected one graph output, found {}",
            graph.output.len()
        )));
    }
    let out_name = &graph.output[0].name;
    let (sym, argmax) = match vals.remove(out_name) {
        Some(Val::Sym(s)) => (s, false),
        Some(Val::ArgMax(s)) => (s, true),
        Some(Val::Const(_)) => {
            return Err(OnnxError::Graph(format!(
                "output {out_name:?} does not depend on the input"
            )))
        }
        None => {
            return Err(OnnxError::Graph(format!(
                "output {out_name:?} is never computed"
            )))
        }
    };
    if !sym.is_identity() || layers.is_empty() {
        push_layer(&mut layers, sym, false).map_err(OnnxError::Graph)?;
    }
    let mut net = Network::new(layers).map_err(|e| OnnxError::Graph(e.to_string()))?;
    // Drop a leading batch dimension of 1 from the recorded input shape.
    net.input_shape = if input_shape.len() > 1 && input_shape[0] == 1 {
        input_shape[1..].to_vec()
    } else {
        input_shape
    };
    net.argmax_stripped = argmax;
    Ok(net)
}

fn push_layer(layers: &mut Vec<Layer>, sym: Sym, relu: bool) -> Result<(), String> {
    let w = sym.dense();
    let layer =
        Layer::from_exact(sym.n_in, sym.len(), w, sym.b, relu).map_err(|e| e.to_string())?;
    layers.push(layer);
    Ok(())
}

fn as_usize_list(c: &Const, ctx: &Ctx) -> Result<Vec<i64>, OnnxError> {
    c.vals
        .iter()
        .map(|v| {
            if v.is_integer() {
                v.to_integer()
                    .to_i64()
                    .ok_or_else(|| ctx.err("shape value out of range"))
            } else {
                Err(ctx.err("shape values must be integers"))
            }
        })
        .collect()
}

fn reshape_target(shape: &[usize], spec: &[i64], ctx: &Ctx) -> Result<Vec<usize>, OnnxError> {
    let n: usize = shape.iter().product();
    let mut out = Vec::with_capacity(spec.len());
    let mut infer = None;
    for (k, &d) in spec.iter().enumerate() {
        match d {
            -1 => {
                if infer.replace(k).is_some() {
                    return Err(ctx.err("more than one -1 in the target shape"));
                }
                out.push(1);
            }
            0 => out.push(
                *shape
                    .get(k)
                    .ok_or_else(|| ctx.err("0 in shape beyond input rank"))?,
            ),
            d if d > 0 => out.push(d as usize),
            _ => return Err(ctx.err(format!("invalid target dimension {d}"))),
        }
    }
    let known: usize = out.iter().product();
    if let Some(k) = infer {
        if n.checked_rem(known) != Some(0) {
            return Err(ctx.err(format!("cannot reshape {shape:?} to {spec:?}")));
        }
        out[k] = n / known;
    }
    if out.iter().product::<usize>() != n {
        return Err(ctx.err(format!(
            "cannot reshape {shape:?} ({n} elements) to {spec:?}"
        )));
    }
    Ok(out)
}

/// Shape change of any value (symbolic, argmax or constant).
fn with_shape(v: &Val, shape: Vec<usize>) -> Val {
    match v {
        Val::Sym(s) => Val::Sym(Sym { shape, ..s.clone() }),
        Val::ArgMax(s) => Val::ArgMax(s.clone()),
        Val::Const(c) => Val::Const(Const {
            dims: shape,
            vals: c.vals.clone(),
        }),
    }
}

fn shape_of(v: &Val) -> Vec<usize> {
    match v {
        Val::Sym(s) => s.shape.clone(),
        Val::ArgMax(_) => vec![1],
        Val::Const(c) => c.dims.clone(),
    }
}

fn apply<'v>(
    ctx: &Ctx,
    get: &dyn Fn(usize) -> Result<&'v Val, OnnxError>,
    layers: &mut Vec<Layer>,
) -> Result<Val, OnnxError> {
    let op = ctx.node.op_type.as_str();
    if !ctx.node.domain.is_empty() && ctx.node.domain != "ai.onnx" {
        return Err(ctx.err(format!(
            "operator domain {:?} is not supported",
            ctx.node.domain
        )));
    }
    match op {
        "Identity" | "Dropout" => Ok(get(0)?.clone()),
        "Cast" => {
            let to = ctx.attr_i("to").unwrap_or(0);
            match get(0)? {
                Val::ArgMax(s) => Ok(Val::ArgMax(s.clone())),
                v if to == data_type::FLOAT as i64 || to == data_type::DOUBLE as i64 => {
                    Ok(v.clone())
                }
                _ => Err(ctx.err(format!("cast to data type {to} is not supported"))),
            }
        }
        "Constant" => {
            let a = ctx
                .node
                .attribute
                .iter()
                .find(|a| a.name == "value")
                .ok_or_else(|| ctx.err("only the `value` attribute is supported"))?;
            let t = a.t.as_ref().ok_or_else(|| ctx.err("`value` is not a tensor"))?;
            Ok(Val::Const(tensor_values(t)?))
        }
        "Relu" => match get(0)? {
            Val::Sym(s) => {
                if s.is_identity() && layers.last().is_some_and(|l| l.relu) {
                    // ReLU of a ReLU output is the same value.
                    return Ok(Val::Sym(s.clone()));
                }
                push_layer(layers, s.clone(), true).map_err(|e| ctx.err(e))?;
                Ok(Val::Sym(Sym::identity(s.shape.clone())))
            }
            _ => Err(ctx.err("ReLU is supported only on values that depend on the input")),
        },
        "Flatten" => {
            let v = get(0)?;
            let shape = shape_of(v);
            let axis = ctx.attr_i("axis").unwrap_or(1);
            let r = shape.len() as i64;
            let axis = if axis < 0 { axis + r } else { axis };
            if !(0..=r).contains(&axis) {
                return Err(ctx.err(format!("axis {axis} out of range for rank {r}")));
            }
            let a = axis as usize;
            let outer: usize = shape[..a].iter().product();
            let inner: usize = shape[a..].iter().product();
            Ok(with_shape(v, vec![outer, inner]))
        }
        "Reshape" => {
            let v = get(0)?;
            let spec = match get(1)? {
                Val::Const(c) => as_usize_list(c, ctx)?,
                _ => return Err(ctx.err("the target shape must be a constant")),
            };
            if let Val::ArgMax(_) = v {
                return Ok(v.clone());
            }
            let target = reshape_target(&shape_of(v), &spec, ctx)?;
            Ok(with_shape(v, target))
        }
        "Squeeze" | "Unsqueeze" => {
            let v = get(0)?;
            let axes = match ctx.attr_ints("axes") {
                Some(a) => a,
                None => match ctx.node.input.get(1) {
                    Some(_) => match get(1)? {
                        Val::Const(c) => as_usize_list(c, ctx)?,
                        _ => return Err(ctx.err("axes must be a constant")),
                    },
                    None => Vec::new(),
                },
            };
            let shape = shape_of(v);
            let new_shape = if op == "Squeeze" {
                let r = shape.len() as i64;
                let axes: Vec<usize> = axes
                    .iter()
                    .map(|&a| (if a < 0 { a + r } else { a }) as usize)
                    .collect();
                shape
                    .iter()
                    .enumerate()
                    .filter(|(k, &d)| !(d == 1 && (axes.is_empty() || axes.contains(k))))
                    .map(|(_, &d)| d)
                    .collect()
            } else {
                let r = (shape.len() + axes.len()) as i64;
                let mut axes: Vec<usize> = axes
                    .iter()
                    .map(|&a| (if a < 0 { a + r } else { a }) as usize)
                    .collect();
                axes.sort_unstable();
                let mut s = shape.clone();
                for a in axes {
                    if a > s.len() {
                        return Err(ctx.err("unsqueeze axis out of range"));
                    }
                    s.insert(a, 1);
                }
                s
            };
            Ok(with_shape(v, new_shape))
        }
        "ArgMax" => match get(0)? {
            Val::Sym(s) => {
                let rank = s.shape.len() as i64;
                let axis = ctx.attr_i("axis").unwrap_or(0);
                let axis = if axis < 0 { axis + rank } else { axis };
                let outer: usize = s.shape[..axis.clamp(0, rank) as usize].iter().product();
                let inner: usize = s.shape[(axis.clamp(0, rank - 1) as usize + 1)..].iter().product();
                if outer != 1 || inner != 1 {
                    return Err(ctx.err("ArgMax is supported only over the single non-batch axis"));
                }
                Ok(Val::ArgMax(s.clone()))
            }
            _ => Err(ctx.err("ArgMax of a constant is not supported")),
        },
        "Gemm" => gemm(ctx, get),
        "MatMul" => matmul(ctx, get),
        "Add" | "Sub" | "Mul" | "Div" => elementwise(ctx, get, op),
        _ => Err(ctx.err("unsupported operator (supported: Gemm, MatMul, Add, Sub, Mul, Div by constants, Relu, Flatten, Reshape, Squeeze, Unsqueeze, Constant, Identity, Dropout, Cast, trailing ArgMax)")),
    }
}

fn need_const<'a>(v: &'a Val, ctx: &Ctx, what: &str) -> Result<&'a Const, OnnxError> {
    match v {
        Val::Const(c) => Ok(c),
        _ => Err(ctx.err(format!(
            "{what} must be a constant (products of two input-dependent values are not linear)"
        ))),
    }
}

/// Transposes a 2-D constant.
fn transpose(vals: &[Rational], rows: usize, cols: usize) -> Vec<Rational> {
    let mut out = Vec::with_capacity(vals.len());
    for j in 0..cols {
        for i in 0..rows {
            out.push(vals[i * cols + j].clone());
        }
    }
    out
}

/// Leading dimensions product must be 1 for a symbolic row vector operand.
fn row_vector_len(shape: &[usize]) -> Option<usize> {
    let last = *shape.last()?;
    (shape[..shape.len() - 1].iter().product::<usize>() == 1).then_some(last)
}

fn gemm<'v>(
    ctx: &Ctx,
    get: &dyn Fn(usize) -> Result<&'v Val, OnnxError>,
) -> Result<Val, OnnxError> {
    let alpha = ctx.attr_f("alpha").unwrap_or(1.0) as f64;
    let beta = ctx.attr_f("beta").unwrap_or(1.0) as f64;
    let ta = ctx.attr_i("transA").unwrap_or(0) != 0;
    let tb = ctx.attr_i("transB").unwrap_or(0) != 0;
    let alpha = rat(alpha, &|| "alpha".into())?;
    let beta = rat(beta, &|| "beta".into())?;
    let a = get(0)?;
    let b = get(1)?;
    let two_d = |c: &Const| -> Result<(usize, usize), OnnxError> {
        match c.dims.as_slice() {
            [r, k] => Ok((*r, *k)),
            _ => Err(ctx.err(format!("expected a 2-D constant, got dims {:?}", c.dims))),
        }
    };
    // Result as `W · x + bias` where x is the symbolic operand as a flat vector.
    let (sym, w, rows, cols_out_shape) = match (a, b) {
        (Val::Sym(x), Val::Const(bc)) => {
            // y[1,N] = x[1,K] · op(B)[K,N]
            let k = if ta {
                // x is [K,1]; transposed it is [1,K].
                match x.shape.as_slice() {
                    [k, 1] => *k,
                    _ => return Err(ctx.err("transA=1 needs a [K,1] input")),
                }
            } else {
                row_vector_len(&x.shape).ok_or_else(|| ctx.err("input must be [1,K]"))?
            };
            let (r, c) = two_d(bc)?;
            let (bk, n) = if tb { (c, r) } else { (r, c) };
            if bk != k {
                return Err(ctx.err(format!("inner dimensions differ: {k} vs {bk}")));
            }
            // W[n][k] = op(B)[k][n]
            let w = if tb {
                bc.vals.clone()
            } else {
                transpose(&bc.vals, r, c)
            };
            (x, w, n, vec![1, n])
        }
        (Val::Const(ac), Val::Sym(x)) => {
            // y[M,1] = op(A)[M,K] · x[K,1]
            let (r, c) = two_d(ac)?;
            let (m, ak) = if ta { (c, r) } else { (r, c) };
            let k = match (tb, x.shape.as_slice()) {
                (false, [k, 1]) | (true, [1, k]) => *k,
                _ => return Err(ctx.err("second operand must be a column vector")),
            };
            if ak != k {
                return Err(ctx.err(format!("inner dimensions differ: {ak} vs {k}")));
            }
            let w = if ta {
                transpose(&ac.vals, r, c)
            } else {
                ac.vals.clone()
            };
            (x, w, m, vec![m, 1])
        }
        _ => return Err(ctx.err("exactly one of A and B must be a constant")),
    };
    let w: Vec<Rational> = w.into_iter().map(|v| v * &alpha).collect();
    let bias = match ctx.node.input.get(2).filter(|s| !s.is_empty()) {
        Some(_) => {
            let c = need_const(get(2)?, ctx, "C")?;
            broadcast_to(c, &cols_out_shape)
                .ok_or_else(|| {
                    ctx.err(format!(
                        "C dims {:?} do not broadcast to {cols_out_shape:?}",
                        c.dims
                    ))
                })?
                .into_iter()
                .map(|v| v * &beta)
                .collect()
        }
        None => vec![Rational::zero(); rows],
    };
    let mut out = sym.left_multiply(&w, rows, bias);
    out.shape = cols_out_shape;
    Ok(Val::Sym(out))
}

fn matmul<'v>(
    ctx: &Ctx,
    get: &dyn Fn(usize) -> Result<&'v Val, OnnxError>,
) -> Result<Val, OnnxError> {
    match (get(0)?, get(1)?) {
        (Val::Sym(x), Val::Const(wc)) => {
            let k = row_vector_len(&x.shape)
                .ok_or_else(|| ctx.err("input must be a row vector [..,1,K]"))?;
            let (r, n) = match wc.dims.as_slice() {
                [r, n] => (*r, *n),
                [r] => (*r, 1),
                _ => return Err(ctx.err(format!("weights must be 2-D, got {:?}", wc.dims))),
            };
            if r != k {
                return Err(ctx.err(format!("inner dimensions differ: {k} vs {r}")));
            }
            let w = transpose(&wc.vals, r, n);
            let mut out = x.left_multiply(&w, n, vec![Rational::zero(); n]);
            let mut shape = x.shape.clone();
            if wc.dims.len() == 1 {
                shape.pop();
            } else {
                *shape.last_mut().expect("rank >= 1") = n;
            }
            out.shape = shape;
            Ok(Val::Sym(out))
        }
        (Val::Const(wc), Val::Sym(x)) => {
            let (m, k) = match wc.dims.as_slice() {
                [m, k] => (*m, *k),
                _ => return Err(ctx.err(format!("weights must be 2-D, got {:?}", wc.dims))),
            };
            let shape = match x.shape.as_slice() {
                [kk] if *kk == k => vec![m],
                [kk, 1] if *kk == k => vec![m, 1],
                _ => return Err(ctx.err(format!("cannot multiply [{m},{k}] by {:?}", x.shape))),
            };
            let mut out = x.left_multiply(&wc.vals, m, vec![Rational::zero(); m]);
            out.shape = shape;
            Ok(Val::Sym(out))
        }
        _ => Err(ctx.err("exactly one operand must be a constant")),
    }
}

fn elementwise<'v>(
    ctx: &Ctx,
    get: &dyn Fn(usize) -> Result<&'v Val, OnnxError>,
    op: &str,
) -> Result<Val, OnnxError> {
    let (a, b) = (get(0)?, get(1)?);
    let (x, c, sym_first) =
        match (a, b) {
            (Val::Sym(x), Val::Const(c)) => (x, c, true),
            (Val::Const(c), Val::Sym(x)) => (x, c, false),
            (Val::Const(_), Val::Const(_)) => {
                return Err(ctx.err("arithmetic on two constants is not supported"))
            }
            _ => return Err(ctx.err(
                "both operands depend on the input (only operations with constants are supported)",
            )),
        };
    let cv = broadcast_to(c, &x.shape).ok_or_else(|| {
        ctx.err(format!(
            "constant dims {:?} would broadcast the input shape {:?}",
            c.dims, x.shape
        ))
    })?;
    let mut out = x.clone();
    match (op, sym_first) {
        ("Add", _) => {
            for (bi, ci) in out.b.iter_mut().zip(&cv) {
                *bi += ci;
            }
        }
        ("Sub", true) => {
            for (bi, ci) in out.b.iter_mut().zip(&cv) {
                *bi -= ci;
            }
        }
        ("Sub", false) => {
            out.scale(&vec![-Rational::one(); cv.len()]);
            for (bi, ci) in out.b.iter_mut().zip(&cv) {
                *bi += ci;
            }
        }
        ("Mul", _) => out.scale(&cv),
        ("Div", true) => {
            if cv.iter().any(|v| v.is_zero()) {
                return Err(ctx.err("division by zero"));
            }
            let inv: Vec<Rational> = cv.iter().map(|v| v.recip()).collect();
            out.scale(&inv);
        }
        ("Div", false) => return Err(ctx.err("division by an input-dependent value is not linear")),
        _ => unreachable!("elementwise op"),
    }
    Ok(Val::Sym(out))
}
