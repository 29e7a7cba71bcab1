//! Regions files, JSON summaries and shard parts are read back with `serde_json` (replay, `dlguard
//! merge`, the Python package's in-memory merge). serde_json's default float parser is best
//! effort: about one in five shortest representations of random doubles comes back one ULP off
//! (`408411.11634904717` reads as `408411.1163490472`). The workspace therefore enables its
//! `float_roundtrip` feature; this test fails without it.

fn xorshift(s: &mut u64) -> u64 {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    *s
}

#[test]
fn json_floats_read_back_bit_for_bit() {
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut checked = 0;
    while checked < 200_000 {
        let r = xorshift(&mut s);
        // Every bit pattern half of the time, values of a simulator's or a region's scale
        // (positions, speeds, coefficients) the other half.
        let x = if checked % 2 == 0 {
            f64::from_bits(r)
        } else {
            (r % 2_000_000_011) as f64 / 997.0 - 1000.0
        };
        if !x.is_finite() {
            continue;
        }
        let text = serde_json::to_string(&x).expect("a finite double serialises");
        let back: f64 = serde_json::from_str(&text).expect("and parses");
        assert_eq!(back.to_bits(), x.to_bits(), "{text} read back as {back:?}");
        let in_array: Vec<f64> = serde_json::from_str(&format!("[{text}]")).expect("array");
        assert_eq!(in_array[0].to_bits(), x.to_bits(), "[{text}]");
        checked += 1;
    }
}
