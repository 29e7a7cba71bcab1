//! `verify` and `prove` from Python: a request answered with exactly the JSON object that
//! `dlguard verify --json` / `dlguard prove --json` print for the same files and settings (the
//! object is assembled by `nnv::report` and `prover::EntryReport`, which the command line uses
//! too), plus the regions a run found (what `--regions` would write, one JSON object each).
//!
//! The requests accept the command line's options that do not write files; the same checks
//! refuse the same input with the command line's message (without its `error: ` prefix).

use crate::GlueError;
use nnv::poly::{PolyOptions, PolyProgress, PolyRegion};
use nnv::report::PropertyError;
use nnv::{Mode, Options, Progress, Region};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

/// The property of a verify request.
pub enum Property {
    /// `--vnnlib PROP.vnnlib`.
    VnnLib(PathBuf),
    /// `--spec FORMULA [--fixed FIXED] --mapping MAPPING` (NCubeV files).
    Ncubev {
        spec: PathBuf,
        fixed: Option<PathBuf>,
        mapping: PathBuf,
    },
}

/// `dlguard verify` without the file-writing options.
pub struct VerifyRequest {
    pub net: PathBuf,
    pub property: Property,
    pub all_regions: bool,
    /// `--timeout` (seconds).
    pub timeout: f64,
    /// `--threads` (0: one per core).
    pub threads: usize,
    /// `--scores`.
    pub scores: bool,
    /// `--setting NAME=VALUE,...`.
    pub setting: Option<String>,
    /// `--smt-timeout` (seconds; polynomial properties).
    pub smt_timeout: f64,
    /// `--max-gap` (polynomial properties).
    pub max_gap: f64,
    /// `--no-smt`.
    pub no_smt: bool,
    /// `--shard K/N` (polynomial properties): the answer's JSON then has the part's `shard`
    /// object, for [`merge`].
    pub shard: Option<String>,
}

impl VerifyRequest {
    /// The command line's defaults for everything but the files.
    pub fn new(net: PathBuf, property: Property) -> Self {
        VerifyRequest {
            net,
            property,
            all_regions: false,
            timeout: 3600.0,
            threads: 0,
            scores: false,
            setting: None,
            smt_timeout: 10.0,
            max_gap: 0.02,
            no_smt: false,
            shard: None,
        }
    }
}

/// A finished request: the command line's JSON, the regions, and the exit status the command
/// line would end with (0 holds, 1 counterexample, 3 undecided).
pub struct Answer {
    pub json: Value,
    pub regions: Vec<Value>,
    pub exit_code: i32,
}

/// The largest time limit the command line accepts (`cmd::MAX_SECONDS`).
pub const MAX_SECONDS: f64 = 1e6;

/// A time limit as the command line checks it (`--timeout 0` is refused: solvers read it as
/// "no limit").
pub fn seconds(flag: &str, v: f64) -> Result<Duration, GlueError> {
    if v.is_finite() && v > 0.0 && v <= MAX_SECONDS {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err(GlueError::value(format!(
            "{flag} {v}: need a number of seconds in (0, {MAX_SECONDS:e}]"
        )))
    }
}

fn read(path: &Path) -> Result<String, GlueError> {
    std::fs::read_to_string(path)
        .map_err(|e| GlueError::value(format!("cannot read {}: {e}", path.display())))
}

fn network(req: &VerifyRequest) -> Result<nn::Network, GlueError> {
    network_and_bytes(req).map(|(net, _)| net)
}

/// The network and the file's bytes (a shard's fingerprint hashes them).
fn network_and_bytes(req: &VerifyRequest) -> Result<(nn::Network, Vec<u8>), GlueError> {
    let bytes = std::fs::read(&req.net).map_err(|source| {
        let e = nn::onnx::OnnxError::Io {
            path: req.net.display().to_string(),
            source,
        };
        GlueError::value(format!("{}: {e}", req.net.display()))
    })?;
    let net = nn::onnx::from_bytes(&bytes)
        .map_err(|e| GlueError::value(format!("{}: {e}", req.net.display())))?;
    if let Some(why) = nnv::report::argmax_refusal(&net, &req.net.display().to_string(), req.scores)
    {
        return Err(GlueError::value(why));
    }
    Ok((net, bytes))
}

