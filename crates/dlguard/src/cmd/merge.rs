//! `dlguard merge OUT PARTS...`: the parts of a sharded `verify --shard K/N` run combined into
//! what one process writes (`nnv::merge` does the checking and combining; this module
//! reads and writes the files); likewise the parts of `replay --shard` and of a
//! `train --seeds ... --shard` sweep.
//!
//! `PARTS` are the parts' JSON summaries (`verify ... --shard K/N --json > part-K.json`); each
//! names its regions file and certificate, which are merged too: `OUT/summary.json`,
//! `OUT/regions.jsonl` (canonical order: by cube, then activation pattern) and
//! `OUT/certificate.cert` (`.cert.gz` when the parts' are gzip). Exit status: the merged
//! verdict's (0 safe, 1 unsafe, 3 unknown: an incomplete part), 2 for a set of parts that cannot
//! be merged (a part missing or given twice, parts of different runs, a damaged file).

use super::{read_file, CmdResult, Failure};
use nnv::merge::{self, MergeError, Part};
use std::io::{BufRead, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  for k in 0 1 2 3; do\n    dlguard verify --net NET.onnx --spec F --fixed X --mapping M --all-regions \\\n      --shard $k/4 --regions part-$k.jsonl --certificate part-$k.cert --json > part-$k.json &\n  done; wait\n  dlguard merge merged part-*.json     # merged/summary.json, regions.jsonl, certificate.cert\n\nExit status: 0 safe, 1 unsafe, 3 unknown (a part was cut by its limit, or undecided regions),\n2 a part missing or given twice, parts of different runs, or a bad file."
)]
pub struct Args {
    /// The output folder (created): summary.json, regions.jsonl, certificate.cert[.gz].
    #[arg(value_name = "OUT")]
    pub out: PathBuf,
    /// The parts' JSON summaries (`dlguard verify|replay|train ... --shard K/N --json`), in any
    /// order.
    #[arg(value_name = "PARTS", required = true)]
    pub parts: Vec<PathBuf>,
    /// Print the merged summary as JSON (else the verdict and the region counts).
    #[arg(long)]
    pub json: bool,
}

fn merge_failure(e: MergeError) -> Failure {
    Failure::input(format!("error: merge: {e}"))
}

/// A file a part names: as written (relative to the current folder), else relative to the
/// folder of the part's summary (parts copied back from other machines).
fn resolve(named: &str, summary: &Path) -> PathBuf {
    let p = PathBuf::from(named);
    if p.is_absolute() || p.exists() {
        return p;
    }
    match summary.parent() {
        Some(dir) => {
            let beside = dir.join(p.file_name().unwrap_or_default());
            if beside.exists() {
                beside
            } else {
                dir.join(&p)
            }
        }
        None => p,
    }
}

/// The file a part names under `key` (`regions.path` or `certificate`), if any.
fn named_file(part: &Part, summary: &Path, key: &str) -> Option<PathBuf> {
    let s = &part.summary["shard"];
    let v = if key == "regions" {
        &s["regions"]["path"]
    } else {
        &s[key]
    };
    v.as_str().map(|n| resolve(n, summary))
}

/// Either every part wrote the file or none did.
fn all_or_none(
    parts: &[Part],
    paths: &[PathBuf],
    key: &str,
) -> Result<Option<Vec<PathBuf>>, Failure> {
    let named: Vec<Option<PathBuf>> = parts
        .iter()
        .zip(paths)
        .map(|(p, s)| named_file(p, s, key))
        .collect();
    if named.iter().all(Option::is_none) {
        return Ok(None);
    }
    if let Some(i) = named.iter().position(Option::is_none) {
        if key == "certificate" && !parts[i].complete {
            // A part cut by its limit has no certificate (its proof trees are open), so neither
            // has the whole; the merged verdict is not `safe` either.
            eprintln!(
                "note: no merged certificate: shard {} ({}) was cut by its limit",
                parts[i].shard, parts[i].name
            );
            return Ok(None);
        }
        return Err(Failure::input(format!(
            "error: merge: {}: shard {} wrote no {key} file, but other parts did",
            parts[i].name, parts[i].shard
        )));
    }
    Ok(Some(named.into_iter().map(Option::unwrap).collect()))
}

