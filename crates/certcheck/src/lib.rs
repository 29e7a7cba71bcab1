//! `certcheck`: the independent checker of dlguard's proof certificates (docs/certificate.md).
//! It reads the network (ONNX), the property (VNN-LIB) and the certificate itself, and
//! re-derives every claim of the certificate exactly; it shares no code with the verifier and
//! trusts no number the verifier computed except as a candidate to be checked.
//!
//! Not for: finding proofs, or reading networks beyond chains of affine layers and ReLUs.
//! Arithmetic is exact, except in the float tier of the relaxation ([`fast`]), whose results
//! are rigorous bounds and which falls back to the exact rules when they do not suffice.
//! What is checked and why it suffices: `README.md` beside this crate.

pub mod affine;
pub mod atom;
pub mod cert;
pub mod check;
pub mod cover;
pub mod fast;
pub mod ncubev;
pub mod number;
pub mod onnx;
pub mod poly;
pub mod relax;
pub mod vnnlib;

pub use cert::fnv64;

use std::fmt;
use std::time::Instant;

/// What a valid certificate held.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// For a `regions` certificate: the regions it leaves open; every counterexample lies in
    /// one of them (empty for `unsat`: there is none).
    pub regions: Vec<check::OpenRegion>,
    pub groups: usize,
    pub dnf_conjunctions: usize,
    pub nodes: u64,
    pub leaves: u64,
    pub farkas_checks: u64,
    pub bound_checks: u64,
    pub excludes: u64,
    /// Of the `excludes`, those the float tier did not prove (checked by the exact rules).
    pub exact_excludes: u64,
    /// For a polynomial specification: what its cover tree held.
    pub cover: Option<poly::Counts>,
    pub seconds: f64,
}

/// The property a certificate is about.
#[derive(Clone, Copy, Debug)]
pub enum Property<'a> {
    /// A VNN-LIB file's text.
    Vnnlib(&'a str),
    /// An NCubeV property: the formula, `fixed` and `mapping` files' texts.
    Ncubev {
        formula: &'a str,
        fixed: &'a str,
        mapping: &'a str,
    },
}

impl Property<'_> {
    /// The bytes the header's `spec.fnv64` hashes: the VNN-LIB text, or the three NCubeV texts
    /// joined by NUL bytes.
    pub fn bytes(&self) -> Vec<u8> {
        match self {
            Property::Vnnlib(t) => t.as_bytes().to_vec(),
            Property::Ncubev {
                formula,
                fixed,
                mapping,
            } => [formula.as_bytes(), fixed.as_bytes(), mapping.as_bytes()].join(&0u8),
        }
    }
}

/// Which input a failure is about: the two files the certificate is checked against (their
/// errors are input errors), or the certificate (then it is invalid).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Network,
    Spec,
    Certificate,
}

/// The first failing check: where (`group 0 / root.split(active).steps[4] (fix ...)`) and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Invalid {
    pub kind: Kind,
    pub at: String,
    pub reason: String,
}

impl fmt::Display for Invalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.at.is_empty() {
            true => write!(f, "{}", self.reason),
            false => write!(f, "{}: {}", self.at, self.reason),
        }
    }
}

fn invalid(kind: Kind, at: &str) -> impl Fn(String) -> Invalid + '_ {
    move |reason| Invalid {
        kind,
        at: at.to_string(),
        reason,
    }
}

/// Native stack for reading a certificate of a given nesting depth (serde recurses once per
/// level; measured at 1 to 2 KiB per level in release and debug builds) and the VNN-LIB reader.
fn stack_for(depth: usize) -> usize {
    (16 << 20) + depth.min(cert::MAX_DEPTH) * 4096
}

/// How to check.
#[derive(Clone, Debug)]
pub struct Options {
    /// Evaluate each `exclude` first with the relaxation's float tier ([`fast`]; README item
    /// 14b), falling back to the exact rules; off: the exact rules only (slower, and nothing
    /// to review beyond item 14).
    pub float_tier: bool,
    /// Threads that walk the groups (0: one per core).
    pub threads: usize,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            float_tier: true,
            threads: 0,
        }
    }
}

/// Checks `cert` against the network `onnx` and the property `vnnlib`.
pub fn check(onnx: &[u8], vnnlib: &str, cert: &[u8]) -> Result<Summary, Invalid> {
    check_with(onnx, vnnlib, cert, &Options::default())
}

/// [`check`] with options.
pub fn check_with(
    onnx: &[u8],
    vnnlib: &str,
    cert: &[u8],
    opts: &Options,
) -> Result<Summary, Invalid> {
    check_property(onnx, Property::Vnnlib(vnnlib), cert, opts)
}

