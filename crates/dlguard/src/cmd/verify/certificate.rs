//! `verify --certificate`: which runs can give a certificate, and writing the file (format in
//! `docs/certificate.md`; the body comes from `nnv::cert`).

use crate::cmd::Failure;
use nnv::{Outcome, Settings};
use std::path::Path;
use std::time::Instant;

/// What was written (for the report).
#[derive(serde::Serialize)]
pub struct Written {
    pub path: String,
    pub bytes: usize,
    pub groups: usize,
    pub nodes: usize,
    pub leaves: usize,
    /// Regions the certificate leaves open (all-regions runs; 0 for `unsat`).
    pub open_regions: usize,
    pub write_s: f64,
}

/// Refuses, before the search, what a certificate cannot cover: uncertified prunes, and graphs
/// the checker's small ONNX reader does not read as the search does (folded inexact weights, a
/// trailing ArgMax).
pub fn refuse_unless_supported(
    net: &nn::Network,
    settings: &Settings,
    path: &Path,
) -> Result<(), Failure> {
    nnv::certificate_settings(settings)
        .map_err(|e| Failure::input(format!("error: --certificate: {e}")))?;
    if net.layers.iter().any(|l| l.enclosure.is_some()) {
        return Err(Failure::input(format!(
            "error: --certificate: {}: the graph's weights are not exact doubles (folded \
             operations); certificates cover graphs of Gemm, MatMul, Add, Relu and Flatten nodes",
            path.display()
        )));
    }
    if net.argmax_stripped {
        return Err(Failure::input(format!(
            "error: --certificate: {}: the graph ends in ArgMax, which the checker does not read",
            path.display()
        )));
    }
    Ok(())
}

/// Writes the certificate of an `unsat` verdict or of a finished all-regions run; `None` (and a
/// note, with `notes`) otherwise. `files`: the ONNX and VNN-LIB bytes that were verified (the header hashes them).
pub fn write(
    outcome: &Outcome,
    net: &nn::Network,
    files: (&[u8], &[u8]),
    path: &Path,
    notes: bool,
) -> Result<Option<Written>, Failure> {
    let Some(body) = &outcome.proof else {
        if notes {
            eprintln!(
                "note: no certificate written: the verdict is {}, certificates prove unsat (or, with --all-regions, that every counterexample lies in the regions of a finished run)",
                outcome.verdict.as_str()
            );
        }
        return Ok(None);
    };
    write_body(body, net, files, path).map(Some)
}

/// Writes a certificate body (of a VNN-LIB or a polynomial property). `files`: the network's
/// bytes and the property's (for NCubeV: its three files joined by NUL bytes).
pub fn write_body(
    body: &nnv::cert::Body,
    net: &nn::Network,
    files: (&[u8], &[u8]),
    path: &Path,
) -> Result<Written, Failure> {
    write_body_part(body, net, files, path, None)
}

/// [`write_body`] for a shard's part (`verify --shard`): the header says which part it is, so
/// that the checker refuses it alone and `dlguard merge` can splice the parts.
pub fn write_body_part(
    body: &nnv::cert::Body,
    net: &nn::Network,
    files: (&[u8], &[u8]),
    path: &Path,
    part: Option<&nnv::cert::PartHeader>,
) -> Result<Written, Failure> {
    let t = Instant::now();
    let layers: Vec<(usize, bool)> = net.layers.iter().map(|l| (l.outputs, l.relu)).collect();
    let bytes =
        nnv::cert::write_part(body, net.input_dim(), &layers, files, part).map_err(|e| {
            Failure {
                code: 3,
                message: format!("error: --certificate: {e}"),
            }
        })?;
    save(&bytes, path)?;
    let (nodes, leaves) = body.groups.iter().fold((0, 0), |(n, l), g| {
        let (a, b) = g.root.size();
        (n + a, l + b)
    });
    Ok(Written {
        path: path.display().to_string(),
        bytes: bytes.len(),
        groups: body.groups.len(),
        nodes,
        leaves,
        open_regions: body.groups.iter().map(|g| g.root.open_regions()).sum(),
        write_s: t.elapsed().as_secs_f64(),
    })
}

/// Writes certificate bytes to `path`: a path ending in `.gz` gets the gzip-compressed file
/// (certificates of all-regions runs are large and compress about 4x); the checker reads either.
pub fn save(bytes: &[u8], path: &Path) -> Result<(), Failure> {
    let written = if path.extension().is_some_and(|e| e == "gz") {
        use std::io::Write;
        let mut z = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        z.write_all(bytes).and_then(|_| z.finish())
    } else {
        Ok(bytes.to_vec())
    };
    written
        .and_then(|b| std::fs::write(path, b))
        .map_err(|e| Failure::input(format!("error: cannot write {}: {e}", path.display())))
}

/// Reads a certificate file, decompressing a gzip one (as the checker does: by its magic bytes).
pub fn load(path: &Path) -> Result<Vec<u8>, Failure> {
    let bytes = std::fs::read(path)
        .map_err(|e| Failure::input(format!("error: cannot read {}: {e}", path.display())))?;
    if bytes.starts_with(&[0x1f, 0x8b]) {
        use std::io::Read;
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(&bytes[..])
            .take(4 << 30)
            .read_to_end(&mut out)
            .map_err(|e| {
                Failure::input(format!(
                    "error: {}: not a valid gzip file: {e}",
                    path.display()
                ))
            })?;
        return Ok(out);
    }
    Ok(bytes)
}