/// Runs the request (in the calling thread and the verifier's workers).
pub fn verify(req: &VerifyRequest) -> Result<Answer, GlueError> {
    let poly = matches!(req.property, Property::Ncubev { .. });
    // The package records no certificates.
    let mut settings = nnv::report::default_settings(poly, false);
    if let Some(s) = &req.setting {
        settings
            .apply_overrides(s)
            .map_err(|e| GlueError::value(format!("--setting: {e}")))?;
    }
    let timeout = Some(seconds("--timeout", req.timeout)?);
    let shard = nnv::shard::Shard::parse_flag(req.shard.as_deref()).map_err(GlueError::value)?;
    match &req.property {
        Property::VnnLib(_) if shard.is_some() => Err(GlueError::value(
            "--shard: sharding is implemented for polynomial properties (--spec, --spec-kyx); a VNN-LIB run is one part",
        )),
        Property::VnnLib(path) => {
            let net = network(req)?;
            let text = read(path)?;
            let spec = nnv::vnnlib::parse(&path.display().to_string(), &text)?;
            let options = Options {
                mode: if req.all_regions {
                    Mode::AllRegions
                } else {
                    Mode::FirstCounterexample
                },
                threads: req.threads,
                timeout,
                settings,
                certificate: false,
            };
            let regions: Mutex<Vec<Value>> = Mutex::new(Vec::new());
            let on_region = |r: Region| {
                let v = serde_json::to_value(&r).expect("regions serialise");
                regions.lock().expect("lock").push(v);
            };
            let outcome = nnv::verify(
                &net,
                &spec,
                &options,
                &nnv::simplex::DenseSimplex,
                &Progress::default(),
                &on_region,
            )
            .map_err(|e| GlueError::value(e.to_string()))?;
            let json = nnv::report::outcome_json(&outcome, nnv::report::network_output(&net));
            Ok(Answer {
                exit_code: nnv::report::verdict_exit_code(
                    outcome.verdict.as_str(),
                    outcome.certified,
                ),
                json,
                regions: regions.into_inner().expect("lock"),
            })
        }
        Property::Ncubev {
            spec,
            fixed,
            mapping,
        } => {
            let formula_name = spec.display().to_string();
            let formula_text = read(spec)?;
            let fixed_text = fixed.as_deref().map(read).transpose()?;
            let fixed_name = fixed.as_ref().map(|p| p.display().to_string());
            let mapping_text = read(mapping)?;
            let property = nnv::report::ncubev_property(
                (&formula_name, &formula_text),
                fixed_name.as_deref().zip(fixed_text.as_deref()),
                (&mapping.display().to_string(), &mapping_text),
            )
            .map_err(|e| match e {
                PropertyError::Parse(d) => GlueError::from(d),
                PropertyError::Unsupported(why) => GlueError::value(why),
            })?;
            let poly = property.spec;
            let (net, onnx) = network_and_bytes(req)?;
            let smt_timeout = seconds("--smt-timeout", req.smt_timeout)?;
            let max_gap = nnv::report::check_max_gap(req.max_gap).map_err(GlueError::value)?;
            let opts = PolyOptions {
                threads: req.threads,
                timeout,
                smt_timeout,
                max_gap,
                settings,
                no_smt: req.no_smt,
                certificate: false,
                shard,
                ..PolyOptions::default()
            };
            let regions: Mutex<Vec<Value>> = Mutex::new(Vec::new());
            // Refuted leaves hold no counterexample: counted, not returned (as `--regions`).
            let on_region = |r: &PolyRegion| {
                if r.status != nnv::poly::Status::Refuted {
                    let v = serde_json::to_value(r).expect("regions serialise");
                    regions.lock().expect("lock").push(v);
                }
            };
            let outcome = nnv::poly::verify_poly(
                &net,
                &poly,
                &opts,
                &nnv::simplex::DenseSimplex,
                &PolyProgress::default(),
                &on_region,
            )
            .map_err(|e| GlueError::value(e.to_string()))?;
            let mut json =
                nnv::report::poly_outcome_json(&outcome, nnv::report::network_output(&net));
            if let Some(p) = &outcome.shard {
                // The command line's fingerprint (its default `--lp dense`), so that parts of
                // either merge together.
                let fp = nnv::merge::poly_fingerprint(&onnx, &property.bytes, &opts, "Dense", req.scores);
                json["shard"] = nnv::merge::part_json(p, &fp, &nnv::merge::PartFiles::default());
            }
            Ok(Answer {
                exit_code: nnv::report::verdict_exit_code(&outcome.verdict, outcome.certified),
                json,
                regions: regions.into_inner().expect("lock"),
            })
        }
    }
}

