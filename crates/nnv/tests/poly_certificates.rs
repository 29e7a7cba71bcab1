//! Certificates of polynomial specifications (docs/certificate.md, "Polynomial
//! specifications"): written by `verify_poly` with `certificate`, checked by the independent
//! `certcheck` with its own NCubeV reader. On small networks with quadratic properties (every
//! step kind: tile bisections, decided literals, pruned branches, McCormick products, open
//! regions), on the artifact's improved network, and against mutants that must be rejected.

use logic::ncubev::{Source, Spec};
use nn::Network;
use nnv::poly::{verify_poly, PolyOptions, PolyOutcome, PolyProgress, PolyRegion, PolySpec};
use serde_json::Value;
use std::sync::Mutex;

mod random;
use random::{random_net, Rng};

/// A property's three NCubeV files.
struct Property {
    formula: String,
    fixed: String,
    mapping: String,
}

impl Property {
    fn bytes(&self) -> Vec<u8> {
        [
            self.formula.as_bytes(),
            self.fixed.as_bytes(),
            self.mapping.as_bytes(),
        ]
        .join(&0u8)
    }

    fn spec(&self) -> PolySpec {
        let src = |name, text| Source { name, text };
        let spec = Spec::load(
            src("formula", &self.formula),
            src("fixed", &self.fixed),
            src("mapping", &self.mapping),
        )
        .unwrap();
        PolySpec::from_ncubev(&spec).unwrap()
    }

    fn check(&self, onnx: &[u8], cert: &[u8]) -> Result<certcheck::Summary, certcheck::Invalid> {
        certcheck::check_property(
            onnx,
            certcheck::Property::Ncubev {
                formula: &self.formula,
                fixed: &self.fixed,
                mapping: &self.mapping,
            },
            cert,
            &certcheck::Options::default(),
        )
    }
}

/// Verifies with a certificate; the outcome, the regions and the certificate file.
fn certify(
    net: &Network,
    p: &Property,
    opts: PolyOptions,
) -> (PolyOutcome, Vec<PolyRegion>, Vec<u8>) {
    let regions = Mutex::new(Vec::new());
    let out = verify_poly(
        net,
        &p.spec(),
        &PolyOptions {
            certificate: true,
            threads: 1,
            ..opts
        },
        &nnv::lp::MicroLp,
        &PolyProgress::default(),
        &|r: &PolyRegion| regions.lock().unwrap().push(r.clone()),
    )
    .unwrap();
    let onnx = nn::onnx::to_bytes(net, nn::onnx::ExportPrecision::Auto);
    let body = match &out.proof {
        Some(Ok(b)) => b.clone(),
        other => panic!("no certificate: {other:?}"),
    };
    let layers: Vec<(usize, bool)> = net.layers.iter().map(|l| (l.outputs, l.relu)).collect();
    let cert = nnv::cert::write(&body, net.input_dim(), &layers, &onnx, &p.bytes()).unwrap();
    (out, regions.into_inner().unwrap(), cert)
}

fn disk_property(radius2: &str) -> Property {
    Property {
        formula: format!(
            "(-1 <= a & a <= 1 & -1 <= b & b <= 1 & a^2 + b^2 <= {radius2} & a*b <= 0.25) -> (o1 >= o2 | a + b >= 1.5)"
        ),
        fixed: String::new(),
        mapping: "\"a\" => (Input,1),\n\"b\" => (Input,2),\n\"o1\" => (Output,1),\n\"o2\" => (Output,2)\n".into(),
    }
}

#[test]
fn certificates_of_small_quadratic_properties_are_valid() {
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    let mut checked = 0;
    for k in 0..12 {
        let n = random_net(&mut r, 2, &[6, 5], 2);
        let p = disk_property(if k % 2 == 0 { "0.5" } else { "0.9" });
        let onnx = nn::onnx::to_bytes(&n, nn::onnx::ExportPrecision::Auto);
        let (out, _, cert) = certify(&n, &p, PolyOptions::default());
        let s = p
            .check(&onnx, &cert)
            .unwrap_or_else(|e| panic!("network {k}: {e}"));
        let cover = s.cover.clone().expect("a cover");
        assert!(cover.leaves > 0 || out.verdict == "safe", "network {k}");
        // Safe from the engine alone: no open region; otherwise every leaf is one.
        let engine_safe = out.leaf_regions == 0;
        assert_eq!(s.regions.is_empty(), engine_safe, "network {k}");
        checked += 1;
    }
    assert_eq!(checked, 12);
}

/// A certificate's header and body as JSON.
fn split(cert: &[u8]) -> (Value, Value) {
    let nl = cert.iter().position(|&b| b == b'\n').unwrap();
    (
        serde_json::from_slice(&cert[..nl]).unwrap(),
        serde_json::from_slice(&cert[nl + 1..]).unwrap(),
    )
}

