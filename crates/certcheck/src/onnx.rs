//! The network: a minimal reader of ONNX's protobuf wire format (only the fields a chain of
//! `Gemm`/`MatMul`/`Add`/`Relu`/`Flatten`/`Identity` nodes needs) and the affine layers it
//! stands for, with every weight converted exactly.
//!
//! Field numbers (onnx.proto): ModelProto.graph = 7; GraphProto node = 1, initializer = 5,
//! input = 11, output = 12; NodeProto input = 1, output = 2, op_type = 4, attribute = 5;
//! AttributeProto name = 1, f = 2, i = 3, ints = 8; TensorProto dims = 1, data_type = 2,
//! float_data = 4, name = 8, raw_data = 9, double_data = 10; ValueInfoProto name = 1.

use crate::affine::{DForm, Form};
use crate::number::Dyadic;
use std::collections::{HashMap, HashSet};

/// `z = W h + b`, then ReLU when `relu`. `w` is `out × in`; `wt` is its transpose.
#[derive(Clone, Debug)]
pub struct Layer {
    pub w: Vec<Vec<Dyadic>>,
    pub wt: Vec<Vec<Dyadic>>,
    pub b: Vec<Dyadic>,
    pub relu: bool,
    /// `w` and `b` as `f64` for the float tier (`crate::fast`); `NaN` where a value is not an
    /// `f64` (a folded `Sub`), which makes that tier give up.
    pub wf: Vec<Vec<f64>>,
    pub bf: Vec<f64>,
    /// Per input `i`: `max_o |w_oi|` (`NaN` if some weight is).
    pub colmax: Vec<f64>,
}

impl Layer {
    pub fn outputs(&self) -> usize {
        self.b.len()
    }

    /// Its pre-activations `z_o = w_o · h + b_o` as affine forms of its inputs (for the first
    /// layer: of the network input `x`).
    pub fn forms(&self) -> Vec<DForm> {
        self.w
            .iter()
            .zip(&self.b)
            .map(|(w, b)| Form {
                c: w.clone(),
                k: b.clone(),
            })
            .collect()
    }

    /// Fills `wf`, `bf` and `colmax` from `w` and `b` (once the layer is complete).
    pub fn set_floats(&mut self) {
        let float = |v: &[Dyadic]| -> Vec<f64> {
            v.iter().map(|d| d.to_f64().unwrap_or(f64::NAN)).collect()
        };
        self.wf = self.w.iter().map(|r| float(r)).collect();
        self.bf = float(&self.b);
        let max = |m: f64, v: &f64| if v.is_nan() { f64::NAN } else { m.max(v.abs()) };
        self.colmax = self
            .wt
            .iter()
            .map(|c| float(c).iter().fold(0.0, max))
            .collect();
    }
}

#[derive(Clone, Debug)]
pub struct Network {
    pub inputs: usize,
    pub layers: Vec<Layer>,
}

impl Network {
    pub fn outputs(&self) -> usize {
        self.layers.last().map_or(0, Layer::outputs)
    }
}

enum Val<'a> {
    Int(u64),
    F64(u64),
    F32(u32),
    Bytes(&'a [u8]),
}

