//! Test helpers: a tiny protobuf encoder for ONNX models, the hand-built network of the checker
//! tests, certificates with correct hashes, and a small deterministic random generator.
#![allow(dead_code)]

pub fn varint(mut v: u64, out: &mut Vec<u8>) {
    loop {
        let b = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(b);
            return;
        }
        out.push(b | 0x80);
    }
}

pub fn bytes_field(f: u64, b: &[u8], out: &mut Vec<u8>) {
    varint(f << 3 | 2, out);
    varint(b.len() as u64, out);
    out.extend_from_slice(b);
}

pub fn int_field(f: u64, v: u64, out: &mut Vec<u8>) {
    varint(f << 3, out);
    varint(v, out);
}

/// A float32 TensorProto: `raw` picks raw_data, else float_data (packed when `packed`).
pub fn tensor(name: &str, dims: &[i64], vals: &[f32], raw: bool, packed: bool) -> Vec<u8> {
    let mut t = Vec::new();
    for d in dims {
        int_field(1, *d as u64, &mut t);
    }
    int_field(2, 1, &mut t);
    bytes_field(8, name.as_bytes(), &mut t);
    let le: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    if raw {
        bytes_field(9, &le, &mut t);
    } else if packed {
        bytes_field(4, &le, &mut t);
    } else {
        for v in vals {
            varint(4 << 3 | 5, &mut t);
            t.extend_from_slice(&v.to_le_bytes());
        }
    }
    t
}

pub fn attr_i(name: &str, i: i64) -> Vec<u8> {
    let mut a = Vec::new();
    bytes_field(1, name.as_bytes(), &mut a);
    int_field(3, i as u64, &mut a);
    int_field(20, 2, &mut a);
    a
}

pub fn attr_f(name: &str, f: f32) -> Vec<u8> {
    let mut a = Vec::new();
    bytes_field(1, name.as_bytes(), &mut a);
    varint(2 << 3 | 5, &mut a);
    a.extend_from_slice(&f.to_le_bytes());
    int_field(20, 1, &mut a);
    a
}

pub fn node(op: &str, inputs: &[&str], outputs: &[&str], attrs: &[Vec<u8>]) -> Vec<u8> {
    let mut n = Vec::new();
    for i in inputs {
        bytes_field(1, i.as_bytes(), &mut n);
    }
    for o in outputs {
        bytes_field(2, o.as_bytes(), &mut n);
    }
    bytes_field(3, b"some_name", &mut n);
    bytes_field(4, op.as_bytes(), &mut n);
    for a in attrs {
        bytes_field(5, a, &mut n);
    }
    n
}

pub fn value_info(name: &str) -> Vec<u8> {
    let mut v = Vec::new();
    bytes_field(1, name.as_bytes(), &mut v);
    v
}

pub fn model(nodes: &[Vec<u8>], inits: &[Vec<u8>], inputs: &[&str], outputs: &[&str]) -> Vec<u8> {
    let mut g = Vec::new();
    for n in nodes {
        bytes_field(1, n, &mut g);
    }
    bytes_field(2, b"graph", &mut g);
    for t in inits {
        bytes_field(5, t, &mut g);
    }
    for i in inputs {
        bytes_field(11, &value_info(i), &mut g);
    }
    for o in outputs {
        bytes_field(12, &value_info(o), &mut g);
    }
    let mut m = Vec::new();
    int_field(1, 8, &mut m); // ir_version
    bytes_field(7, &g, &mut m);
    m
}

/// Weights (`out × in`), bias and ReLU flag of one layer.
pub type LayerSpec = (Vec<Vec<f32>>, Vec<f32>, bool);

/// A chain of `Gemm` (transB = 1, weights `out × in`) layers, each followed by `Relu` when its
/// flag is set.
pub fn mlp(layers: &[LayerSpec]) -> Vec<u8> {
    let (mut nodes, mut inits) = (Vec::new(), Vec::new());
    let mut cur = "input".to_string();
    for (t, (w, b, relu)) in layers.iter().enumerate() {
        let (wn, bn, out) = (format!("W{t}"), format!("B{t}"), format!("z{t}"));
        let flat: Vec<f32> = w.iter().flatten().copied().collect();
        inits.push(tensor(
            &wn,
            &[w.len() as i64, w[0].len() as i64],
            &flat,
            true,
            false,
        ));
        inits.push(tensor(&bn, &[b.len() as i64], b, false, true));
        nodes.push(node(
            "Gemm",
            &[&cur, &wn, &bn],
            &[&out],
            &[attr_i("transB", 1)],
        ));
        cur = out;
        if *relu {
            let h = format!("h{t}");
            nodes.push(node("Relu", &[&cur], &[&h], &[]));
            cur = h;
        }
    }
    model(&nodes, &inits, &["input"], &[&cur])
}