pub fn run(args: Args) -> CmdResult {
    let mut parts = Vec::new();
    for path in &args.parts {
        let text = read_file(path)?;
        let name = path.display().to_string();
        let value: serde_json::Value = serde_json::from_str(text.trim()).map_err(|e| {
            Failure::input(format!(
                "error: merge: {name}:{}:{}: not a JSON summary: {e}",
                e.line(),
                e.column()
            ))
        })?;
        parts.push((
            path.clone(),
            Part::read(&name, value).map_err(merge_failure)?,
        ));
    }
    // The set is checked (and put in shard order) before any file is written.
    let by_name: std::collections::HashMap<String, PathBuf> = parts
        .iter()
        .map(|(p, part)| (part.name.clone(), p.clone()))
        .collect();
    let parts =
        merge::complete_set(parts.into_iter().map(|(_, p)| p).collect()).map_err(merge_failure)?;
    let paths: Vec<PathBuf> = parts.iter().map(|p| by_name[&p.name].clone()).collect();
    let kinds: std::collections::BTreeSet<&str> = parts.iter().map(kind).collect();
    if kinds.len() > 1 {
        return Err(Failure::input(format!(
            "error: merge: the parts mix {} summaries",
            kinds
                .iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(" and ")
        )));
    }
    match kind(&parts[0]) {
        "replay" => return merge_replays(&parts, &paths, &args),
        "train" => return merge_trains(&parts, &args),
        _ => {}
    }
    let mut summary = merge::merge_summaries(&parts).map_err(merge_failure)?;
    let regions = all_or_none(&parts, &paths, "regions")?;
    let certs = all_or_none(&parts, &paths, "certificate")?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::input(format!("error: cannot create {}: {e}", args.out.display())))?;
    if let Some(files) = regions {
        let out = args.out.join("regions.jsonl");
        let lines = merge_regions(&parts, &files, &out)?;
        summary["regions_file"] =
            serde_json::json!({"path": out.display().to_string(), "lines": lines});
    }
    if let Some(files) = certs {
        let mut loaded = Vec::new();
        for f in &files {
            loaded.push((
                f.display().to_string(),
                super::verify::certificate::load(f)?,
            ));
        }
        let cert_parts: Vec<merge::CertPart> = loaded
            .iter()
            .map(|(n, b)| merge::CertPart { name: n, bytes: b })
            .collect();
        let bytes = merge::merge_certificates(&cert_parts).map_err(merge_failure)?;
        let gz = files[0].extension().is_some_and(|e| e == "gz");
        let out = args.out.join(if gz {
            "certificate.cert.gz"
        } else {
            "certificate.cert"
        });
        super::verify::certificate::save(&bytes, &out)?;
        summary["certificate"] =
            serde_json::json!({"path": out.display().to_string(), "bytes": bytes.len()});
    }
    let summary_path = args.out.join("summary.json");
    std::fs::write(&summary_path, format!("{summary}\n")).map_err(|e| {
        Failure::input(format!(
            "error: cannot write {}: {e}",
            summary_path.display()
        ))
    })?;
    let verdict = summary["verdict"].as_str().unwrap_or("unknown").to_string();
    let certified = summary["certified"].as_bool().unwrap_or(false);
    if args.json {
        println!("{summary}");
    } else {
        println!("{verdict}");
        let r = &summary["regions"];
        println!(
            "regions: {} certain, {} uncertain, {} refuted ({} leaves, {} activation patterns with a certain counterexample); {} parts merged into {}",
            r["certain"], r["uncertain"], r["refuted"], r["leaves"], r["patterns"], parts.len(), args.out.display()
        );
        if let Some(reason) = summary["reason"].as_str() {
            eprintln!("{verdict}: {reason}");
        }
    }
    Ok(nnv::report::verdict_exit_code(&verdict, certified))
}

