//! Fuzz target: a line of a regions file is checked to a region or an error, never a panic
//! (against a small fixed 25-4-3 ReLU network, so that pattern checks run too).
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn net() -> &'static nn::Network {
    static NET: OnceLock<nn::Network> = OnceLock::new();
    NET.get_or_init(|| {
        let w1: Vec<f64> = (0..100).map(|i| ((i * 7 % 11) as f64 - 5.0) / 8.0).collect();
        let l1 = nn::Layer::from_f64(25, 4, w1, vec![0.1, -0.2, 0.0, 0.3], true).unwrap();
        let l2 = nn::Layer::from_f64(4, 3, vec![0.5; 12], vec![0.0; 3], false).unwrap();
        nn::Network::new(vec![l1, l2]).unwrap()
    })
}

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = replay::input::check_line(net(), 1, text);
    }
});