/// The checker tests' network: `z = (x, -x)`, ReLU, `y = h_0 + h_1` (so `y = |x|`).
pub fn tiny_net() -> Vec<u8> {
    mlp(&[
        (vec![vec![1.0], vec![-1.0]], vec![0.0, 0.0], true),
        (vec![vec![1.0, 1.0]], vec![0.0], false),
    ])
}

pub const TINY_SPEC: &str =
    "; |x| on two regions\n(declare-const X_0 Real)\n(declare-const Y_0 Real)\n\
(assert (or (and (>= X_0 -1) (<= X_0 1) (or (<= Y_0 -0.5) (>= Y_0 3)))\n\
            (and (>= X_0 2) (<= X_0 3) (<= Y_0 1))))\n";

/// A valid body for [`tiny_net`] and [`TINY_SPEC`] using every kind of step and end.
pub const TINY_BODY: &str = r#"{"groups":[
{"input":[{"x":[[0,"-1"]],"y":[],"k":"-1","strict":false},{"x":[[0,"2"]],"y":[],"k":"-2","strict":false}],
 "disjuncts":[[{"x":[],"y":[[0,"1"]],"k":"0.5","strict":false}],[{"x":[],"y":[[0,"-1"]],"k":"3","strict":false}]],
 "root":{"steps":[
   {"exclude":{"disjunct":1,"bounds":"backsub","by":{"row":0}}},
   {"input_split_one":{"input":0,"at":"0","kept":"low","other":
     {"steps":[{"fix":{"neuron":0,"phase":"active","y":[]}},{"fix":{"neuron":1,"phase":"inactive","y":[]}},{"next":{}}],
      "end":{"leaf":[[0,[[0,"1"]]]]}}}},
   {"split_one":{"neuron":0,"kept":"inactive","other":
     {"steps":[{"fix":{"neuron":1,"phase":"inactive","y":[[0,"1"]]}},{"next":{}}],
      "end":{"leaf":[[0,[[0,"1"],[1,"1"]]]]}}}}],
  "end":{"split":{"neuron":1,
   "active":{"steps":[{"next":{}},{"exclude":{"disjunct":0,"bounds":"interval_next","by":{"y":[[0,"1"],[2,"1p0"]]}}}],"end":"excluded"},
   "inactive":{"steps":[{"next":{}}],"end":{"leaf":[[0,[[2,"1"]]]]}}}}}},
{"input":[{"x":[[0,"-1"]],"y":[],"k":"2","strict":false},{"x":[[0,"1"]],"y":[],"k":"-3","strict":false}],
 "disjuncts":[[{"x":[],"y":[[0,"1"]],"k":"-1","strict":false}]],
 "root":{"steps":[],"end":{"split":{"neuron":1,
   "active":{"steps":[],"end":{"empty":[[0,"1"]]}},
   "inactive":{"steps":[{"fix":{"neuron":0,"phase":"active","y":[]}},{"next":{}}],"end":{"leaf":[[0,[[1,"1"]]]]}}}}}}
]}"#;

/// A certificate file around `body` with the header's hashes and shape computed.
pub fn certificate(onnx: &[u8], vnnlib: &str, body: &str) -> Vec<u8> {
    let net = certcheck::onnx::read(onnx).expect("test network");
    let layers: Vec<String> = net
        .layers
        .iter()
        .map(|l| format!("[{}, {}]", l.outputs(), l.relu))
        .collect();
    let header = format!(
        "{{\"format\": \"dlguard-certificate\", \"version\": 1, \"verdict\": \"unsat\", \
         \"network\": {{\"inputs\": {}, \"layers\": [{}], \"fnv64\": \"{:016x}\"}}, \
         \"spec\": {{\"fnv64\": \"{:016x}\"}}, \"body\": {{\"bytes\": {}, \"fnv64\": \"{:016x}\"}}}}\n",
        net.inputs,
        layers.join(", "),
        certcheck::fnv64(onnx),
        certcheck::fnv64(vnnlib.as_bytes()),
        body.len(),
        certcheck::fnv64(body.as_bytes())
    );
    let mut c = header.into_bytes();
    c.extend_from_slice(body.as_bytes());
    c
}

/// xorshift64*: deterministic, dependency-free.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}
