//! Fuzz target: ONNX bytes load to a network or an error, never panic; a loaded network
//! evaluates without panicking on a zero input.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(net) = nn::onnx::from_bytes(data) {
        let x = vec![0.0; net.input_dim()];
        let _ = net.forward_f64(&x);
    }
});
