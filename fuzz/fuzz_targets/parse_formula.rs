//! Fuzz target: formulas parse or fail with a located error; parsed formulas print and parse
//! back to the same tree.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    match logic::parse_formula(src) {
        Ok(f) => {
            let printed = logic::printer::print_formula(&f);
            let back = logic::parse_formula(&printed)
                .unwrap_or_else(|e| panic!("reprint does not parse: {}\n{printed}", e.render()));
            assert_eq!(back, f, "reprint differs:\n{printed}");
        }
        Err(d) => {
            assert!(d.span.end <= src.len());
            let _ = d.render();
        }
    }
});