/// The merge of parts answered in memory: the merged JSON, the regions (JSON texts) in
/// canonical order, and the exit status.
pub struct Merged {
    pub json: Value,
    pub regions: Vec<String>,
    pub exit_code: i32,
}

/// `dlguard merge` for parts answered in memory: each part's JSON (with its `shard` object) and
/// its regions as JSON texts, which are only read for their sort key and kept as they are (a
/// number read and written again by serde_json may move by an ulp). The regions of a part must
/// be as many as its certain and uncertain regions (what `--regions` writes).
pub fn merge(parts: &[(Value, Vec<String>)]) -> Result<Merged, GlueError> {
    use nnv::merge as m;
    let err = |e: m::MergeError| GlueError::value(format!("merge: {e}"));
    let mut read = Vec::new();
    let mut lines = Vec::new();
    for (i, (json, regions)) in parts.iter().enumerate() {
        let name = format!("part {i}");
        let part = m::Part::read(&name, json.clone()).map_err(err)?;
        let r = &json["regions"];
        let want = r["certain"].as_u64().unwrap_or(0) + r["uncertain"].as_u64().unwrap_or(0);
        if want != regions.len() as u64 {
            return Err(GlueError::value(format!(
                "merge: {name} (shard {}): {} regions, but its summary counts {want}",
                part.shard,
                regions.len()
            )));
        }
        read.push(part);
        lines.extend(regions.iter().cloned());
    }
    let set = m::complete_set(read).map_err(err)?;
    let json = m::merge_summaries(&set).map_err(err)?;
    let regions = m::canonical_regions(lines, "regions").map_err(err)?;
    let verdict = json["verdict"].as_str().unwrap_or("unknown").to_string();
    let certified = json["certified"].as_bool().unwrap_or(false);
    Ok(Merged {
        exit_code: nnv::report::verdict_exit_code(&verdict, certified),
        json,
        regions,
    })
}

/// [`merge`] of the parts as texts: each part's JSON and its regions as one JSON list; the
/// answer's regions as one JSON list again.
pub fn merge_texts(parts: &[(String, String)]) -> Result<(String, String, i32), GlueError> {
    let mut read = Vec::new();
    for (i, (json, regions)) in parts.iter().enumerate() {
        let bad = |what: &str, e: serde_json::Error| {
            GlueError::value(format!("merge: part {i}: {what} is not JSON: {e}"))
        };
        let list: Vec<&serde_json::value::RawValue> =
            serde_json::from_str(regions).map_err(|e| bad("the regions list", e))?;
        let json: Value = serde_json::from_str(json).map_err(|e| bad("the summary", e))?;
        read.push((json, list.iter().map(|r| r.get().to_string()).collect()));
    }
    let m = merge(&read)?;
    Ok((
        m.json.to_string(),
        format!("[{}]", m.regions.join(",")),
        m.exit_code,
    ))
}

