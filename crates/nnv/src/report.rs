//! What every front end (the `dlguard verify` command, the Python package) reports about a
//! verification run: the JSON object of `verify --json` (`docs/json.md`), what the property's
//! outputs refer to, the refusal of a graph that ends in ArgMax, and the exit status of a
//! verdict, the reading of an NCubeV property's three files and the check of `--max-gap`. One
//! definition, so that the command line and the Python binding cannot disagree.
//! Not for running the search (`verify`, `poly::verify_poly`) nor for certificates (`cert`).

use crate::poly::{PolyOutcome, PolySpec};
use crate::{Outcome, Verdict};
use logic::ncubev::{Source, Spec, Warning};
use serde_json::{json, Value};

/// The search settings a run starts from, before `--setting` overrides: polynomial properties
/// start from `exact_leaves=false` (their exact decisions refute thin leaves anyway), unless a
/// `certificate` is recorded. A certificate is a proof, and only a refutation in the engine goes
/// into it, so a safe verdict's certificate then has no open region.
pub fn default_settings(poly: bool, certificate: bool) -> crate::Settings {
    crate::Settings {
        exact_leaves: !poly || certificate,
        ..crate::Settings::default()
    }
}

/// An NCubeV property read from its three files' texts (see [`ncubev_property`]).
pub struct NcubevProperty {
    pub spec: PolySpec,
    /// The reader's warnings (the command line prints them).
    pub warnings: Vec<Warning>,
    /// The bytes a certificate hashes: formula, fixed and mapping texts, NUL-separated.
    pub bytes: Vec<u8>,
}

/// Why an NCubeV property was refused.
#[derive(Debug)]
pub enum PropertyError {
    /// A located error in one of the files.
    Parse(logic::Diagnostic),
    /// Outside the polynomial fragment, as `FORMULA: why`.
    Unsupported(String),
}

/// The polynomial specification of NCubeV files given as `(name, text)`; without a fixed file
/// its name is `(no --fixed)` and its text empty.
pub fn ncubev_property(
    formula: (&str, &str),
    fixed: Option<(&str, &str)>,
    mapping: (&str, &str),
) -> Result<NcubevProperty, PropertyError> {
    let (fixed_name, fixed_text) = fixed.unwrap_or(("(no --fixed)", ""));
    let spec = Spec::load(
        Source {
            name: formula.0,
            text: formula.1,
        },
        Source {
            name: fixed_name,
            text: fixed_text,
        },
        Source {
            name: mapping.0,
            text: mapping.1,
        },
    )
    .map_err(PropertyError::Parse)?;
    let poly = PolySpec::from_ncubev(&spec)
        .map_err(|e| PropertyError::Unsupported(format!("{}: {e}", formula.0)))?;
    let bytes = [
        formula.1.as_bytes(),
        fixed_text.as_bytes(),
        mapping.1.as_bytes(),
    ]
    .join(&0u8);
    Ok(NcubevProperty {
        spec: poly,
        warnings: spec.warnings,
        bytes,
    })
}

/// `--max-gap`: a positive finite fraction, else the message (without `error: `).
pub fn check_max_gap(max_gap: f64) -> Result<f64, String> {
    if max_gap.is_finite() && max_gap > 0.0 {
        Ok(max_gap)
    } else {
        Err(format!("--max-gap {max_gap}: need a fraction > 0"))
    }
}

/// What the property's outputs refer to: a graph's trailing ArgMax was stripped only when the
/// caller asked to verify the scores it ranks.
pub fn network_output(net: &nn::Network) -> &'static str {
    if net.argmax_stripped {
        "scores"
    } else {
        "outputs"
    }
}

/// Why a graph ending in ArgMax is refused unless the scores before it were asked for
/// (`--scores`, `scores=True`): its output is an action index. `name` names the network.
pub fn argmax_refusal(net: &nn::Network, name: &str, scores: bool) -> Option<String> {
    (net.argmax_stripped && !scores).then(|| {
        format!(
            "{name}: the graph ends in ArgMax, so its output is an action index, not the {} \
             scores the property's outputs would refer to; pass --scores to verify the property \
             against the scores that the ArgMax ranks",
            net.output_dim()
        )
    })
}

