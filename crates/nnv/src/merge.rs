//! Merging the parts of a sharded run (`dlguard merge`, `dlguard.ray.verify`): the JSON
//! summaries, the regions and the certificates, into what one process writes.
//!
//! Soundness first: a set of parts is merged only when every part is of the same run (the
//! same fingerprint, number of parts and work items) and every part `0/N .. N-1/N` is there
//! exactly once; anything else is a [`MergeError`] that names the part. A part whose run did not
//! finish (a timeout) makes the merged verdict `unknown` (or `unsafe` when a certain region was
//! found), never `safe`, exactly as a single run cut by its limit.
//!
//! Not for: anything about how the parts were computed (that is [`crate::shard`] and the engine).

use crate::shard::{PartInfo, Shard};
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet};

/// The fingerprint of a run's inputs (network bytes, property bytes, every setting that changes
/// what is computed), as 16 hex digits: parts merge only when theirs agree. Each part is
/// length-prefixed so that no two different lists hash the same bytes. FNV-1a (as the
/// certificates' file hashes): it catches parts of different runs, it is not a security hash.
pub fn fingerprint(parts: &[&[u8]]) -> String {
    let mut bytes = Vec::new();
    for p in parts {
        bytes.extend((p.len() as u64).to_le_bytes());
        bytes.extend_from_slice(p);
    }
    crate::cert::fnv64_hex(&bytes)
}

/// The fingerprint of a polynomial run: the network's bytes, the property's (its three files),
/// every option that changes what is computed (not the threads, the limit or the shard), the LP
/// backend's name (`Dense`, `Microlp`, `GoodLp`) and whether the scores before an ArgMax are
/// verified. The command line and the Python package compute it alike, so their parts merge.
pub fn poly_fingerprint(
    onnx: &[u8],
    spec: &[u8],
    opts: &crate::poly::PolyOptions,
    lp: &str,
    scores: bool,
) -> String {
    let scores = scores.to_string();
    let extra = [lp, scores.as_str()];
    let o = opts;
    let settings = format!(
        "{:?}|{}|{}|{}|{}|{}|{}|{}|{}|{}|{}",
        o.settings,
        o.smt_timeout.as_nanos(),
        o.max_gap.to_bits(),
        o.max_depth,
        o.tangents,
        o.max_rows,
        o.dnf_limit,
        o.no_smt,
        o.refine_depth,
        o.certificate,
        o.decide_reserve.to_bits(),
    );
    let mut parts: Vec<&[u8]> = vec![b"dlguard-poly-1", onnx, spec, settings.as_bytes()];
    parts.extend(extra.iter().map(|e| e.as_bytes()));
    fingerprint(&parts)
}

/// The files a part wrote (as named on its command line): the regions file with its line
/// count (the merge checks it), and the certificate.
#[derive(Clone, Debug, Default)]
pub struct PartFiles {
    pub regions: Option<(String, u64)>,
    pub certificate: Option<String>,
}

/// The `shard` object of a part's JSON summary (docs/json.md), which [`Part::read`]
/// reads back.
pub fn part_json(p: &PartInfo, fingerprint: &str, files: &PartFiles) -> serde_json::Value {
    let mut v = serde_json::to_value(p).expect("serialises");
    v["fingerprint"] = serde_json::json!(fingerprint);
    v["regions"] = match &files.regions {
        Some((path, lines)) => serde_json::json!({"path": path, "lines": lines}),
        None => serde_json::Value::Null,
    };
    v["certificate"] = serde_json::json!(files.certificate);
    v
}

/// Why a set of parts cannot be merged (the message names the part or file).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct MergeError(pub String);

fn fail<T>(msg: String) -> Result<T, MergeError> {
    Err(MergeError(msg))
}

/// A part's summary, checked: its shard and what the merge needs from it.
#[derive(Clone, Debug)]
pub struct Part {
    /// Where it came from (a file name), for messages.
    pub name: String,
    pub summary: Value,
    pub shard: Shard,
    pub fingerprint: String,
    pub items: usize,
    pub complete: bool,
    pub certain_patterns: Vec<String>,
}

