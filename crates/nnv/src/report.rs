//! What every front end (the `dlguard verify` command, the Python package) reports about a
//! verification run: the JSON object of `verify --json` (`docs/json.md`), what the property's
//! outputs refer to, the refusal of a graph that ends in ArgMax, and the exit status of a
//! verdict. One definition, so that the command line and the Python binding cannot disagree.
//! Not for running the search (`verify`, `poly::verify_poly`) nor for certificates (`cert`).

use crate::poly::PolyOutcome;
use crate::{Outcome, Verdict};
use serde_json::{json, Value};

/// The search settings a run starts from, before `--setting` overrides: polynomial properties
/// start from `exact_leaves=false` (their exact decisions refute thin leaves anyway).
pub fn default_settings(poly: bool) -> crate::Settings {
    crate::Settings {
        exact_leaves: !poly,
        ..crate::Settings::default()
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
