//! Reading a regions file: every line is parsed and checked against the network and the
//! simulator's seeding domain before anything is replayed, so that a file from another network
//! or specification, or a damaged line, is an error naming its line and never a silent skip.

use highway::env::validate_observation_seed;
use logic::Rational;
use nn::Network;
use nnv::region::{RecordStatus, RegionRecord};

/// A bad line of the regions file (1-based line number).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct InputError {
    pub line: usize,
    pub message: String,
}

/// A certain region, checked and ready to replay.
#[derive(Clone, Debug)]
pub struct CheckedRegion {
    /// 1-based line of the regions file.
    pub line: usize,
    pub record: RegionRecord,
    /// The exact witness (network inputs).
    pub witness: Vec<Rational>,
    /// The witness rounded to the nearest `f64`: the observation the scene is seeded from
    /// (the artifact seeds from the Float32 point; presence, `y` and `vy` are integers, so they
    /// stay exact).
    pub seed_observation: [f64; 25],
}

/// What a line of the file asks for.
#[derive(Clone, Debug)]
pub enum Line {
    Replay(Box<CheckedRegion>),
    /// Not certain: no exact witness to replay (counted by status in the summary).
    Skip(RecordStatus),
}

/// Parses and checks line `line` (1-based): JSON of a region record; dimensions against the
/// network (25 inputs, the outputs, every layer of the activation pattern); for certain regions,
/// an exact witness that is a valid observation seed, whose exact activation pattern on this
/// network is the region's, and which satisfies the region's rows (up to the rounding of the
/// rows to `f64`, since a file that fails this comes from elsewhere; this is a consistency check
/// of the file, not a safety decision).
pub fn check_line(net: &Network, line: usize, text: &str) -> Result<Line, InputError> {
    let err = |message: String| InputError { line, message };
    if text.trim().is_empty() {
        return Err(err("empty line (every line must be one region)".into()));
    }
    let record: RegionRecord = serde_json::from_str(text).map_err(|e| {
        err(format!(
            "not a region record ({e}){}",
            if e.is_eof() { ": truncated line?" } else { "" }
        ))
    })?;
    let n = net.input_dim();
    if n != 25 {
        return Err(err(format!(
            "the network has {n} inputs; the simulator's observation has 25"
        )));
    }
    if record.a.len() != record.b.len() {
        return Err(err(format!(
            "A has {} rows but b has {}",
            record.a.len(),
            record.b.len()
        )));
    }
    if let Some((i, row)) = record.a.iter().enumerate().find(|(_, r)| r.len() != n) {
        return Err(err(format!(
            "row {i} of A has {} columns, the network {n} inputs: regions of another network?",
            row.len()
        )));
    }
    if record.m.len() != net.output_dim() || record.m.iter().any(|r| r.len() != n) {
        return Err(err(format!(
            "M is {}x{}, the network maps {n} inputs to {} outputs: regions of another network?",
            record.m.len(),
            record.m.first().map_or(0, Vec::len),
            net.output_dim()
        )));
    }
    let relu_layers: Vec<usize> = net
        .layers
        .iter()
        .map(|l| if l.relu { l.outputs } else { 0 })
        .collect();
    let fits = record.pattern.len() <= relu_layers.len()
        && record
            .pattern
            .iter()
            .zip(&relu_layers)
            .all(|(p, &k)| p.len() == k)
        && relu_layers[record.pattern.len()..].iter().all(|&k| k == 0);
    if !fits {
        return Err(err(format!(
            "the activation pattern has layers of {:?} neurons, the network {:?}: regions of another network?",
            record.pattern.iter().map(Vec::len).collect::<Vec<_>>(),
            relu_layers
        )));
    }
    if record.status != RecordStatus::Certain {
        return Ok(Line::Skip(record.status));
    }
    let exact = record
        .witness_input_exact
        .as_ref()
        .ok_or_else(|| err("a certain region without witness_input_exact".into()))?;
    if exact.len() != n {
        return Err(err(format!(
            "the witness has {} values, the network {n} inputs",
            exact.len()
        )));
    }
    let mut witness = Vec::with_capacity(n);
    for (i, s) in exact.iter().enumerate() {
        let r = logic::decimal::parse_fraction(s).map_err(|e| {
            let shown: String = s.chars().take(40).collect();
            err(format!(
                "witness value {i} `{shown}`: {e} (expected a rational p/q)"
            ))
        })?;
        witness.push(r);
    }
    let mut seed_observation = [0.0; 25];
    for (o, r) in seed_observation.iter_mut().zip(&witness) {
        *o = nnv::region::to_f64(r);
    }
    validate_observation_seed(&seed_observation).map_err(|e| {
        err(format!(
            "the witness is outside the observation space the simulator seeds ({e}): regions of another specification?"
        ))
    })?;
    let inside = nnv::exact::in_pattern_region(net, &record.pattern, &witness)
        .map_err(|e| err(format!("{e}")))?;
    if !inside {
        return Err(err(
            "the witness's exact activation pattern on this network is not the region's: regions of another network?".into(),
        ));
    }
    if let Some(i) = (0..record.a.len())
        .find(|&i| !row_holds_loosely(&record.a[i], record.b[i], &seed_observation))
    {
        return Err(err(format!(
            "the witness violates row {i} of its region's polytope A x <= b: a damaged line?"
        )));
    }
    Ok(Line::Replay(Box::new(CheckedRegion {
        line,
        record,
        witness,
        seed_observation,
    })))
}

/// `a·x <= b` up to a relative tolerance for the rows' own rounding to `f64` (a file check only).
fn row_holds_loosely(a: &[f64], b: f64, x: &[f64]) -> bool {
    let (s, mag) = a
        .iter()
        .zip(x)
        .fold((0.0, 0.0), |(s, m), (p, q)| (s + p * q, m + (p * q).abs()));
    s <= b + 1e-9 * (1.0 + b.abs() + mag)
}