fn varint(buf: &mut &[u8]) -> Result<u64, String> {
    let mut v = 0u64;
    for i in 0..10 {
        let (&b, rest) = buf.split_first().ok_or("truncated varint")?;
        *buf = rest;
        v |= u64::from(b & 0x7f) << (7 * i);
        if b & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err("varint longer than 10 bytes".into())
}

/// The fields of one message, in order.
fn fields(mut buf: &[u8]) -> Result<Vec<(u64, Val<'_>)>, String> {
    fn take<'a>(buf: &mut &'a [u8], n: u64) -> Result<&'a [u8], String> {
        let n = usize::try_from(n).ok().filter(|n| *n <= buf.len());
        let n = n.ok_or("field runs past the end of its message")?;
        let (a, b) = buf.split_at(n);
        *buf = b;
        Ok(a)
    }
    let mut out = Vec::new();
    while !buf.is_empty() {
        let key = varint(&mut buf)?;
        let v = match key & 7 {
            0 => Val::Int(varint(&mut buf)?),
            1 => Val::F64(u64::from_le_bytes(
                take(&mut buf, 8)?.try_into().map_err(|_| "")?,
            )),
            2 => {
                let n = varint(&mut buf)?;
                Val::Bytes(take(&mut buf, n)?)
            }
            5 => Val::F32(u32::from_le_bytes(
                take(&mut buf, 4)?.try_into().map_err(|_| "")?,
            )),
            w => return Err(format!("unsupported protobuf wire type {w}")),
        };
        out.push((key >> 3, v));
    }
    Ok(out)
}

fn text(b: &[u8]) -> Result<String, String> {
    String::from_utf8(b.to_vec()).map_err(|_| "a name is not UTF-8".to_string())
}

/// A repeated int64 field, packed or not.
fn push_ints(v: &Val, out: &mut Vec<i64>) -> Result<(), String> {
    match v {
        Val::Int(i) => out.push(*i as i64),
        Val::Bytes(b) => {
            let mut b = *b;
            while !b.is_empty() {
                out.push(varint(&mut b)? as i64);
            }
        }
        _ => return Err("wrong wire type for an integer list".into()),
    }
    Ok(())
}

struct Tensor<'a> {
    dims: Vec<i64>,
    dtype: u64,
    raw: Option<&'a [u8]>,
    /// `float_data` or `double_data`.
    nums: Vec<f64>,
}

/// Little-endian float32 (`width` 4) or float64 (`width` 8) values.
fn floats(b: &[u8], width: usize) -> Vec<f64> {
    let value = |c: &[u8]| {
        let mut a = [0u8; 8];
        a[..width].copy_from_slice(c);
        match width {
            4 => f64::from(f32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            _ => f64::from_le_bytes(a),
        }
    };
    b.chunks_exact(width).map(value).collect()
}

fn tensor(b: &[u8]) -> Result<(String, Tensor<'_>), String> {
    let mut t = Tensor {
        dims: Vec::new(),
        dtype: 0,
        raw: None,
        nums: Vec::new(),
    };
    let mut name = String::new();
    for (f, v) in fields(b)? {
        match (f, v) {
            (1, v) => push_ints(&v, &mut t.dims)?,
            (2, Val::Int(d)) => t.dtype = d,
            (4, Val::F32(x)) => t.nums.push(f32::from_bits(x).into()),
            (4, Val::Bytes(b)) => t.nums.extend(floats(b, 4)),
            (8, Val::Bytes(b)) => name = text(b)?,
            (9, Val::Bytes(b)) => t.raw = Some(b),
            (10, Val::F64(x)) => t.nums.push(f64::from_bits(x)),
            (10, Val::Bytes(b)) => t.nums.extend(floats(b, 8)),
            _ => {}
        }
    }
    Ok((name, t))
}

impl Tensor<'_> {
    /// The values, exactly, after checking that their count is the product of the dims.
    fn values(&self, name: &str) -> Result<Vec<Dyadic>, String> {
        let vals = match (self.dtype, self.raw) {
            (1, Some(r)) if r.len() % 4 == 0 => floats(r, 4),
            (11, Some(r)) if r.len() % 8 == 0 => floats(r, 8),
            (1 | 11, None) => self.nums.clone(),
            (t, _) => {
                return Err(format!(
                    "initializer `{name}`: data type {t} or its data layout is not supported"
                ))
            }
        };
        let count = self.dims.iter().try_fold(1u64, |acc, d| {
            u64::try_from(*d).ok().and_then(|d| acc.checked_mul(d))
        });
        if count != Some(vals.len() as u64) {
            return Err(format!(
                "initializer `{name}`: dims {:?} do not match its {} values",
                self.dims,
                vals.len()
            ));
        }
        let vals = vals.into_iter().map(Dyadic::from_f64);
        vals.collect::<Option<Vec<_>>>()
            .ok_or_else(|| format!("initializer `{name}` holds a NaN or an infinity"))
    }
}

