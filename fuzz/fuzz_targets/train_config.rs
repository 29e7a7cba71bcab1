//! Fuzz target: training configurations (TOML) parse and validate, or fail with a located
//! error, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(d) = rl::TrainConfig::parse("fuzz.toml", src) {
        assert!(d.span.end <= src.len());
        let _ = d.render();
    }
});