fn field<'a>(v: &'a Value, key: &str, name: &str) -> Result<&'a Value, MergeError> {
    v.get(key)
        .ok_or_else(|| MergeError(format!("{name}: the summary has no `{key}` field")))
}

fn uint(v: &Value, key: &str, name: &str) -> Result<u64, MergeError> {
    field(v, key, name)?
        .as_u64()
        .ok_or_else(|| MergeError(format!("{name}: `{key}` is not a non-negative integer")))
}

impl Part {
    /// Reads a part from the JSON summary that `dlguard verify --shard K/N --json` prints.
    pub fn read(name: &str, summary: Value) -> Result<Part, MergeError> {
        let Some(s) = summary.get("shard") else {
            return fail(format!(
                "{name}: not the summary of a sharded run (no `shard` field; run `dlguard verify ... --shard K/N --json`)"
            ));
        };
        let index = uint(s, "index", name)? as usize;
        let count = uint(s, "count", name)? as usize;
        let shard = Shard::new(index, count).map_err(|e| MergeError(format!("{name}: {e}")))?;
        let fingerprint = field(s, "fingerprint", name)?
            .as_str()
            .ok_or_else(|| MergeError(format!("{name}: `fingerprint` is not a string")))?
            .to_string();
        let items = uint(s, "items", name)? as usize;
        let covered = uint(s, "covered", name)? as usize;
        if covered != shard.covered(items) {
            return fail(format!(
                "{name}: shard {shard} says it covered {covered} of {items} work items, but that shard has {}",
                shard.covered(items)
            ));
        }
        let complete = field(s, "complete", name)?
            .as_bool()
            .ok_or_else(|| MergeError(format!("{name}: `complete` is not a boolean")))?;
        let certain_patterns = field(s, "certain_patterns", name)?
            .as_array()
            .and_then(|a| a.iter().map(|p| p.as_str().map(str::to_string)).collect())
            .ok_or_else(|| {
                MergeError(format!(
                    "{name}: `certain_patterns` is not a list of strings"
                ))
            })?;
        Ok(Part {
            name: name.to_string(),
            summary,
            shard,
            fingerprint,
            items,
            complete,
            certain_patterns,
        })
    }
}

/// Checks that `parts` are the `N` parts of one run, each once, and returns them in shard
/// order. Errors name the first offending part: a different run (fingerprint, number of parts,
/// work items), a part given twice, a missing part.
pub fn complete_set(mut parts: Vec<Part>) -> Result<Vec<Part>, MergeError> {
    let Some(first) = parts.first() else {
        return fail("no parts to merge".into());
    };
    let (count, fp, items, first_name) = (
        first.shard.count,
        first.fingerprint.clone(),
        first.items,
        first.name.clone(),
    );
    for p in &parts {
        if p.fingerprint != fp {
            return fail(format!(
                "{}: fingerprint {} differs from {}'s {fp}: the parts are of different runs (network, property or settings)",
                p.name, p.fingerprint, first_name
            ));
        }
        if p.shard.count != count {
            return fail(format!(
                "{}: shard {} is one of {} parts, but {first_name} is one of {count}",
                p.name, p.shard, p.shard.count
            ));
        }
        if p.items != items {
            return fail(format!(
                "{}: {} work items, but {first_name} has {items}",
                p.name, p.items
            ));
        }
    }
    parts.sort_by_key(|p| p.shard.index);
    for w in parts.windows(2) {
        if w[0].shard == w[1].shard {
            return fail(format!(
                "shard {} is given twice: {} and {}",
                w[0].shard, w[0].name, w[1].name
            ));
        }
    }
    let missing = Shard::missing(count, parts.iter().map(|p| p.shard.index));
    if !missing.is_empty() {
        return fail(format!(
            "shard{} {} missing ({} of {count} parts given)",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            parts.len()
        ));
    }
    Ok(parts)
}