struct Node {
    inputs: Vec<String>,
    outputs: Vec<String>,
    op: String,
    attrs: Vec<(String, Option<f32>, Vec<i64>)>,
}

fn node(b: &[u8]) -> Result<Node, String> {
    let mut n = Node {
        inputs: Vec::new(),
        outputs: Vec::new(),
        op: String::new(),
        attrs: Vec::new(),
    };
    for (f, v) in fields(b)? {
        match (f, v) {
            (1, Val::Bytes(b)) => n.inputs.push(text(b)?),
            (2, Val::Bytes(b)) => n.outputs.push(text(b)?),
            (4, Val::Bytes(b)) => n.op = text(b)?,
            (5, Val::Bytes(b)) => {
                let (mut name, mut fv, mut ints) = (String::new(), None, Vec::new());
                for (f, v) in fields(b)? {
                    match (f, v) {
                        (1, Val::Bytes(b)) => name = text(b)?,
                        (2, Val::F32(x)) => fv = Some(f32::from_bits(x)),
                        (3, v) | (8, v) => push_ints(&v, &mut ints)?,
                        _ => {}
                    }
                }
                n.attrs.push((name, fv, ints));
            }
            _ => {}
        }
    }
    Ok(n)
}

fn name_of_value_info(b: &[u8]) -> Result<String, String> {
    for (f, v) in fields(b)? {
        if let (1, Val::Bytes(b)) = (f, v) {
            return text(b);
        }
    }
    Err("a graph input or output has no name".into())
}

/// Reads an ONNX model into its affine layers.
pub fn read(bytes: &[u8]) -> Result<Network, String> {
    let mut graph = None;
    for (f, v) in fields(bytes)? {
        if let (7, Val::Bytes(b)) = (f, v) {
            graph = Some(b);
        }
    }
    let graph = graph.ok_or("no graph in the model")?;
    let (mut nodes, mut inits, mut ins, mut outs) = (Vec::new(), HashMap::new(), vec![], vec![]);
    for (f, v) in fields(graph)? {
        match (f, v) {
            (1, Val::Bytes(b)) => nodes.push(node(b)?),
            (5, Val::Bytes(b)) => {
                let (name, t) = tensor(b)?;
                inits.insert(name, t);
            }
            (11, Val::Bytes(b)) => ins.push(name_of_value_info(b)?),
            (12, Val::Bytes(b)) => outs.push(name_of_value_info(b)?),
            _ => {}
        }
    }
    // Older exporters list the initializers among the inputs: the real input is the other one.
    let real: Vec<&String> = ins.iter().filter(|n| !inits.contains_key(*n)).collect();
    let [input] = real.as_slice() else {
        return Err(format!(
            "the graph has {} inputs that are not initializers, not one",
            real.len()
        ));
    };
    let [output] = outs.as_slice() else {
        return Err(format!("the graph has {} outputs, not one", outs.len()));
    };
    let mut readers: HashMap<&str, Vec<usize>> = HashMap::new();
    for (i, n) in nodes.iter().enumerate() {
        for x in n.inputs.iter().collect::<HashSet<_>>() {
            readers.entry(x.as_str()).or_default().push(i);
        }
    }
    let mut b = Builder {
        layers: Vec::new(),
        open: false,
        inputs: 0,
        shift: None,
    };
    let mut cur: String = (*input).clone();
    let mut used = HashSet::new();
    while &cur != output {
        let i = match readers.get(cur.as_str()).map(Vec::as_slice) {
            Some([i]) => *i,
            Some(many) if many.len() > 1 => {
                return Err(format!("tensor `{cur}` is read by {} nodes (only chains are supported)", many.len()))
            }
            _ => return Err(format!("the chain stops at tensor `{cur}`: no node reads it, and it is not the graph output `{output}`")),
        };
        if !used.insert(i) {
            return Err(format!("node {i} is reached twice (a cycle)"));
        }
        let n = &nodes[i];
        b.node(n, &cur, &inits)
            .map_err(|e| format!("node {i} ({}): {e}", n.op))?;
        cur = match n.outputs.as_slice() {
            [o] => o.clone(),
            _ => {
                return Err(format!(
                    "node {i} ({}) has {} outputs, not one",
                    n.op,
                    n.outputs.len()
                ))
            }
        };
    }
    if b.layers.is_empty() {
        return Err("the network has no affine layer".into());
    }
    let mut layers = b.layers;
    // The float copies, once every `Add` has reached its layer's bias.
    layers.iter_mut().for_each(Layer::set_floats);
    Ok(Network {
        inputs: b.inputs,
        layers,
    })
}