/// `dlguard prove FILE [--entry NAME]... [--timeout S] --json`: the model (a `.kyx` file, or
/// the bundled model when `path` is `None`), all entries or the named ones, modal lemmas
/// reused across entries as the command line does by default.
pub fn prove(path: Option<&Path>, entries: &[String], timeout: f64) -> Result<Answer, GlueError> {
    let timeout = seconds("--timeout", timeout)?;
    let (file, src) = match path {
        Some(p) => (p.display().to_string(), read(p)?),
        None => (
            shield::model::BUNDLED_MODEL_NAME.to_string(),
            shield::model::BUNDLED_MODEL.to_string(),
        ),
    };
    let archive = logic::archive::read_archive(&file, &src, logic::archive::Syntax::Auto)?;
    for name in entries {
        if !archive.entries.iter().any(|e| &e.name == name) {
            let names: Vec<&str> = archive.entries.iter().map(|e| e.name.as_str()).collect();
            return Err(GlueError::value(format!(
                "{file}: no entry named {name:?} (entries: {})",
                names.join(", ")
            )));
        }
    }
    let lemmas = std::sync::Arc::new(prover::LemmaStore::new());
    let mut reports = Vec::new();
    let (mut all_proved, mut internal, mut not_proved) = (true, false, false);
    for e in archive
        .entries
        .iter()
        .filter(|e| entries.is_empty() || entries.contains(&e.name))
    {
        let opts = prover::ProveOptions {
            timeout,
            lemmas: Some(lemmas.clone()),
            ..Default::default()
        };
        let r = prover::prove_entry(e, &opts).map_err(GlueError::value)?;
        all_proved &= r.status == prover::Status::Proved;
        internal |= r.status == prover::Status::InternalError;
        not_proved |= r.status == prover::Status::NotProved;
        reports.push(r);
    }
    let exit_code = if internal {
        3
    } else if all_proved {
        0
    } else if not_proved {
        1
    } else {
        3
    };
    Ok(Answer {
        json: serde_json::json!({ "entries": reports }),
        regions: Vec::new(),
        exit_code,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    #[test]
    fn limits_and_missing_files_are_the_command_lines_errors() {
        let e = seconds("--timeout", 0.0).unwrap_err();
        assert_eq!(
            e.message,
            "--timeout 0: need a number of seconds in (0, 1e6]"
        );
        let req = VerifyRequest::new(
            "/nonexistent.onnx".into(),
            Property::VnnLib("/nonexistent.vnnlib".into()),
        );
        let e = verify(&req).err().unwrap();
        assert!(
            e.message.starts_with("/nonexistent.onnx: "),
            "{}",
            e.message
        );
        let e = prove(None, &["no such entry".into()], 30.0).err().unwrap();
        assert!(
            e.message.contains("no entry named \"no such entry\""),
            "{}",
            e.message
        );
    }

    /// VNN-COMP's small test networks (`../shared/vnncomp/test`) answer with the command
    /// line's fields: `unsat` (exit 0) and `sat` with a region (exit 1).
    #[test]
    fn verify_answers_with_the_json_fields() {
        let dir = repo().join("../shared/vnncomp/test");
        if !dir.join("test_small.onnx").exists() {
            eprintln!("SKIP: {} is absent", dir.display());
            return;
        }
        let small = VerifyRequest::new(
            dir.join("test_small.onnx"),
            Property::VnnLib(dir.join("test_small.vnnlib")),
        );
        let a = verify(&small).unwrap();
        for k in [
            "verdict",
            "time_s",
            "branches",
            "lps",
            "regions",
            "counterexample",
            "network_output",
            "certified",
        ] {
            assert!(a.json.get(k).is_some(), "{k}: {}", a.json);
        }
        assert_eq!(
            (a.json["verdict"].as_str(), a.exit_code),
            (Some("unsat"), 0)
        );
        let mut sat = VerifyRequest::new(
            dir.join("test_sat.onnx"),
            Property::VnnLib(dir.join("test_prop.vnnlib")),
        );
        sat.all_regions = true;
        sat.timeout = 2.0;
        let a = verify(&sat).unwrap();
        // Cut by the limit: `sat` once a certain region is found, else `unknown`.
        assert!(matches!(a.exit_code, 1 | 3), "{}", a.json);
        assert!(!a.regions.is_empty());
        assert!(a.regions[0].get("witness_input").is_some());
    }
}