/// The certificate with `body` and a header whose body length and hash match it (so that only
/// the semantic checks can reject it).
fn rebuild(header: &Value, body: &Value) -> Vec<u8> {
    let body = serde_json::to_vec(body).unwrap();
    let mut h = header.clone();
    h["body"]["bytes"] = body.len().into();
    h["body"]["fnv64"] = format!("{:016x}", certcheck::fnv64(&body)).into();
    let mut out = serde_json::to_vec(&h).unwrap();
    out.push(b'\n');
    out.extend_from_slice(&body);
    out
}

/// JSON pointers of every cover node (`/cover/root`, `/cover/root/end/case/pos`, ...).
fn cover_nodes(v: &Value, at: String, out: &mut Vec<String>) {
    out.push(at.clone());
    if let Some(c) = v["end"].get("case") {
        for side in ["pos", "neg"] {
            cover_nodes(&c[side], format!("{at}/end/case/{side}"), out);
        }
    }
}

/// `text` (a number of the format) plus `2^-k`, exactly, as `P/Q`.
fn plus_pow2(text: &str, k: u32) -> String {
    let v = certcheck::number::parse_rational(text).unwrap();
    let d = num_rational::BigRational::new(1.into(), num_bigint::BigInt::from(1u64 << k));
    let s = v + d;
    format!("{}/{}", s.numer(), s.denom())
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Mutation {
    /// A product's or square's multiplier moved by `2^-20` (the identity no longer holds).
    Multiplier,
    /// A relaxation row's constant raised by `2^-12` (the remainder turns negative).
    RowConstant,
    /// A tangent square's point moved by `2^-12`.
    TangentPoint,
    /// A relaxation whose literal was assumed on the other side of its case.
    Literal,
    /// A case's two sides swapped.
    SwapSides,
    /// A step dropped.
    DropStep,
    /// A leaf sent to another group.
    OtherGroup,
}

impl Mutation {
    /// Mutants that can never be a proof (the others often are not, but may be).
    fn must_fail(self) -> bool {
        matches!(
            self,
            Mutation::Multiplier | Mutation::RowConstant | Mutation::TangentPoint
        )
    }
}

fn mutants(body: &Value) -> Vec<(Mutation, Value)> {
    let mut nodes = Vec::new();
    cover_nodes(&body["cover"]["root"], "/cover/root".into(), &mut nodes);
    let mut out = Vec::new();
    let n_groups = body["groups"].as_array().unwrap().len();
    for at in &nodes {
        let node = body.pointer(at).unwrap();
        let steps = node["steps"].as_array().unwrap();
        for (s, step) in steps.iter().enumerate() {
            let p = format!("{at}/steps/{s}");
            let mut m = body.clone();
            m.pointer_mut(at).unwrap()["steps"]
                .as_array_mut()
                .unwrap()
                .remove(s);
            out.push((Mutation::DropStep, m));
            let Some(r) = step.get("relax") else { continue };
            let k = r["row"]["k"].as_str().unwrap();
            let mut m = body.clone();
            m.pointer_mut(&format!("{p}/relax/row/k"))
                .unwrap()
                .clone_from(&Value::String(plus_pow2(k, 12)));
            out.push((Mutation::RowConstant, m));
            for (list, kind) in [
                ("products", Mutation::Multiplier),
                ("squares", Mutation::Multiplier),
            ] {
                for (i, _) in r[list].as_array().unwrap().iter().enumerate() {
                    let q = format!("{p}/relax/{list}/{i}/0");
                    let l = body.pointer(&q).unwrap().as_str().unwrap();
                    let mut m = body.clone();
                    *m.pointer_mut(&q).unwrap() = Value::String(plus_pow2(l, 20));
                    out.push((kind, m));
                }
            }
            for (i, sq) in r["squares"].as_array().unwrap().iter().enumerate() {
                let k = sq[1]["k"].as_str().unwrap();
                let mut m = body.clone();
                *m.pointer_mut(&format!("{p}/relax/squares/{i}/1/k"))
                    .unwrap() = Value::String(plus_pow2(k, 12));
                out.push((Mutation::TangentPoint, m));
            }
            let lit = r["lit"].as_u64().unwrap();
            if lit > 0 {
                let mut m = body.clone();
                *m.pointer_mut(&format!("{p}/relax/lit")).unwrap() = (lit - 1).into();
                out.push((Mutation::Literal, m));
            }
        }
        if node["end"].get("case").is_some() {
            let mut m = body.clone();
            let c = m.pointer_mut(&format!("{at}/end/case")).unwrap();
            let pos = c["pos"].take();
            c["pos"] = c["neg"].take();
            c["neg"] = pos;
            out.push((Mutation::SwapSides, m));
        }
        if let Some(g) = node["end"].get("group").and_then(Value::as_u64) {
            let mut m = body.clone();
            m.pointer_mut(at).unwrap()["end"]["group"] = ((g as usize + 1) % n_groups).into();
            out.push((Mutation::OtherGroup, m));
        }
    }
    out
}

#[test]
fn every_mutant_of_a_cover_that_cannot_be_a_proof_is_rejected() {
    let mut r = Rng(0x5851_f42d_4c95_7f2d);
    let mut counts: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
    for k in 0..4 {
        let n = random_net(&mut r, 2, &[6, 5], 2);
        let p = disk_property(if k % 2 == 0 { "0.5" } else { "0.9" });
        let onnx = nn::onnx::to_bytes(&n, nn::onnx::ExportPrecision::Auto);
        let (_, _, cert) = certify(&n, &p, PolyOptions::default());
        assert!(p.check(&onnx, &cert).is_ok());
        let (header, body) = split(&cert);
        // The unmutated body, rebuilt, is still valid (the rebuilding is not what rejects).
        assert!(p.check(&onnx, &rebuild(&header, &body)).is_ok());
        for (kind, m) in mutants(&body) {
            let rejected = p.check(&onnx, &rebuild(&header, &m)).is_err();
            let e = counts.entry(format!("{kind:?}")).or_default();
            e.0 += 1;
            e.1 += usize::from(rejected);
            if kind.must_fail() {
                assert!(rejected, "network {k}: a {kind:?} mutant was accepted");
            }
        }
        // Truncated: rejected by the length check.
        assert!(p.check(&onnx, &cert[..cert.len() - 1]).is_err());
    }
    println!("rejected / generated per mutation: {counts:?}");
    for kind in ["Multiplier", "RowConstant", "TangentPoint", "DropStep"] {
        assert!(
            counts.get(kind).is_some_and(|c| c.0 > 0),
            "no {kind} mutant generated"
        );
    }
}

/// A certificate that claims more than holds: the cover of a property the network satisfies
/// only in part, checked against a *stronger* property (smaller disk in the postcondition
/// reading), must be rejected — here, the same certificate against a property whose unsafe set
/// is larger.
#[test]
fn a_certificate_does_not_transfer_to_a_larger_unsafe_set() {
    let mut r = Rng(0x2545_f491_4f6c_dd1d);
    let mut tried = 0;
    for _ in 0..6 {
        let n = random_net(&mut r, 2, &[6, 5], 2);
        let small = disk_property("0.5");
        let large = disk_property("0.9");
        let onnx = nn::onnx::to_bytes(&n, nn::onnx::ExportPrecision::Auto);
        let (_, _, cert) = certify(&n, &small, PolyOptions::default());
        let (header, body) = split(&cert);
        // Re-hash for the larger property's files, so that only the cover can reject it.
        let mut h = header.clone();
        h["spec"]["fnv64"] = format!("{:016x}", certcheck::fnv64(&large.bytes())).into();
        let moved = rebuild(&h, &body);
        assert!(
            large.check(&onnx, &moved).is_err(),
            "a cover of a^2 + b^2 <= 0.5 was accepted for a^2 + b^2 <= 0.9"
        );
        tried += 1;
    }
    assert_eq!(tried, 6);
}

#[test]
#[ignore = "slow: the artifact's improved network, all regions (about 40 s in release)"]
fn the_improved_abz_networks_all_regions_certificate_is_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/abz25");
    if !dir.exists() {
        println!("SKIP: {} is absent", dir.display());
        return;
    }
    let rd = |p: &str| std::fs::read_to_string(dir.join(p)).unwrap();
    let p = Property {
        formula: rd("spec/formula-var-cars-arbitrary-cars"),
        fixed: rd("spec/fixed-bmin"),
        mapping: rd("spec/mapping"),
    };
    let onnx = std::fs::read(dir.join("nets/nn_small_improved-ld-adjusted.onnx")).unwrap();
    let n = nn::onnx::from_bytes(&onnx).unwrap();
    let opts = PolyOptions {
        settings: nnv::Settings {
            exact_leaves: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let regions = Mutex::new(Vec::new());
    let out = verify_poly(
        &n,
        &p.spec(),
        &PolyOptions {
            certificate: true,
            threads: 0,
            ..opts
        },
        &nnv::simplex::DenseSimplex,
        &PolyProgress::default(),
        &|r: &PolyRegion| regions.lock().unwrap().push(r.clone()),
    )
    .unwrap();
    let body = out.proof.clone().unwrap().unwrap();
    let layers: Vec<(usize, bool)> = n.layers.iter().map(|l| (l.outputs, l.relu)).collect();
    let cert = nnv::cert::write(&body, n.input_dim(), &layers, &onnx, &p.bytes()).unwrap();
    let s = p.check(&onnx, &cert).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(out.verdict, "unsafe");
    // Every engine piece is an open region; every certain region's witness lies in one.
    assert_eq!(s.regions.len() as u64, out.engine_pieces);
    assert!(out.certain > 0 && s.cover.unwrap().leaves == out.cubes as u64);
}