/// Checks `cert` against the network `onnx` and a VNN-LIB or NCubeV property.
pub fn check_property(
    onnx: &[u8],
    prop: Property,
    cert: &[u8],
    opts: &Options,
) -> Result<Summary, Invalid> {
    let internal = |what: String| invalid(Kind::Certificate, "")(format!("internal error: {what}"));
    std::thread::scope(|s| {
        let t = std::thread::Builder::new()
            .stack_size(stack_for(cert::depth(cert)))
            .spawn_scoped(s, || check_here(onnx, prop, cert, opts))
            .map_err(|e| internal(format!("cannot start the checking thread: {e}")))?;
        t.join()
            .map_err(|_| internal("the checking thread panicked".into()))?
    })
}

/// The property as the coverage check needs it.
enum Spec {
    Dnf(Vec<Vec<atom::Atom>>),
    Poly(ncubev::PolySpec),
}

/// [`check`] on the current thread, which must have the stack of [`stack_for`].
fn check_here(
    onnx: &[u8],
    prop: Property,
    cert: &[u8],
    opts: &Options,
) -> Result<Summary, Invalid> {
    let t0 = Instant::now();
    let net = onnx::read(onnx).map_err(invalid(Kind::Network, ""))?;
    let (inputs, outputs, spec) = match prop {
        Property::Vnnlib(t) => {
            let s = vnnlib::read(t).map_err(invalid(Kind::Spec, ""))?;
            (s.inputs, s.outputs, Spec::Dnf(s.dnf))
        }
        Property::Ncubev {
            formula,
            fixed,
            mapping,
        } => {
            let s = ncubev::read(formula, fixed, mapping).map_err(invalid(Kind::Spec, ""))?;
            (s.inputs, s.outputs, Spec::Poly(s))
        }
    };
    if (inputs, outputs) != (net.inputs, net.outputs()) {
        return Err(invalid(Kind::Spec, "")(format!(
            "the property declares {} inputs and {} outputs, the network has {} and {}",
            inputs,
            outputs,
            net.inputs,
            net.outputs()
        )));
    }
    let cert_err = |at: &'static str| invalid(Kind::Certificate, at);
    let (h, body) = cert::open(cert, onnx, &prop.bytes()).map_err(cert_err("header"))?;
    let shape: Vec<(usize, bool)> = net.layers.iter().map(|l| (l.outputs(), l.relu)).collect();
    if h.network.inputs != net.inputs || h.network.layers != shape {
        return Err(cert_err("header")(format!(
            "the network is {} inputs, layers {:?}; the header says {} inputs, layers {:?}",
            net.inputs, shape, h.network.inputs, h.network.layers
        )));
    }
    let depth = cert::depth(body);
    if depth > cert::MAX_DEPTH {
        return Err(cert_err("body")(format!(
            "nests {depth} levels deep, more than {}",
            cert::MAX_DEPTH
        )));
    }
    let body = cert::body(body).map_err(cert_err(""))?;
    let mut groups = Vec::new();
    for (g, group) in body.groups.iter().enumerate() {
        let atoms = group
            .atoms(net.inputs, net.outputs())
            .map_err(|(at, reason)| Invalid {
                kind: Kind::Certificate,
                at: format!("group {g} / {at}"),
                reason,
            })?;
        groups.push(atoms);
    }
    let (dnf_conjunctions, cover_counts) = match (&spec, &body.cover) {
        (Spec::Dnf(dnf), None) => {
            let claims: Vec<cover::Claim> = groups
                .iter()
                .map(|(input, disjuncts)| cover::Claim { input, disjuncts })
                .collect();
            cover::check(dnf, &claims).map_err(cert_err("coverage"))?;
            (dnf.len(), None)
        }
        (Spec::Poly(p), Some(c)) => {
            let counts = poly::check(p, c, &groups).map_err(|(at, reason)| Invalid {
                kind: Kind::Certificate,
                at: format!("cover / {at}"),
                reason,
            })?;
            (0, Some(counts))
        }
        (Spec::Dnf(_), Some(_)) => {
            return Err(cert_err("body")(
                "a cover tree, but the property is VNN-LIB".into(),
            ))
        }
        (Spec::Poly(_), None) => {
            return Err(cert_err("body")(
                "no cover tree, but the property is polynomial (NCubeV)".into(),
            ))
        }
    };
    let mut counts = check::Counts::default();
    let allow_regions = h.verdict == "regions";
    // The groups are independent claims: walked on `threads` threads, results taken in group
    // order (the first failing group is the one reported, as in a sequential walk).
    let threads = match opts.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    }
    .min(groups.len().max(1));
    let slots: Vec<std::sync::Mutex<Option<Result<check::Counts, Invalid>>>> = (0..groups.len())
        .map(|_| std::sync::Mutex::new(None))
        .collect();
    let walk_group = |g: usize| {
        let (input, disjuncts) = &groups[g];
        let walk = check::Walk::group(
            &net,
            input,
            disjuncts.clone(),
            &body.groups[g].root,
            check::Counts::default(),
            opts.float_tier,
            allow_regions,
        );
        walk.map_err(|f| Invalid {
            kind: Kind::Certificate,
            at: format!("group {g} / {}", f.at),
            reason: f.reason,
        })
    };
    let failed = std::sync::atomic::AtomicUsize::new(usize::MAX);
    std::thread::scope(|s| {
        for t in 0..threads {
            let (slots, walk_group, failed) = (&slots, &walk_group, &failed);
            let spawned = std::thread::Builder::new()
                .stack_size(stack_for(depth))
                .spawn_scoped(s, move || {
                    for g in (t..slots.len()).step_by(threads) {
                        // Past a failed group nothing later is reported.
                        if g > failed.load(std::sync::atomic::Ordering::Relaxed) {
                            break;
                        }
                        let r = walk_group(g);
                        if r.is_err() {
                            failed.fetch_min(g, std::sync::atomic::Ordering::Relaxed);
                        }
                        *slots[g].lock().expect("lock") = Some(r);
                    }
                });
            if spawned.is_err() {
                // No thread: this share is walked here, after the others.
                for g in (t..slots.len()).step_by(threads) {
                    *slots[g].lock().expect("lock") = Some(walk_group(g));
                }
            }
        }
    });
    for (g, slot) in slots.into_iter().enumerate() {
        let Some(r) = slot.into_inner().expect("lock") else {
            // Not walked: a group before it failed and was reported above.
            continue;
        };
        let c = r?;
        counts.nodes += c.nodes;
        counts.leaves += c.leaves;
        counts.farkas += c.farkas;
        counts.bound_checks += c.bound_checks;
        counts.excludes += c.excludes;
        counts.exact_excludes += c.exact_excludes;
        counts.regions.extend(c.regions.into_iter().map(|mut r| {
            r.path = format!("group {g} / {}", r.path);
            r
        }));
    }
    Ok(Summary {
        regions: counts.regions.clone(),
        groups: body.groups.len(),
        dnf_conjunctions,
        nodes: counts.nodes,
        leaves: counts.leaves,
        farkas_checks: counts.farkas,
        bound_checks: counts.bound_checks,
        excludes: counts.excludes,
        exact_excludes: counts.exact_excludes,
        cover: cover_counts,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// A gzip-compressed certificate (magic bytes `1f 8b`) decompressed, at most 4 GiB of it;
/// anything else as it is.
pub fn gunzip(path: &str, bytes: Vec<u8>) -> Result<Vec<u8>, String> {
    use std::io::Read;
    const LIMIT: u64 = 4 << 30;
    if !bytes.starts_with(&[0x1f, 0x8b]) {
        return Ok(bytes);
    }
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(bytes.as_slice())
        .take(LIMIT + 1)
        .read_to_end(&mut out)
        .map_err(|e| format!("{path}: not a valid gzip file: {e}"))?;
    if out.len() as u64 > LIMIT {
        return Err(format!("{path}: decompresses to more than 4 GiB"));
    }
    Ok(out)
}

#[cfg(test)]
mod gzip_tests {
    use super::gunzip;
    use std::io::Write;

    fn gz(bytes: &[u8]) -> Vec<u8> {
        let mut z = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        z.write_all(bytes).unwrap();
        z.finish().unwrap()
    }

    #[test]
    fn plain_files_pass_and_gzip_files_are_decompressed() {
        let text = b"{\"format\":\"dlguard-certificate\"}\n{}".to_vec();
        assert_eq!(gunzip("c", text.clone()).unwrap(), text);
        assert_eq!(gunzip("c.gz", gz(&text)).unwrap(), text);
    }

    #[test]
    fn broken_gzip_is_an_error_naming_the_file() {
        let mut z = gz(&[7u8; 4096]);
        z.truncate(z.len() / 2);
        let e = gunzip("cert.gz", z).unwrap_err();
        assert!(e.starts_with("cert.gz: not a valid gzip file"), "{e}");
        let e = gunzip("x.gz", vec![0x1f, 0x8b, 0, 1, 2]).unwrap_err();
        assert!(e.contains("x.gz"), "{e}");
    }
}
