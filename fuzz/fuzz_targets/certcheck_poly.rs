//! Fuzz target: the certificate checker on arbitrary bodies for a polynomial (NCubeV) property,
//! never panics and never accepts. The property is false everywhere (every input of the box is
//! unsafe: the network's output never reaches 1000), so no certificate of it can be valid; the
//! header's hashes and length match the fuzzed body, so the fuzzer reaches the cover tree.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

const FORMULA: &str = "(-1 <= a & a <= 1 & a*a <= 1) -> o >= 1000";
const FIXED: &str = "";
const MAPPING: &str = "\"a\" => (Input,1),\n\"o\" => (Output,1)\n";

/// A 1-2-1 ReLU network.
fn onnx() -> &'static Vec<u8> {
    static ONNX: OnceLock<Vec<u8>> = OnceLock::new();
    ONNX.get_or_init(|| {
        let l1 = nn::Layer::from_f64(1, 2, vec![1.0, -1.0], vec![0.0, 0.5], true).unwrap();
        let l2 = nn::Layer::from_f64(2, 1, vec![1.0, 1.0], vec![-0.25], false).unwrap();
        let net = nn::Network::new(vec![l1, l2]).unwrap();
        nn::onnx::to_bytes(&net, nn::onnx::ExportPrecision::F32)
    })
}

fn hex(b: &[u8]) -> String {
    format!("{:016x}", certcheck::fnv64(b))
}

fuzz_target!(|body: &[u8]| {
    let onnx = onnx();
    let prop = certcheck::Property::Ncubev {
        formula: FORMULA,
        fixed: FIXED,
        mapping: MAPPING,
    };
    let header = format!(
        "{{\"format\":\"dlguard-certificate\",\"version\":1,\"verdict\":\"unsat\",\
         \"network\":{{\"inputs\":1,\"layers\":[[2,true],[1,false]],\"fnv64\":\"{}\"}},\
         \"spec\":{{\"fnv64\":\"{}\"}},\"body\":{{\"bytes\":{},\"fnv64\":\"{}\"}}}}\n",
        hex(onnx),
        hex(&prop.bytes()),
        body.len(),
        hex(body)
    );
    let mut cert = header.into_bytes();
    cert.extend_from_slice(body);
    let opts = certcheck::Options {
        float_tier: true,
        threads: 1,
    };
    assert!(
        certcheck::check_property(onnx, prop, &cert, &opts).is_err(),
        "a certificate of a false property was accepted"
    );
});
