//! Fuzz target: the certificate checker on arbitrary certificate bodies, never panics and never
//! accepts. The property is false (every input of the box is unsafe), so no certificate of it can
//! be valid; the target writes a header whose hashes and length match the fuzzed body, so that
//! the fuzzer reaches the checks of the proof tree instead of stopping at the hash.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

/// A 1-2-1 ReLU network and a false property over it.
fn files() -> &'static (Vec<u8>, String) {
    static FILES: OnceLock<(Vec<u8>, String)> = OnceLock::new();
    FILES.get_or_init(|| {
        let l1 = nn::Layer::from_f64(1, 2, vec![1.0, -1.0], vec![0.0, 0.5], true).unwrap();
        let l2 = nn::Layer::from_f64(2, 1, vec![1.0, 1.0], vec![-0.25], false).unwrap();
        let net = nn::Network::new(vec![l1, l2]).unwrap();
        let onnx = nn::onnx::to_bytes(&net, nn::onnx::ExportPrecision::F32);
        let spec = "(declare-const X_0 Real)\n(declare-const Y_0 Real)\n\
                    (assert (>= X_0 -1))\n(assert (<= X_0 1))\n(assert (<= Y_0 100))\n"
            .to_string();
        (onnx, spec)
    })
}

fn hex(b: &[u8]) -> String {
    format!("{:016x}", certcheck::fnv64(b))
}

fuzz_target!(|body: &[u8]| {
    let (onnx, spec) = files();
    let header = format!(
        "{{\"format\":\"dlguard-certificate\",\"version\":1,\"verdict\":\"unsat\",\
         \"network\":{{\"inputs\":1,\"layers\":[[2,true],[1,false]],\"fnv64\":\"{}\"}},\
         \"spec\":{{\"fnv64\":\"{}\"}},\"body\":{{\"bytes\":{},\"fnv64\":\"{}\"}}}}\n",
        hex(onnx),
        hex(spec.as_bytes()),
        body.len(),
        hex(body)
    );
    let mut cert = header.into_bytes();
    cert.extend_from_slice(body);
    assert!(
        certcheck::check(onnx, spec, &cert).is_err(),
        "a certificate of a false property was accepted"
    );
});