/// Fields that every part computes whole (the tiling and skeleton), so they must agree.
const SAME: [&str; 6] = [
    "tiles",
    "cubes",
    "engine_disjuncts",
    "skeleton",
    "network_output",
    "certified",
];
/// Counters of the searched and decided part, summed.
const SUMMED: [&str; 3] = ["engine_branches", "engine_lps", "smt_calls"];
const SUMMED_REGIONS: [&str; 5] = ["certain", "uncertain", "refuted", "leaves", "pieces"];

fn sum_u64(parts: &[Part], get: &dyn Fn(&Value) -> Option<&Value>) -> Result<u64, MergeError> {
    parts.iter().try_fold(0u64, |acc, p| {
        let v = get(&p.summary).and_then(Value::as_u64).ok_or_else(|| {
            MergeError(format!(
                "{}: a counter is missing or not an integer",
                p.name
            ))
        })?;
        Ok(acc + v)
    })
}

fn sum_f64(parts: &[Part], get: &dyn Fn(&Value) -> Option<&Value>) -> f64 {
    parts
        .iter()
        .filter_map(|p| get(&p.summary).and_then(Value::as_f64))
        .sum()
}

/// The summary of the whole run from its parts (a [`complete_set`]): the verdict as one
/// process decides it from the same regions, the counters summed, the distinct certain patterns
/// counted over all parts, the times summed (CPU-like: the parts ran in parallel), and a
/// `shards` object with each part's time and completion.
pub fn merge_summaries(parts: &[Part]) -> Result<Value, MergeError> {
    for p in parts {
        if !p.summary["verdict"].is_string() {
            return fail(format!("{}: the summary has no `verdict` string", p.name));
        }
    }
    let first = &parts[0].summary;
    for key in SAME {
        for p in parts {
            if p.summary.get(key) != first.get(key) {
                return fail(format!(
                    "{}: `{key}` is {} but {} has {}: the parts did not compute the same tiling",
                    p.name,
                    p.summary.get(key).unwrap_or(&Value::Null),
                    parts[0].name,
                    first.get(key).unwrap_or(&Value::Null)
                ));
            }
        }
    }
    let verdicts: BTreeSet<&str> = parts
        .iter()
        .map(|p| p.summary["verdict"].as_str().unwrap_or(""))
        .collect();
    let mut out = json!({});
    for key in SAME {
        if let Some(v) = first.get(key) {
            out[key] = v.clone();
        }
    }
    for key in SUMMED {
        out[key] = json!(sum_u64(parts, &|s| s.get(key))?);
    }
    let mut regions = json!({});
    for key in SUMMED_REGIONS {
        regions[key] = json!(sum_u64(parts, &|s| s
            .get("regions")
            .and_then(|r| r.get(key)))?);
    }
    let patterns: BTreeSet<&String> = parts.iter().flat_map(|p| &p.certain_patterns).collect();
    regions["patterns"] = json!(patterns.len());
    let mut tb = serde_json::Map::new();
    if let Some(Value::Object(m)) = first.get("time_breakdown") {
        for k in m.keys() {
            let v = sum_f64(parts, &|s| s.get("time_breakdown").and_then(|t| t.get(k)));
            tb.insert(k.clone(), json!(v));
        }
    }
    out["time_breakdown"] = Value::Object(tb);
    out["time_s"] = json!(sum_f64(parts, &|s| s.get("time_s")));
    let incomplete: Vec<String> = parts
        .iter()
        .filter(|p| !p.complete)
        .map(|p| format!("{} ({})", p.shard, p.name))
        .collect();
    let certain = regions["certain"].as_u64().unwrap_or(0);
    let uncertain = regions["uncertain"].as_u64().unwrap_or(0);
    out["regions"] = regions;
    let (verdict, reason): (&str, Option<String>) = if verdicts.len() == 1
        && verdicts.contains("vacuous")
    {
        (
            "vacuous",
            first
                .get("reason")
                .and_then(Value::as_str)
                .map(str::to_string),
        )
    } else if verdicts.contains("vacuous") {
        return fail(
            "some parts are vacuous and others are not: the parts are not of one run".into(),
        );
    } else if certain > 0 {
        let reason = (!incomplete.is_empty()).then(|| format!(
            "timeout: the region enumeration or the decisions are incomplete (undecided leaves are uncertain); incomplete shard(s): {}",
            incomplete.join(", ")
        ));
        ("unsafe", reason)
    } else if !incomplete.is_empty() {
        (
            "unknown",
            Some(format!(
                "timeout: incomplete shard(s): {}",
                incomplete.join(", ")
            )),
        )
    } else if uncertain > 0 {
        ("unknown", Some(format!("{uncertain} undecided region(s)")))
    } else {
        // Every part finished without a certain or uncertain region.
        for p in parts {
            if p.summary["verdict"] != "safe" {
                return fail(format!(
                    "{}: verdict {} without certain or uncertain regions and not cut by a limit",
                    p.name, p.summary["verdict"]
                ));
            }
        }
        ("safe", None)
    };
    out["verdict"] = json!(verdict);
    if let Some(r) = reason {
        out["reason"] = json!(r);
    }
    out["shards"] = json!({
        "count": parts[0].shard.count,
        "items": parts[0].items,
        "fingerprint": parts[0].fingerprint,
        "complete": incomplete.is_empty(),
        "time_s": parts.iter().map(|p| p.summary.get("time_s").cloned().unwrap_or(Value::Null)).collect::<Vec<_>>(),
    });
    Ok(out)
}

