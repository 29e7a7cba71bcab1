//! ONNX import and export through a hand-declared protobuf subset ([`proto`]).

mod export;
mod import;
pub mod proto;

pub use export::{save, to_bytes, ExportPrecision};
pub use import::{from_bytes, load};

/// Errors reading an ONNX model. Messages name the node and op where one is involved.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("not a valid ONNX protobuf: {0}")]
    Decode(String),
    #[error("node {node} (op {op}): {reason}")]
    Node {
        node: String,
        op: String,
        reason: String,
    },
    #[error("ONNX graph: {0}")]
    Graph(String),
}