/// `(rows, columns)` of a weight matrix.
fn matrix_dims(name: &str, dims: &[i64]) -> Result<(usize, usize), String> {
    let [r, c] = dims else {
        return Err(format!("weight `{name}` is not a matrix"));
    };
    let (Ok(r), Ok(c)) = (usize::try_from(*r), usize::try_from(*c)) else {
        return Err(format!("weight `{name}` has negative dims"));
    };
    if r == 0 || c == 0 {
        return Err(format!("weight `{name}` is empty"));
    }
    Ok((r, c))
}

struct Builder {
    layers: Vec<Layer>,
    /// The last layer can still take a bias (no ReLU after it yet).
    open: bool,
    inputs: usize,
    /// A constant subtracted from the activation before the next affine layer (`Sub` of an
    /// initializer after a ReLU or at the input): folded into that layer's bias, `b - W c`.
    shift: Option<Vec<Dyadic>>,
}

impl Builder {
    fn node(&mut self, n: &Node, cur: &str, inits: &HashMap<String, Tensor>) -> Result<(), String> {
        let init = |k: usize| -> Result<(&str, &Tensor), String> {
            let name = n
                .inputs
                .get(k)
                .ok_or_else(|| format!("input {k} is missing"))?;
            let t = inits
                .get(name)
                .ok_or_else(|| format!("input `{name}` is not an initializer"))?;
            Ok((name.as_str(), t))
        };
        let first_is_cur = n.inputs.first().map(String::as_str) == Some(cur);
        match n.op.as_str() {
            "Flatten" | "Identity" => Ok(()),
            "Relu" => match self.layers.last_mut() {
                Some(l) => {
                    l.relu = true;
                    self.open = false;
                    Ok(())
                }
                None => Err("a Relu before any affine layer".into()),
            },
            // `MatMul(W, x)` with `W` of shape [out, in] and a vector `x`: `y = W x`.
            "MatMul" if !first_is_cur && n.inputs.len() == 2 && n.inputs[1] == cur => {
                let (wn, wt) = init(0)?;
                let v = wt.values(wn)?;
                let (out, inp) = matrix_dims(wn, &wt.dims)?;
                let w = (0..out)
                    .map(|o| (0..inp).map(|i| v[o * inp + i].clone()).collect())
                    .collect();
                self.push(w, inp)
            }
            "Sub" => {
                if !first_is_cur || n.inputs.len() != 2 {
                    return Err("Sub must subtract an initializer from the activation".into());
                }
                let (name, t) = init(1)?;
                let c = t.values(name)?;
                if self.open {
                    let neg: Vec<Dyadic> = c.iter().map(Dyadic::neg).collect();
                    return self.add_bias(name, &neg);
                }
                if self.shift.is_some() {
                    return Err("two Sub nodes in a row".into());
                }
                self.shift = Some(c);
                Ok(())
            }
            "Gemm" | "MatMul" => {
                if !first_is_cur {
                    return Err("the activation must be the first operand".into());
                }
                let gemm = n.op == "Gemm";
                let mut trans_b = false;
                for (name, f, ints) in &n.attrs {
                    match (gemm, name.as_str(), f, ints.as_slice()) {
                        (true, "transA", _, [0]) => {}
                        (true, "transB", _, [t @ (0 | 1)]) => trans_b = *t == 1,
                        (true, "alpha" | "beta", Some(v), _) if *v == 1.0 => {}
                        _ => {
                            return Err(format!(
                                "attribute `{name}` is not supported with this value"
                            ))
                        }
                    }
                }
                let (bn, bt) = init(1)?;
                let v = bt.values(bn)?;
                let (r, c) = matrix_dims(bn, &bt.dims)?;
                let (out, inp) = if trans_b { (r, c) } else { (c, r) };
                let w: Vec<Vec<Dyadic>> = (0..out)
                    .map(|o| {
                        (0..inp)
                            .map(|i| v[if trans_b { o * c + i } else { i * c + o }].clone())
                            .collect()
                    })
                    .collect();
                self.push(w, inp)?;
                if gemm && n.inputs.get(2).is_some_and(|c| !c.is_empty()) {
                    let (cn, ct) = init(2)?;
                    self.bias(cn, ct)?;
                }
                Ok(())
            }
            "Add" => {
                let k = if first_is_cur { 1 } else { 0 };
                if n.inputs.len() != 2 || n.inputs[1 - k] != cur {
                    return Err("Add must add an initializer to the activation".into());
                }
                let (name, t) = init(k)?;
                if !self.open {
                    return Err("Add must follow a Gemm or MatMul".into());
                }
                self.bias(name, t)
            }
            op => Err(format!("unsupported op `{op}`")),
        }
    }

