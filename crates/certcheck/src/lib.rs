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
    pub seconds: f64,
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
}

impl Default for Options {
    fn default() -> Options {
        Options { float_tier: true }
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
    let internal = |what: String| invalid(Kind::Certificate, "")(format!("internal error: {what}"));
    std::thread::scope(|s| {
        let t = std::thread::Builder::new()
            .stack_size(stack_for(cert::depth(cert)))
            .spawn_scoped(s, || check_here(onnx, vnnlib, cert, opts))
            .map_err(|e| internal(format!("cannot start the checking thread: {e}")))?;
        t.join()
            .map_err(|_| internal("the checking thread panicked".into()))?
    })
}

/// [`check`] on the current thread, which must have the stack of [`stack_for`].
fn check_here(onnx: &[u8], vnnlib: &str, cert: &[u8], opts: &Options) -> Result<Summary, Invalid> {
    let t0 = Instant::now();
    let net = onnx::read(onnx).map_err(invalid(Kind::Network, ""))?;
    let spec = vnnlib::read(vnnlib).map_err(invalid(Kind::Spec, ""))?;
    if (spec.inputs, spec.outputs) != (net.inputs, net.outputs()) {
        return Err(invalid(Kind::Spec, "")(format!(
            "the property declares {} inputs and {} outputs, the network has {} and {}",
            spec.inputs,
            spec.outputs,
            net.inputs,
            net.outputs()
        )));
    }
    let cert_err = |at: &'static str| invalid(Kind::Certificate, at);
    let (h, body) = cert::open(cert, onnx, vnnlib.as_bytes()).map_err(cert_err("header"))?;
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
    let claims: Vec<cover::Claim> = groups
        .iter()
        .map(|(input, disjuncts)| cover::Claim { input, disjuncts })
        .collect();
    cover::check(&spec.dnf, &claims).map_err(cert_err("coverage"))?;
    let mut counts = check::Counts::default();
    let allow_regions = h.verdict == "regions";
    for (g, ((input, disjuncts), group)) in groups.into_iter().zip(&body.groups).enumerate() {
        let before = counts.regions.len();
        let walk = check::Walk::group(
            &net,
            &input,
            disjuncts,
            &group.root,
            counts,
            opts.float_tier,
            allow_regions,
        );
        counts = walk.map_err(|f| Invalid {
            kind: Kind::Certificate,
            at: format!("group {g} / {}", f.at),
            reason: f.reason,
        })?;
        for r in &mut counts.regions[before..] {
            r.path = format!("group {g} / {}", r.path);
        }
    }
    Ok(Summary {
        regions: counts.regions.clone(),
        groups: body.groups.len(),
        dnf_conjunctions: spec.dnf.len(),
        nodes: counts.nodes,
        leaves: counts.leaves,
        farkas_checks: counts.farkas,
        bound_checks: counts.bound_checks,
        excludes: counts.excludes,
        exact_excludes: counts.exact_excludes,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