/// Writes the parts' regions to `out` in canonical order ([`merge::RegionKey`], then the
/// line's text), reading each line twice (once for its key, once to copy it) so that memory
/// holds the keys, not the polytopes. Checks each file's line count against its part's summary.
fn merge_regions(parts: &[Part], files: &[PathBuf], out: &Path) -> Result<u64, Failure> {
    let open = |f: &Path| {
        std::fs::File::open(f)
            .map_err(|e| Failure::input(format!("error: merge: cannot read {}: {e}", f.display())))
    };
    // (key, part, offset, length)
    let mut index: Vec<(merge::RegionKey, usize, u64, usize)> = Vec::new();
    for (pi, (part, f)) in parts.iter().zip(files).enumerate() {
        let mut r = std::io::BufReader::new(open(f)?);
        let (mut offset, mut line, mut n) = (0u64, String::new(), 0u64);
        loop {
            line.clear();
            let len = r
                .read_line(&mut line)
                .map_err(|e| Failure::input(format!("error: merge: {}: {e}", f.display())))?;
            if len == 0 {
                break;
            }
            n += 1;
            let text = line.trim_end_matches('\n');
            let key =
                merge::region_key(text, &format!("{}:{n}", f.display())).map_err(merge_failure)?;
            index.push((key, pi, offset, text.len()));
            offset += len as u64;
        }
        let want = part.summary["shard"]["regions"]["lines"].as_u64();
        if want != Some(n) {
            return Err(Failure::input(format!(
                "error: merge: {}: {n} lines, but shard {} wrote {} ({}): the file is not that part's",
                f.display(),
                part.shard,
                want.map_or("?".into(), |w| w.to_string()),
                part.name
            )));
        }
    }
    let mut readers: Vec<std::fs::File> =
        files.iter().map(|f| open(f)).collect::<Result<_, _>>()?;
    let read_at = |readers: &mut Vec<std::fs::File>, pi: usize, off: u64, len: usize| {
        let mut buf = vec![0u8; len];
        readers[pi]
            .seek(SeekFrom::Start(off))
            .and_then(|_| readers[pi].read_exact(&mut buf))
            .map(|_| buf)
            .map_err(|e| Failure::input(format!("error: merge: {}: {e}", files[pi].display())))
    };
    // Equal keys (pieces of one pattern in a VNN-LIB run) are ordered by their text.
    index.sort_by(|a, b| a.0.cmp(&b.0));
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(out)
            .map_err(|e| Failure::input(format!("error: cannot create {}: {e}", out.display())))?,
    );
    let werr = |e: std::io::Error| Failure::input(format!("error: writing {}: {e}", out.display()));
    let mut i = 0;
    while i < index.len() {
        let mut j = i + 1;
        while j < index.len() && index[j].0 == index[i].0 {
            j += 1;
        }
        let mut lines = Vec::with_capacity(j - i);
        for e in &index[i..j] {
            lines.push(read_at(&mut readers, e.1, e.2, e.3)?);
        }
        lines.sort();
        for l in lines {
            w.write_all(&l)
                .and_then(|_| w.write_all(b"\n"))
                .map_err(werr)?;
        }
        i = j;
    }
    w.flush().map_err(werr)?;
    Ok(index.len() as u64)
}

/// What a part is of: `verify` (whose parts carry no `kind`), `replay` or `train`.
fn kind(p: &Part) -> &str {
    p.summary["shard"]["kind"].as_str().unwrap_or("verify")
}

/// `train --seeds ... --shard` parts: the runs put back in the sweep's seed order, and the best
/// run chosen over all of them, into `OUT/summary.json`.
fn merge_trains(parts: &[Part], args: &Args) -> CmdResult {
    let seeds = &parts[0].summary["seeds"];
    if let Some(p) = parts.iter().find(|p| &p.summary["seeds"] != seeds) {
        return Err(Failure::input(format!(
            "error: merge: {}: its seed list differs from {}'s",
            p.name, parts[0].name
        )));
    }
    let mut runs: Vec<(u64, serde_json::Value)> = Vec::new();
    for p in parts {
        let list = p.summary["runs"].as_array().ok_or_else(|| {
            Failure::input(format!("error: merge: {}: `runs` is not a list", p.name))
        })?;
        if list.len() != p.shard.covered(p.items) {
            return Err(Failure::input(format!(
                "error: merge: {}: {} runs, but shard {} has {} seeds",
                p.name,
                list.len(),
                p.shard,
                p.shard.covered(p.items)
            )));
        }
        for r in list {
            let i = r["sweep_index"]
                .as_u64()
                .filter(|&i| p.shard.covers(i as usize))
                .ok_or_else(|| {
                    Failure::input(format!(
                        "error: merge: {}: a run's `sweep_index` is missing or not shard {}'s",
                        p.name, p.shard
                    ))
                })?;
            runs.push((i, r.clone()));
        }
    }
    runs.sort_by_key(|(i, _)| *i);
    let runs: Vec<serde_json::Value> = runs.into_iter().map(|(_, r)| r).collect();
    let summary = serde_json::json!({
        "seeds": seeds,
        "best": super::train::best_run(&runs),
        "runs": runs,
        "shards": {
            "count": parts[0].shard.count,
            "items": parts[0].items,
            "fingerprint": parts[0].fingerprint,
        },
    });
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::input(format!("error: cannot create {}: {e}", args.out.display())))?;
    let text = format!(
        "{} training runs of {} parts merged into {}",
        summary["runs"].as_array().map_or(0, Vec::len),
        parts.len(),
        args.out.display()
    );
    write_summary(&summary, args, &text)
}

/// Writes `OUT/summary.json` and prints the summary (`--json`) or `text`.
fn write_summary(summary: &serde_json::Value, args: &Args, text: &str) -> CmdResult {
    let path = args.out.join("summary.json");
    std::fs::write(&path, format!("{summary}\n"))
        .map_err(|e| Failure::input(format!("error: cannot write {}: {e}", path.display())))?;
    if args.json {
        println!("{summary}");
    } else {
        println!("{text}");
    }
    Ok(0)
}

