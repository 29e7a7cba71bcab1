//! Fuzz target: NCubeV specifications. The input is split at the first two NUL bytes into a
//! formula, a fixed and a mapping file; loading returns a spec or a located error (span inside
//! the file it names), never panics.
#![no_main]

use libfuzzer_sys::fuzz_target;
use logic::ncubev::{Source, Spec};

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    let mut parts = src.splitn(3, '\0');
    let formula = parts.next().unwrap_or("");
    let fixed = parts.next().unwrap_or("");
    let mapping = parts.next().unwrap_or("\"x\" => (Input, 1),\n\"y\" => (Output, 1)\n");
    let r = Spec::load(
        Source { name: "formula", text: formula },
        Source { name: "fixed", text: fixed },
        Source { name: "mapping", text: mapping },
    );
    if let Err(d) = r {
        let text = match d.file.as_str() {
            "formula" => formula,
            "fixed" => fixed,
            _ => mapping,
        };
        assert!(d.span.end <= text.len(), "span outside {}", d.file);
        let _ = d.render();
    }
});