    fn push(&mut self, w: Vec<Vec<Dyadic>>, inp: usize) -> Result<(), String> {
        let prev = self.layers.last().map_or(inp, Layer::outputs);
        if self.layers.is_empty() {
            self.inputs = inp;
        }
        if prev != inp {
            return Err(format!(
                "takes {inp} inputs, the previous layer gives {prev}"
            ));
        }
        let wt: Vec<Vec<Dyadic>> = (0..inp)
            .map(|i| w.iter().map(|row| row[i].clone()).collect())
            .collect();
        let mut b = vec![Dyadic::zero(); w.len()];
        if let Some(c) = self.shift.take() {
            if c.len() != inp && c.len() != 1 {
                return Err(format!(
                    "a Sub of {} values before a layer of {inp} inputs",
                    c.len()
                ));
            }
            for (bo, row) in b.iter_mut().zip(&w) {
                for (i, wi) in row.iter().enumerate() {
                    *bo = bo.sub(&wi.mul(&c[if c.len() == 1 { 0 } else { i }]));
                }
            }
        }
        self.layers.push(Layer {
            wf: Vec::new(),
            colmax: Vec::new(),
            bf: Vec::new(),
            b,
            w,
            wt,
            relu: false,
        });
        self.open = true;
        Ok(())
    }

    fn bias(&mut self, name: &str, t: &Tensor) -> Result<(), String> {
        let v = t.values(name)?;
        self.add_bias(name, &v)
    }

    fn add_bias(&mut self, name: &str, v: &[Dyadic]) -> Result<(), String> {
        let l = self.layers.last_mut().ok_or("a bias before any layer")?;
        let n = l.b.len();
        if v.len() != n && v.len() != 1 {
            return Err(format!(
                "bias `{name}` has {} values, the layer {n} outputs",
                v.len()
            ));
        }
        for (o, b) in l.b.iter_mut().enumerate() {
            *b = b.add(&v[if v.len() == 1 { 0 } else { o }]);
        }
        Ok(())
    }
}