/// Counters of `replay --json` that the parts' sum is the whole run's.
const REPLAY_SUMMED: [&str; 13] = [
    "regions",
    "replayed",
    "crashes",
    "brake_crashes",
    "euler_crashes",
    "nn_crash_persists_1000hz",
    "inside_euler_invariant",
    "brake_crashes_inside_euler_invariant",
    "samples_drawn",
    "samples_rejected",
    "samples_crashed",
    "skipped",
    "time_s",
];
/// Settings every part reports alike.
const REPLAY_SAME: [&str; 5] = [
    "env",
    "controller",
    "sim_freq",
    "euler_margin",
    "spec_physics",
];

/// `replay --shard` parts: the summaries summed (`skipped` by reason), the `--out` lines put
/// back in file order (by `region`, the regions file's line) into `OUT/replays.jsonl`.
fn merge_replays(parts: &[Part], paths: &[PathBuf], args: &Args) -> CmdResult {
    let first = &parts[0].summary;
    let mut summary = serde_json::json!({});
    for key in REPLAY_SAME {
        if let Some(p) = parts.iter().find(|p| p.summary.get(key) != first.get(key)) {
            return Err(Failure::input(format!(
                "error: merge: {}: `{key}` differs from {}'s",
                p.name, parts[0].name
            )));
        }
        summary[key] = first[key].clone();
    }
    for key in REPLAY_SUMMED {
        summary[key] = match key {
            "time_s" => serde_json::json!(parts
                .iter()
                .filter_map(|p| p.summary[key].as_f64())
                .sum::<f64>()),
            "skipped" => {
                let mut by: std::collections::BTreeMap<String, u64> = Default::default();
                for p in parts {
                    for (k, v) in p.summary[key].as_object().into_iter().flatten() {
                        *by.entry(k.clone()).or_default() += v.as_u64().unwrap_or(0);
                    }
                }
                serde_json::json!(by)
            }
            _ => {
                let mut total = 0u64;
                for p in parts {
                    total += p.summary[key].as_u64().ok_or_else(|| {
                        Failure::input(format!("error: merge: {}: `{key}` is not a count", p.name))
                    })?;
                }
                serde_json::json!(total)
            }
        };
    }
    summary["figures"] = serde_json::json!([]);
    summary["shards"] = serde_json::json!({
        "count": parts[0].shard.count,
        "items": parts[0].items,
        "fingerprint": parts[0].fingerprint,
        "time_s": parts.iter().map(|p| p.summary["time_s"].clone()).collect::<Vec<_>>(),
    });
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::input(format!("error: cannot create {}: {e}", args.out.display())))?;
    let named: Vec<Option<PathBuf>> = parts
        .iter()
        .zip(paths)
        .map(|(p, s)| {
            p.summary["shard"]["out"]["path"]
                .as_str()
                .map(|n| resolve(n, s))
        })
        .collect();
    if named.iter().any(Option::is_some) {
        let mut rows: Vec<(u64, String)> = Vec::new();
        for (p, f) in parts.iter().zip(&named) {
            let Some(f) = f else {
                return Err(Failure::input(format!(
                    "error: merge: {}: shard {} wrote no --out file, but other parts did",
                    p.name, p.shard
                )));
            };
            let text = read_file(f)?;
            let want = p.summary["shard"]["out"]["lines"].as_u64();
            if want != Some(text.lines().count() as u64) {
                return Err(Failure::input(format!(
                    "error: merge: {}: {} lines, but shard {} wrote {want:?}: the file is not that part's",
                    f.display(),
                    text.lines().count(),
                    p.shard
                )));
            }
            for (i, l) in text.lines().enumerate() {
                let v: serde_json::Value = serde_json::from_str(l).map_err(|e| {
                    Failure::input(format!("error: merge: {}:{}: {e}", f.display(), i + 1))
                })?;
                let region = v["region"].as_u64().ok_or_else(|| {
                    Failure::input(format!(
                        "error: merge: {}:{}: no `region`",
                        f.display(),
                        i + 1
                    ))
                })?;
                rows.push((region, l.to_string()));
            }
        }
        rows.sort();
        let out = args.out.join("replays.jsonl");
        let text: String = rows.iter().map(|(_, l)| format!("{l}\n")).collect();
        std::fs::write(&out, text)
            .map_err(|e| Failure::input(format!("error: cannot write {}: {e}", out.display())))?;
        summary["out"] =
            serde_json::json!({"path": out.display().to_string(), "lines": rows.len()});
    }
    let text = format!(
        "{} regions: {} replayed, {} crashes, {} always-brake crashes; {} parts merged into {}",
        summary["regions"],
        summary["replayed"],
        summary["crashes"],
        summary["brake_crashes"],
        parts.len(),
        args.out.display()
    );
    write_summary(&summary, args, &text)
}