/// The canonical order of a regions file's lines: by work item (`cube` for a polynomial
/// property's record, else `disjunct`), then activation pattern, then the line's text. One
/// process writes them as the threads decide them; this order is the one both a single run and
/// a merge are compared in.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct RegionKey {
    pub item: u64,
    pub pattern: Vec<Vec<i8>>,
}

#[derive(serde::Deserialize)]
struct KeyFields {
    cube: Option<u64>,
    disjunct: Option<u64>,
    pattern: Vec<Vec<i8>>,
}

/// The sort key of one regions line (`where_` names it in the message).
pub fn region_key(line: &str, where_: &str) -> Result<RegionKey, MergeError> {
    let k: KeyFields = serde_json::from_str(line)
        .map_err(|e| MergeError(format!("{where_}: not a region record: {e}")))?;
    let item = k.cube.or(k.disjunct).ok_or_else(|| {
        MergeError(format!(
            "{where_}: a region record without `cube` or `disjunct`"
        ))
    })?;
    Ok(RegionKey {
        item,
        pattern: k.pattern,
    })
}

/// Regions lines in canonical order ([`RegionKey`], then the text).
pub fn canonical_regions(lines: Vec<String>, name: &str) -> Result<Vec<String>, MergeError> {
    let mut keyed: Vec<(RegionKey, String)> = lines
        .into_iter()
        .enumerate()
        .map(|(i, l)| Ok((region_key(&l, &format!("{name}:{}", i + 1))?, l)))
        .collect::<Result<_, MergeError>>()?;
    keyed.sort();
    Ok(keyed.into_iter().map(|(_, l)| l).collect())
}

#[derive(serde::Deserialize)]
struct RawBody<'a> {
    #[serde(borrow)]
    groups: Vec<&'a serde_json::value::RawValue>,
    #[serde(borrow, default)]
    cover: Option<&'a serde_json::value::RawValue>,
}

/// A certificate part: its file name, the (decompressed) bytes.
pub struct CertPart<'a> {
    pub name: &'a str,
    pub bytes: &'a [u8],
}

fn split_cert<'a>(c: &CertPart<'a>) -> Result<(Value, RawBody<'a>), MergeError> {
    let nl = c
        .bytes
        .iter()
        .position(|&b| b == b'\n')
        .ok_or_else(|| MergeError(format!("{}: not a certificate (no header line)", c.name)))?;
    let header: Value = serde_json::from_slice(&c.bytes[..nl])
        .map_err(|e| MergeError(format!("{}: the header line is not JSON: {e}", c.name)))?;
    if header["format"] != "dlguard-certificate" {
        return fail(format!("{}: not a dlguard certificate", c.name));
    }
    let body_bytes = &c.bytes[nl + 1..];
    if header["body"]["bytes"].as_u64() != Some(body_bytes.len() as u64)
        || header["body"]["fnv64"] != crate::cert::fnv64_hex(body_bytes)
    {
        return fail(format!(
            "{}: the body does not match its header (damaged or truncated)",
            c.name
        ));
    }
    let text = std::str::from_utf8(body_bytes)
        .map_err(|_| MergeError(format!("{}: the body is not UTF-8", c.name)))?;
    let body: RawBody = serde_json::from_str(text).map_err(|e| {
        MergeError(format!(
            "{}: the body is not a certificate body: {e}",
            c.name
        ))
    })?;
    Ok((header, body))
}

