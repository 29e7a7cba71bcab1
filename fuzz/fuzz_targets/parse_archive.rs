//! Fuzz target: the archive parser, sort check and expansion must return (Ok or a located
//! error) on any input, never panic, and printing a parsed archive must parse back equal.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(d) = logic::archive::parse_archive_legacy("fuzz.kyx", src) {
        assert!(d.span.end <= src.len());
    }
    match logic::parse_archive("fuzz.kyx", src) {
        Ok(a) => {
            for e in &a.entries {
                let _ = e.expanded_problem();
            }
            let printed = logic::printer::print_archive(&a);
            let back = logic::parse_archive("printed.kyx", &printed)
                .unwrap_or_else(|e| panic!("reprint does not parse: {}\n{printed}", e.render()));
            assert_eq!(back, a, "reprint differs:\n{printed}");
        }
        Err(d) => {
            assert!(d.span.end <= src.len());
            let _ = d.render();
        }
    }
});