/// The exit status of a verdict, as for every verdict command: 0 when the property holds
/// (`unsat`/`safe`, certified), 1 when a counterexample was found (`sat`/`unsafe`; always exactly
/// checked), 3 when undecided, vacuous, or a "holds" without certificates (`certify=false`).
pub fn verdict_exit_code(verdict: &str, certified: bool) -> i32 {
    match verdict {
        "unsat" | "safe" if certified => 0,
        "sat" | "unsafe" => 1,
        _ => 3,
    }
}

/// The counterexample's exact input and output, each rounded to the nearest `f64`.
pub fn counterexample_f64(o: &Outcome) -> Option<(Vec<f64>, Vec<f64>)> {
    o.counterexample.as_ref().map(|c| {
        (
            c.input.iter().map(crate::region::to_f64).collect(),
            c.output.iter().map(crate::region::to_f64).collect(),
        )
    })
}

/// `verify --json` for a VNN-LIB (linear) property, without the `certificate` field (which
/// only the command line writes).
pub fn outcome_json(o: &Outcome, network_output: &str) -> Value {
    let cex = counterexample_f64(o);
    let mut obj = json!({
        "verdict": o.verdict.as_str(),
        "time_s": o.time_s,
        "branches": o.branches,
        "lps": o.lps,
        "regions": {"certain": o.regions_certain, "uncertain": o.regions_uncertain},
        "counterexample": cex.as_ref().map(|(x, y)| json!({"input": x, "output": y})),
        "network_output": network_output,
        "certified": o.certified,
    });
    if let Verdict::Unknown(reason) | Verdict::Vacuous(reason) = &o.verdict {
        obj["reason"] = Value::String(reason.clone());
    }
    obj
}

/// `verify --json` for a polynomial property, without the `certificate` field.
pub fn poly_outcome_json(o: &PolyOutcome, network_output: &str) -> Value {
    let mut obj = json!({
        "verdict": o.verdict,
        "time_s": o.time_s,
        "regions": {
            "certain": o.certain,
            "uncertain": o.uncertain,
            "refuted": o.refuted,
            "patterns": o.patterns,
            "leaves": o.leaf_regions,
            "pieces": o.engine_pieces,
        },
        "time_breakdown": o.time_breakdown,
        "tiles": o.tiles,
        "cubes": o.cubes,
        "engine_disjuncts": o.engine_disjuncts,
        "engine_branches": o.engine_branches,
        "engine_lps": o.engine_lps,
        "smt_calls": o.smt_calls,
        "skeleton": o.skeleton,
        "network_output": network_output,
        "certified": o.certified,
    });
    if let Some(r) = &o.reason {
        obj["reason"] = Value::String(r.clone());
    }
    obj
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_gap_must_be_a_positive_finite_fraction() {
        assert_eq!(check_max_gap(0.02), Ok(0.02));
        for bad in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            let why = check_max_gap(bad).unwrap_err();
            assert_eq!(why, format!("--max-gap {bad}: need a fraction > 0"));
        }
    }

    #[test]
    fn ncubev_property_reads_the_three_texts_and_names_the_files() {
        let mapping = ("map.txt", "\"a\" => (Input,1),\n\"b\" => (Output,1)");
        let p = ncubev_property(("f", "0 <= a & a <= 1 & b <= 0"), None, mapping).unwrap();
        assert_eq!(p.spec.n_inputs(), 1);
        // The certificate's bytes: formula, (empty) fixed, mapping, NUL-separated.
        assert_eq!(
            p.bytes,
            [&b"0 <= a & a <= 1 & b <= 0"[..], b"", mapping.1.as_bytes()].join(&0u8)
        );
        // A parse error is located in the file it is in.
        match ncubev_property(("formula.txt", "0 <= a &"), None, mapping) {
            Err(PropertyError::Parse(d)) => assert_eq!(d.file, "formula.txt", "{d}"),
            other => panic!("expected a parse error, got {:?}", other.err()),
        }
        match ncubev_property(
            ("f", "0 <= a & a <= 1 & b <= 0"),
            Some(("fixed.txt", "\"c\"=>")),
            mapping,
        ) {
            Err(PropertyError::Parse(d)) => assert_eq!(d.file, "fixed.txt", "{d}"),
            other => panic!(
                "expected a parse error in the fixed file, got {:?}",
                other.err()
            ),
        }
    }
}