/// The whole run's certificate from its parts' certificates (in any order): each part's
/// header must say which shard it is (of the same run: fingerprint, parts, items, the same
/// network and property hashes), every shard once, each with its shard's number of groups and
/// the same cover tree; the groups are put back in the run's order (item `i` is the
/// `i / N`-th group of shard `i mod N`). The result is the file one process writes, byte for
/// byte when the parts' proof trees are the single run's (the search of a group does not depend
/// on the other groups).
pub fn merge_certificates(parts: &[CertPart]) -> Result<Vec<u8>, MergeError> {
    let mut split = Vec::new();
    for c in parts {
        let (h, b) = split_cert(c)?;
        let s = &h["shard"];
        let (Some(k), Some(n), Some(items), Some(fp)) = (
            s["index"].as_u64(),
            s["count"].as_u64(),
            s["items"].as_u64(),
            s["fingerprint"].as_str(),
        ) else {
            return fail(format!(
                "{}: not a shard's certificate (its header has no `shard`)",
                c.name
            ));
        };
        let shard = Shard::new(k as usize, n as usize)
            .map_err(|e| MergeError(format!("{}: {e}", c.name)))?;
        split.push((c.name, shard, items as usize, fp.to_string(), h, b));
    }
    split.sort_by_key(|p| p.1.index);
    let Some(first) = split.first() else {
        return fail("no certificates to merge".into());
    };
    let (count, items) = (first.1.count, first.2);
    let strip = |h: &Value| {
        let mut h = h.clone();
        if let Some(m) = h.as_object_mut() {
            for k in ["shard", "body", "verdict"] {
                m.remove(k);
            }
        }
        h
    };
    let base = strip(&first.4);
    for (i, p) in split.iter().enumerate() {
        if p.1.count != count || p.2 != items || p.3 != first.3 || strip(&p.4) != base {
            return fail(format!(
                "{}: the certificate is of another run than {} (shard count, items, fingerprint, network or property)",
                p.0, first.0
            ));
        }
        if i > 0 && split[i - 1].1 == p.1 {
            return fail(format!(
                "certificate of shard {} given twice: {} and {}",
                p.1,
                split[i - 1].0,
                p.0
            ));
        }
        if p.5.groups.len() != p.1.covered(items) {
            return fail(format!(
                "{}: {} groups, but shard {} of {items} work items has {}",
                p.0,
                p.5.groups.len(),
                p.1,
                p.1.covered(items)
            ));
        }
        if p.5.cover.map(|c| c.get()) != first.5.cover.map(|c| c.get()) {
            return fail(format!(
                "{}: its cover tree differs from {}'s",
                p.0, first.0
            ));
        }
    }
    let missing = Shard::missing(count, split.iter().map(|p| p.1.index));
    if !missing.is_empty() {
        return fail(format!(
            "certificate of shard(s) {} missing",
            missing.join(", ")
        ));
    }
    let mut body = String::from("{\"groups\":[");
    for i in 0..items {
        if i > 0 {
            body.push(',');
        }
        body.push_str(split[i % count].5.groups[i / count].get());
    }
    body.push(']');
    if let Some(c) = first.5.cover {
        body.push_str(",\"cover\":");
        body.push_str(c.get());
    }
    body.push('}');
    let regions = split.iter().any(|p| p.4["verdict"] == "regions");
    let mut header: BTreeMap<String, Value> = serde_json::from_value(base).expect("an object");
    header.insert(
        "verdict".into(),
        json!(if regions { "regions" } else { "unsat" }),
    );
    header.insert(
        "body".into(),
        json!({"bytes": body.len(), "fnv64": crate::cert::fnv64_hex(body.as_bytes())}),
    );
    let mut out = serde_json::to_vec(&header).expect("serialises");
    out.push(b'\n');
    out.extend(body.into_bytes());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingerprints_separate_the_parts() {
        assert_ne!(fingerprint(&[b"ab", b"c"]), fingerprint(&[b"a", b"bc"]));
        assert_eq!(fingerprint(&[b"x"]), fingerprint(&[b"x"]));
        assert_eq!(fingerprint(&[b"x"]).len(), 16);
    }

    /// A part's summary as `verify --shard` prints it (the fields the merge reads).
    fn summary(
        k: usize,
        n: usize,
        verdict: &str,
        certain: u64,
        uncertain: u64,
        complete: bool,
    ) -> Value {
        let items = 10;
        json!({
            "verdict": verdict,
            "time_s": 1.0,
            "regions": {"certain": certain, "uncertain": uncertain, "refuted": 1, "patterns": certain.min(1), "leaves": certain + uncertain + 1, "pieces": 3},
            "time_breakdown": {"engine": 0.5},
            "tiles": 4, "cubes": items, "engine_disjuncts": 12, "skeleton": {"nodes": 5, "lps": 2, "pruned": 1},
            "network_output": "outputs", "certified": true,
            "engine_branches": 7, "engine_lps": 9, "smt_calls": 0,
            "shard": {
                "index": k, "count": n, "items": items, "covered": Shard::new(k, n).unwrap().covered(items),
                "complete": complete, "fingerprint": "00000000000000aa",
                "certain_patterns": if certain > 0 { vec![format!("p{k}"), "shared".into()] } else { vec![] },
                "regions": null, "certificate": null,
            },
        })
    }

    fn parts(s: Vec<Value>) -> Result<Vec<Part>, MergeError> {
        let ps = s
            .into_iter()
            .enumerate()
            .map(|(i, v)| Part::read(&format!("part{i}.json"), v))
            .collect::<Result<Vec<_>, _>>()?;
        complete_set(ps)
    }

    fn safe_parts(n: usize) -> Vec<Value> {
        (0..n).map(|k| summary(k, n, "safe", 0, 0, true)).collect()
    }

    #[test]
    fn a_missing_part_is_refused_and_named() {
        let mut s = safe_parts(4);
        s.remove(2);
        let e = parts(s).unwrap_err().0;
        assert!(e.contains("shard 2/4 missing"), "{e}");
        let e = parts(vec![summary(3, 4, "safe", 0, 0, true)])
            .unwrap_err()
            .0;
        assert!(e.contains("shards 0/4, 1/4, 2/4 missing"), "{e}");
    }

    #[test]
    fn a_duplicated_part_is_refused_and_named() {
        let mut s = safe_parts(3);
        s.push(summary(1, 3, "safe", 0, 0, true));
        let e = parts(s).unwrap_err().0;
        assert!(e.contains("shard 1/3 is given twice"), "{e}");
    }

    #[test]
    fn parts_of_different_runs_are_refused() {
        let mut s = safe_parts(2);
        s[1]["shard"]["fingerprint"] = json!("00000000000000bb");
        assert!(parts(s).unwrap_err().0.contains("fingerprint"));
        let mut s = safe_parts(2);
        s[1] = summary(1, 3, "safe", 0, 0, true);
        assert!(parts(s).unwrap_err().0.contains("one of 3 parts"));
        let mut s = safe_parts(2);
        s[1]["shard"]["items"] = json!(11);
        s[1]["shard"]["covered"] = json!(5);
        assert!(parts(s).unwrap_err().0.contains("work items"));
        // Not a shard's summary at all, and a part that claims to have covered too little.
        let e = Part::read("plain.json", json!({"verdict": "safe"}))
            .unwrap_err()
            .0;
        assert!(e.contains("plain.json") && e.contains("--shard"), "{e}");
        let mut v = summary(0, 2, "safe", 0, 0, true);
        v["shard"]["covered"] = json!(1);
        assert!(Part::read("short.json", v)
            .unwrap_err()
            .0
            .contains("covered 1 of 10"));
        // A part that did not compute the same tiling.
        let mut s = safe_parts(2);
        s[1]["tiles"] = json!(5);
        let p = parts(s).unwrap();
        assert!(merge_summaries(&p).unwrap_err().0.contains("`tiles`"));
    }

    #[test]
    fn all_complete_safe_parts_merge_to_safe() {
        for n in 1..=5 {
            let m = merge_summaries(&parts(safe_parts(n)).unwrap()).unwrap();
            assert_eq!(m["verdict"], "safe", "{m}");
            assert_eq!(m["regions"]["leaves"], json!(n), "{m}");
            assert_eq!(m["engine_branches"], json!(7 * n));
            assert_eq!(m["shards"]["complete"], true);
        }
    }

    #[test]
    fn an_incomplete_part_never_merges_to_safe() {
        for bad in 0..3 {
            let mut s = safe_parts(3);
            // A part cut by its limit reports `unknown`; even one that claims `safe` with
            // `complete: false` does not make the whole safe.
            for verdict in ["unknown", "safe"] {
                s[bad] = summary(bad, 3, verdict, 0, 0, false);
                let m = merge_summaries(&parts(s.clone()).unwrap()).unwrap();
                assert_eq!(m["verdict"], "unknown", "{m}");
                let reason = m["reason"].as_str().unwrap();
                assert!(
                    reason.contains(&format!("{bad}/3 (part{bad}.json)")),
                    "{reason}"
                );
            }
        }
        // Certain regions found before the limit: `unsafe`, with the timeout said.
        let mut s = safe_parts(2);
        s[0] = summary(0, 2, "unsafe", 2, 0, false);
        let m = merge_summaries(&parts(s).unwrap()).unwrap();
        assert_eq!(m["verdict"], "unsafe");
        assert!(m["reason"].as_str().unwrap().starts_with("timeout"));
    }

    #[test]
    fn verdicts_and_patterns_combine_as_one_run_decides_them() {
        let s = vec![
            summary(0, 3, "unsafe", 2, 0, true),
            summary(1, 3, "safe", 0, 0, true),
            summary(2, 3, "unsafe", 1, 0, true),
        ];
        let m = merge_summaries(&parts(s).unwrap()).unwrap();
        assert_eq!(m["verdict"], "unsafe");
        assert_eq!(m["regions"]["certain"], 3);
        // p0, p2 and the pattern both parts found.
        assert_eq!(m["regions"]["patterns"], 3);
        let s = vec![
            summary(0, 2, "unknown", 0, 2, true),
            summary(1, 2, "safe", 0, 0, true),
        ];
        let m = merge_summaries(&parts(s).unwrap()).unwrap();
        assert_eq!(m["verdict"], "unknown");
        assert_eq!(m["reason"], "2 undecided region(s)");
        // A `safe` merge needs every part to say `safe`.
        let mut s = safe_parts(2);
        s[1]["verdict"] = json!("unknown");
        assert!(merge_summaries(&parts(s).unwrap()).is_err());
    }

    #[test]
    fn regions_are_ordered_by_cube_then_pattern() {
        let l =
            |c: u64, p: i8, w: &str| format!("{{\"cube\":{c},\"pattern\":[[{p}]],\"w\":\"{w}\"}}");
        let lines = vec![l(2, 0, "a"), l(0, 1, "b"), l(0, 0, "c"), l(10, 0, "d")];
        let sorted = canonical_regions(lines.clone(), "r.jsonl").unwrap();
        assert_eq!(
            sorted,
            vec![l(0, 0, "c"), l(0, 1, "b"), l(2, 0, "a"), l(10, 0, "d")]
        );
        let e = canonical_regions(vec!["{\"cube\":1}".into()], "r.jsonl")
            .unwrap_err()
            .0;
        assert!(e.starts_with("r.jsonl:1: not a region record"), "{e}");
    }
}
