//! Fuzz target: VNN-LIB properties parse to a spec or a located error, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(d) = nnv::vnnlib::parse("fuzz.vnnlib", src) {
        assert!(d.span.end <= src.len());
        let _ = d.render();
    }
});
