//! ONNX export of a [`Network`] as a plain `Gemm`/`Relu` chain with input `[1, n]` and output
//! `[1, m]` (the form nnenum and NCubeV read).

use super::proto::attribute_type;
use super::proto::{
    data_type, AttributeProto, Dimension, GraphProto, ModelProto, NodeProto, OperatorSetIdProto,
    TensorProto, TensorShapeProto, TypeProto, TypeProtoTensor, ValueInfoProto,
};
use crate::network::Network;
use prost::Message;

/// Element type of the exported weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExportPrecision {
    /// `float32` (what most verification tools read); weights are rounded to nearest `f32`.
    F32,
    /// `float64`, lossless for the `f64` weights.
    F64,
    /// `float32` when that is lossless, otherwise `float64`.
    Auto,
}

fn tensor(name: &str, dims: &[usize], vals: &[f64], f64_data: bool) -> TensorProto {
    let mut raw = Vec::with_capacity(vals.len() * if f64_data { 8 } else { 4 });
    for &v in vals {
        if f64_data {
            raw.extend_from_slice(&v.to_le_bytes());
        } else {
            raw.extend_from_slice(&(v as f32).to_le_bytes());
        }
    }
    TensorProto {
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: if f64_data {
            data_type::DOUBLE
        } else {
            data_type::FLOAT
        },
        name: name.to_string(),
        raw_data: raw,
        ..Default::default()
    }
}

fn value_info(name: &str, n: usize, elem: i32) -> ValueInfoProto {
    ValueInfoProto {
        name: name.to_string(),
        r#type: Some(TypeProto {
            tensor_type: Some(TypeProtoTensor {
                elem_type: elem,
                shape: Some(TensorShapeProto {
                    dim: [1, n]
                        .iter()
                        .map(|&d| Dimension {
                            dim_value: Some(d as i64),
                            dim_param: None,
                        })
                        .collect(),
                }),
            }),
        }),
        doc_string: String::new(),
    }
}

/// Serialises the network to ONNX bytes.
pub fn to_bytes(net: &Network, precision: ExportPrecision) -> Vec<u8> {
    let use_f64 = match precision {
        ExportPrecision::F32 => false,
        ExportPrecision::F64 => true,
        ExportPrecision::Auto => !net.is_f32_exact(),
    };
    let elem = if use_f64 {
        data_type::DOUBLE
    } else {
        data_type::FLOAT
    };
    let mut nodes = Vec::new();
    let mut inits = Vec::new();
    let mut cur = "input".to_string();
    let last = net.layers.len() - 1;
    for (k, layer) in net.layers.iter().enumerate() {
        let (wn, bn) = (format!("layer{k}.weight"), format!("layer{k}.bias"));
        inits.push(tensor(
            &wn,
            &[layer.outputs, layer.inputs],
            &layer.w,
            use_f64,
        ));
        inits.push(tensor(&bn, &[layer.outputs], &layer.b, use_f64));
        let gemm_out = if k == last && !layer.relu {
            "output".to_string()
        } else {
            format!("layer{k}.gemm")
        };
        nodes.push(NodeProto {
            input: vec![cur.clone(), wn, bn],
            output: vec![gemm_out.clone()],
            name: format!("Gemm_{k}"),
            op_type: "Gemm".into(),
            attribute: vec![AttributeProto {
                name: "transB".into(),
                r#type: attribute_type::INT,
                i: 1,
                ..Default::default()
            }],
            ..Default::default()
        });
        cur = gemm_out;
        if layer.relu {
            let relu_out = if k == last {
                "output".to_string()
            } else {
                format!("layer{k}.relu")
            };
            nodes.push(NodeProto {
                input: vec![cur.clone()],
                output: vec![relu_out.clone()],
                name: format!("Relu_{k}"),
                op_type: "Relu".into(),
                ..Default::default()
            });
            cur = relu_out;
        }
    }
    let model = ModelProto {
        ir_version: 8,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
        producer_name: "dlguard".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        graph: Some(GraphProto {
            node: nodes,
            name: "network".into(),
            initializer: inits,
            input: vec![value_info("input", net.input_dim(), elem)],
            output: vec![value_info("output", net.output_dim(), elem)],
            ..Default::default()
        }),
        ..Default::default()
    };
    model.encode_to_vec()
}

/// Writes the network to an ONNX file.
pub fn save(
    net: &Network,
    path: &std::path::Path,
    precision: ExportPrecision,
) -> std::io::Result<()> {
    std::fs::write(path, to_bytes(net, precision))
}
