//! Proof certificates (`nnv::cert`) checked by the independent checker (`dlguard-certcheck`) on
//! random small networks:
//! * differential: every `unsat` verdict's certificate is valid and the MILP confirms the
//!   verdict; the same certificate claiming a property that the whole input box violates is
//!   rejected;
//! * mutations: every mutant of a valid certificate whose hash was not updated is rejected, and
//!   so is every *semantic* mutant (hashes recomputed) of a kind that cannot stay a proof (a
//!   flipped phase, a dropped exclusion or leaf premise, an end replaced by "excluded", a
//!   dropped disjunct, a truncated body); the other kinds (a multiplier moved by one ulp or by
//!   a factor `1 - 2^-k`, swapped premises) may stay valid proofs and are counted.

mod common;
mod random;

use nn::Network;
use nnv::{Mode, Options, Settings, Verdict};
use num_traits::{Signed, Zero};
use random::*;
use serde_json::Value;

/// The property as VNN-LIB text: the box and the disjunction of `g · y <= h` conjunctions.
fn vnnlib(boxes: &[(f64, f64)], disjuncts: &[Atoms], n_out: usize) -> String {
    let mut t = String::new();
    for i in 0..boxes.len() {
        t += &format!("(declare-const X_{i} Real)\n");
    }
    for j in 0..n_out {
        t += &format!("(declare-const Y_{j} Real)\n");
    }
    for (i, (l, h)) in boxes.iter().enumerate() {
        t += &format!("(assert (>= X_{i} {l}))\n(assert (<= X_{i} {h}))\n");
    }
    t += "(assert (or\n";
    for atoms in disjuncts {
        t += "  (and";
        for (g, h) in atoms {
            let terms: Vec<String> = g
                .iter()
                .enumerate()
                .map(|(j, c)| format!("(* {c} Y_{j})"))
                .collect();
            t += &format!(" (<= (+ {}) {h})", terms.join(" "));
        }
        t += ")\n";
    }
    t + "))\n"
}

struct Case {
    onnx: Vec<u8>,
    text: String,
    net: Network,
    spec: nnv::Spec,
    boxes: Vec<(f64, f64)>,
    disjuncts: Vec<Atoms>,
}

fn case(rng: &mut Rng, k: usize) -> Case {
    let n_in = 1 + k % 3;
    let hidden: Vec<usize> = (0..1 + k % 2)
        .map(|_| 2 + (rng.next() * 4.0) as usize)
        .collect();
    let n_out = 1 + (rng.next() * 3.0) as usize;
    let net = random_net(rng, n_in, &hidden, n_out);
    let (_, boxes, disjuncts) = random_spec(rng, &net);
    let text = vnnlib(&boxes, &disjuncts, n_out);
    let spec =
        nnv::vnnlib::parse("case.vnnlib", &text).unwrap_or_else(|d| panic!("{}", d.render()));
    let onnx = nn::onnx::to_bytes(&net, nn::onnx::ExportPrecision::Auto);
    Case {
        onnx,
        text,
        net,
        spec,
        boxes,
        disjuncts,
    }
}

/// Verifies with a certificate: the verdict and, for unsat, the certificate's bytes.
fn certify(c: &Case, exact_search: bool) -> (Verdict, Option<Vec<u8>>) {
    let mut settings = Settings::default();
    if exact_search {
        // Leaves, fixes and splits instead of exclusions by the over-approximation.
        settings.overapprox = false;
        settings.input_split_depth = 0;
        settings.sample_first = 0;
        settings.attack_restarts = 0;
    }
    let options = Options {
        mode: Mode::FirstCounterexample,
        threads: 1,
        timeout: Some(std::time::Duration::from_secs(60)),
        settings,
        certificate: true,
    };
    let (o, _) = common::run_with(&c.net, &c.spec, &options);
    let layers: Vec<(usize, bool)> = c.net.layers.iter().map(|l| (l.outputs, l.relu)).collect();
    let bytes = o.proof.as_ref().map(|body| {
        nnv::cert::write(body, c.net.input_dim(), &layers, &c.onnx, c.text.as_bytes()).unwrap()
    });
    (o.verdict, bytes)
}

fn check(c: &Case, cert: &[u8]) -> Result<certcheck::Summary, certcheck::Invalid> {
    certcheck::check(&c.onnx, &c.text, cert)
}

/// A certificate's header and body as JSON.
fn split(cert: &[u8]) -> (Value, Value) {
    let nl = cert.iter().position(|&b| b == b'\n').unwrap();
    (
        serde_json::from_slice(&cert[..nl]).unwrap(),
        serde_json::from_slice(&cert[nl + 1..]).unwrap(),
    )
}

/// The certificate with `body` (serialised) and a header whose body length and hash match it
/// (and whose spec hash matches `spec`).
fn rebuild(header: &Value, body: &[u8], spec: &str) -> Vec<u8> {
    let mut h = header.clone();
    h["body"]["bytes"] = body.len().into();
    h["body"]["fnv64"] = format!("{:016x}", certcheck::fnv64(body)).into();
    h["spec"]["fnv64"] = format!("{:016x}", certcheck::fnv64(spec.as_bytes())).into();
    let mut out = serde_json::to_vec(&h).unwrap();
    out.push(b'\n');
    out.extend_from_slice(body);
    out
}

#[test]
fn certificates_of_unsat_verdicts_are_valid_and_milp_confirms_them() {
    let mut rng = Rng(0x5eed_cafe_0000_0001);
    let (mut unsat, mut sat, mut forged) = (0, 0, 0);
    // Certificates with an exclusion by the search's cached next-layer bounds (`next_relax`).
    let mut cached = 0;
    for k in 0..90 {
        let c = case(&mut rng, k);
        let t = c
            .disjuncts
            .iter()
            .map(|d| milp_min_violation(&c.net, &c.boxes, d))
            .fold(f64::INFINITY, f64::min);
        for exact_search in [false, true] {
            let (verdict, cert) = certify(&c, exact_search);
            let Some(cert) = cert else {
                assert_ne!(
                    verdict,
                    Verdict::Unsat,
                    "case {k}: unsat without a certificate"
                );
                if verdict == Verdict::Sat && !exact_search {
                    sat += 1;
                }
                continue;
            };
            assert_eq!(verdict, Verdict::Unsat);
            let s = check(&c, &cert).unwrap_or_else(|e| panic!("case {k}: invalid: {e}"));
            assert!(s.nodes >= 1);
            // The checker's exact rules alone accept it too (the float tier only saves time).
            let exact = certcheck::Options {
                float_tier: false,
                threads: 1,
            };
            certcheck::check_with(&c.onnx, &c.text, &cert, &exact)
                .unwrap_or_else(|e| panic!("case {k}: invalid by the exact rules: {e}"));
            assert!(
                t > -1e-6,
                "case {k}: a valid certificate, but the MILP finds violation {t}"
            );
            if !exact_search {
                unsat += 1;
            }
            cached += usize::from(String::from_utf8_lossy(&cert).contains("next_relax"));
            // The same proof tree, claiming every disjunct's atoms with 1000 added to their
            // right-hand sides (the networks' outputs here stay far below): the whole box is then
            // unsafe, so no certificate of it can be valid.
            let (header, mut body) = split(&cert);
            let mut weak = Vec::new();
            for g in body["groups"].as_array_mut().unwrap() {
                for d in g["disjuncts"].as_array_mut().unwrap() {
                    let mut atoms = Vec::new();
                    for a in d.as_array_mut().unwrap() {
                        let k0: f64 = a["k"].as_str().unwrap().parse().unwrap();
                        a["k"] = format!("{}", k0 - 1000.0).into();
                        atoms.push(a.clone());
                    }
                    weak.push(atoms);
                }
            }
            let mut text = String::new();
            for i in 0..c.boxes.len() {
                text += &format!("(declare-const X_{i} Real)\n");
            }
            for j in 0..c.net.output_dim() {
                text += &format!("(declare-const Y_{j} Real)\n");
            }
            for (i, (l, h)) in c.boxes.iter().enumerate() {
                text += &format!("(assert (>= X_{i} {l}))\n(assert (<= X_{i} {h}))\n");
            }
            text += "(assert (or";
            for atoms in &weak {
                text += " (and";
                for a in atoms {
                    let mut terms: Vec<String> = a["y"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|p| format!("(* {} Y_{})", p[1].as_str().unwrap(), p[0]))
                        .collect();
                    terms.push(a["k"].as_str().unwrap().to_string());
                    text += &format!(" (<= (+ {}) 0)", terms.join(" "));
                }
                text += ")";
            }
            text += "))\n";
            let bytes = serde_json::to_vec(&body).unwrap();
            let forged_cert = rebuild(&header, &bytes, &text);
            let r = certcheck::check(&c.onnx, &text, &forged_cert);
            assert!(
                r.is_err(),
                "case {k}: a certificate of a false property was accepted"
            );
            forged += 1;
        }
    }
    eprintln!(
        "certificates: {unsat} unsat (valid, MILP agrees), {sat} sat, {forged} forged rejected, \
         {cached} with next_relax"
    );
    assert!(
        unsat >= 20 && sat >= 10,
        "too one-sided: {unsat} unsat / {sat} sat"
    );
    assert!(
        cached >= 5,
        "only {cached} certificates use the cached next-layer bounds"
    );
}

/// What a mutation did, for the counts.
#[derive(Clone, Copy, PartialEq, Eq, Debug, PartialOrd, Ord)]
enum Kind {
    // Cannot stay a proof.
    FlipFixPhase,
    DropExclusion,
    DropLeafPremise,
    EndToExcluded,
    DropDisjunct,
    TruncateBody,
    // May stay a proof.
    MultiplierUlp,
    MultiplierHalf,
    MultiplierTiny,
    SwapPremises,
    SwapSplitChildren,
}

impl Kind {
    fn must_fail(self) -> bool {
        self < Kind::MultiplierUlp
    }
}

/// Every node of the body (JSON pointers), with its steps and end.
fn nodes(v: &Value, at: String, out: &mut Vec<String>) {
    out.push(at.clone());
    if let Some(steps) = v["steps"].as_array() {
        for (i, s) in steps.iter().enumerate() {
            for key in ["split_one", "input_split_one"] {
                if s.get(key).is_some() {
                    nodes(&s[key]["other"], format!("{at}/steps/{i}/{key}/other"), out);
                }
            }
        }
    }
    for (key, kids) in [
        ("split", ["active", "inactive"]),
        ("input_split", ["low", "high"]),
    ] {
        if v["end"].get(key).is_some() {
            for kid in kids {
                nodes(&v["end"][key][kid], format!("{at}/end/{key}/{kid}"), out);
            }
        }
    }
}

/// The multiplier vectors of the body (pointers to sparse vectors).
fn vectors(body: &Value, node_ptrs: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    for p in node_ptrs {
        let n = body.pointer(p).unwrap();
        for (i, s) in n["steps"].as_array().unwrap().iter().enumerate() {
            if s.get("fix").is_some() && !s["fix"]["y"].as_array().unwrap().is_empty() {
                out.push(format!("{p}/steps/{i}/fix/y"));
            }
            if s.pointer("/exclude/by/y").is_some() {
                out.push(format!("{p}/steps/{i}/exclude/by/y"));
            }
        }
        if let Some(l) = n["end"].get("leaf") {
            for j in 0..l.as_array().unwrap().len() {
                out.push(format!("{p}/end/leaf/{j}/1"));
            }
        }
        if n["end"].get("empty").is_some() {
            out.push(format!("{p}/end/empty"));
        }
    }
    out
}

fn scaled(text: &str, f: impl Fn(f64) -> f64) -> String {
    let (m, e) = text.split_once('p').unwrap();
    let v = m.parse::<f64>().unwrap() * 2f64.powi(e.parse().unwrap());
    nnv::cert::dyadic_text(f(v))
}

/// The mutants of a body, by kind.
fn mutants(body: &Value) -> Vec<(Kind, Value)> {
    let mut out = Vec::new();
    for gi in 0..body["groups"].as_array().unwrap().len() {
        let mut ptrs = Vec::new();
        nodes(
            &body["groups"][gi]["root"],
            format!("/groups/{gi}/root"),
            &mut ptrs,
        );
        let mut add = |kind: Kind, f: &dyn Fn(&mut Value)| {
            let mut m = body.clone();
            f(&mut m);
            if &m != body {
                out.push((kind, m));
            }
        };
        for p in &ptrs {
            let n = body.pointer(p).unwrap().clone();
            let steps = n["steps"].as_array().unwrap();
            let end = &n["end"];
            let ends_closed = end.get("leaf").is_some() || end == "excluded";
            for (i, s) in steps.iter().enumerate() {
                if s.get("fix").is_some() {
                    add(Kind::FlipFixPhase, &|m| {
                        let ph = m.pointer_mut(&format!("{p}/steps/{i}/fix/phase")).unwrap();
                        *ph = if ph == "active" { "inactive" } else { "active" }.into();
                    });
                }
                if s.get("exclude").is_some() && ends_closed {
                    add(Kind::DropExclusion, &|m| {
                        m.pointer_mut(&format!("{p}/steps"))
                            .unwrap()
                            .as_array_mut()
                            .unwrap()
                            .remove(i);
                    });
                }
            }
            if let Some(l) = end.get("leaf") {
                for j in 0..l.as_array().unwrap().len() {
                    add(Kind::DropLeafPremise, &|m| {
                        let leaf = m.pointer_mut(&format!("{p}/end/leaf")).unwrap();
                        leaf.as_array_mut().unwrap().remove(j);
                    });
                }
            }
            if end.get("leaf").is_some() || end.get("split").is_some() {
                add(Kind::EndToExcluded, &|m| {
                    *m.pointer_mut(&format!("{p}/end")).unwrap() = "excluded".into();
                });
            }
            if end.get("split").is_some() {
                add(Kind::SwapSplitChildren, &|m| {
                    let s = m.pointer_mut(&format!("{p}/end/split")).unwrap();
                    let a = s["active"].take();
                    s["active"] = s["inactive"].take();
                    s["inactive"] = a;
                });
            }
        }
        let vecs = vectors(body, &ptrs);
        for v in &vecs {
            let len = body.pointer(v).unwrap().as_array().unwrap().len();
            for e in 0..len.min(3) {
                let at = format!("{v}/{e}/1");
                for (kind, f) in [
                    (
                        Kind::MultiplierUlp,
                        (|x: f64| x.next_down()) as fn(f64) -> f64,
                    ),
                    (Kind::MultiplierHalf, |x: f64| x * 0.5),
                    (Kind::MultiplierTiny, |x: f64| x * (1.0 - 2f64.powi(-20))),
                ] {
                    add(kind, &|m| {
                        let c = m.pointer_mut(&at).unwrap();
                        *c = scaled(c.as_str().unwrap(), f).into();
                    });
                }
            }
        }
        for w in vecs.windows(2) {
            add(Kind::SwapPremises, &|m| {
                let a = m.pointer(&w[0]).unwrap().clone();
                let b = m.pointer(&w[1]).unwrap().clone();
                *m.pointer_mut(&w[0]).unwrap() = b;
                *m.pointer_mut(&w[1]).unwrap() = a;
            });
        }
        let nd = body["groups"][gi]["disjuncts"].as_array().unwrap().len();
        for d in 0..nd {
            add(Kind::DropDisjunct, &|m| {
                m["groups"][gi]["disjuncts"]
                    .as_array_mut()
                    .unwrap()
                    .remove(d);
            });
        }
    }
    out
}

#[test]
fn every_mutant_that_cannot_be_a_proof_is_rejected() {
    let mut rng = Rng(0x0dd_ba11_5eed_0002);
    let mut counts: std::collections::BTreeMap<Kind, (usize, usize)> = Default::default();
    let (mut raw, mut raw_rejected, mut certs) = (0, 0, 0);
    for k in 0..60 {
        let c = case(&mut rng, k);
        for exact_search in [true, false] {
            let (_, Some(cert)) = certify(&c, exact_search) else {
                continue;
            };
            check(&c, &cert).unwrap_or_else(|e| panic!("case {k}: invalid: {e}"));
            certs += 1;
            let (header, body) = split(&cert);
            let mut all: Vec<(Kind, Vec<u8>)> = mutants(&body)
                .into_iter()
                .map(|(kind, m)| (kind, serde_json::to_vec(&m).unwrap()))
                .collect();
            let text = serde_json::to_vec(&body).unwrap();
            for cut in [1, text.len() / 2, text.len() - 1] {
                all.push((Kind::TruncateBody, text[..cut].to_vec()));
            }
            for (kind, bytes) in all {
                // Raw: the header still describes the original body.
                let mut stale = serde_json::to_vec(&header).unwrap();
                stale.push(b'\n');
                stale.extend_from_slice(&bytes);
                raw += 1;
                raw_rejected += usize::from(check(&c, &stale).is_err());
                // Semantic: the header matches the mutated body.
                let fresh = rebuild(&header, &bytes, &c.text);
                let rejected = check(&c, &fresh).is_err();
                let e = counts.entry(kind).or_default();
                e.0 += 1;
                e.1 += usize::from(rejected);
                assert!(
                    rejected || !kind.must_fail(),
                    "case {k}: a {kind:?} mutant was accepted:\n{}",
                    String::from_utf8_lossy(&bytes)
                );
            }
            // A truncated file (header and all) is rejected too.
            for cut in [0, 10, cert.len() / 2, cert.len() - 1] {
                raw += 1;
                raw_rejected += usize::from(check(&c, &cert[..cut]).is_err());
            }
        }
    }
    eprintln!(
        "mutation tests over {certs} certificates: raw mutants rejected {raw_rejected}/{raw}"
    );
    for (kind, (n, r)) in &counts {
        eprintln!(
            "  {kind:?}: rejected {r}/{n}{}",
            if kind.must_fail() {
                ""
            } else {
                " (may stay a proof)"
            }
        );
    }
    assert_eq!(raw_rejected, raw, "a mutant with a stale hash was accepted");
    for kind in [
        Kind::FlipFixPhase,
        Kind::DropLeafPremise,
        Kind::EndToExcluded,
        Kind::DropExclusion,
    ] {
        assert!(
            counts.get(&kind).is_some_and(|c| c.0 >= 5),
            "too few {kind:?} mutants: {counts:?}"
        );
    }
}

/// Tied outputs: `Y_0` and `Y_1` are the same function (same weights) of a ReLU layer, and the
/// property's unsafe set `Y_0 < Y_1` is exactly empty while the float leaf LP (with its
/// tolerances) keeps it. The exact leaf refutation (an exact Farkas vector over the leaf's
/// rows, the strict atom weighted) proves it `unsat`, with and without a certificate, and the
/// certificate checks; `Y_0 <= Y_1` holds everywhere and is a counterexample instead.
#[test]
fn tied_outputs_are_refuted_exactly() {
    use nn::{Layer, Network};
    let hidden = Layer::from_f64(
        2,
        3,
        vec![1.0, -1.0, -1.0, 1.0, 0.1, 0.3],
        vec![0.0, 0.0, -0.1],
        true,
    )
    .unwrap();
    let out = Layer::from_f64(
        3,
        2,
        vec![0.7, 0.2, -0.3, 0.7, 0.2, -0.3],
        vec![0.05, 0.05],
        false,
    )
    .unwrap();
    let net = Network::new(vec![hidden, out]).unwrap();
    let text = |op: &str| {
        format!(
            "(declare-const X_0 Real)\n(declare-const X_1 Real)\n(declare-const Y_0 Real)\n\
             (declare-const Y_1 Real)\n(assert (>= X_0 0))\n(assert (<= X_0 1))\n\
             (assert (>= X_1 0))\n(assert (<= X_1 1))\n(assert ({op} Y_0 Y_1))\n"
        )
    };
    let onnx = nn::onnx::to_bytes(&net, nn::onnx::ExportPrecision::Auto);
    let case = |op: &str| {
        let text = text(op);
        let spec =
            nnv::vnnlib::parse("tie.vnnlib", &text).unwrap_or_else(|d| panic!("{}", d.render()));
        Case {
            onnx: onnx.clone(),
            text,
            net: net.clone(),
            spec,
            boxes: vec![(0.0, 1.0); 2],
            disjuncts: Vec::new(),
        }
    };
    let strict = case("<");
    for exact_search in [false, true] {
        let (verdict, cert) = certify(&strict, exact_search);
        assert_eq!(verdict, Verdict::Unsat, "exact search {exact_search}");
        let cert = cert.expect("a certificate");
        check(&strict, &cert).unwrap_or_else(|e| panic!("invalid: {e}"));
        // The leaf's proof is the strict atom's weight (a minimum of exactly 0).
        assert!(String::from_utf8_lossy(&cert).contains("leaf"));
    }
    // Without a certificate too.
    let options = Options {
        mode: Mode::FirstCounterexample,
        threads: 1,
        ..Options::default()
    };
    assert_eq!(
        common::run_with(&net, &strict.spec, &options).0.verdict,
        Verdict::Unsat
    );
    // `<=`: every point is a counterexample.
    assert_eq!(certify(&case("<="), false).0, Verdict::Sat);
}

/// Exact pre-activations of every layer at `x` (the test's own forward pass).
fn pre_activations(net: &Network, x: &[nnv::Rational]) -> Vec<Vec<nnv::Rational>> {
    let mut h: Vec<nnv::Rational> = x.to_vec();
    let mut out = Vec::new();
    for l in &net.layers {
        let z: Vec<nnv::Rational> = (0..l.outputs)
            .map(|o| {
                let mut v = q(l.b[o]);
                for (w, hv) in l.row(o).iter().zip(&h) {
                    v += q(*w) * hv;
                }
                v
            })
            .collect();
        h = z
            .iter()
            .map(|v| {
                if l.relu && v.is_negative() {
                    nnv::Rational::zero()
                } else {
                    v.clone()
                }
            })
            .collect();
        out.push(z);
    }
    out
}

/// All-regions runs with a certificate: the checker accepts it, its open regions are the
/// reported ones, and every counterexample found by exact sampling of the box lies in an open
/// region (in its box, with its phases, satisfying its disjunct).
#[test]
fn all_regions_certificates_leave_open_exactly_the_counterexample_regions() {
    let mut rng = Rng(0x0a11_2e61_0005_0003);
    let (mut with_regions, mut sampled_cex) = (0, 0);
    for k in 0..60 {
        let c = case(&mut rng, k);
        let options = Options {
            mode: Mode::AllRegions,
            threads: 1,
            timeout: Some(std::time::Duration::from_secs(60)),
            settings: Settings::default(),
            certificate: true,
        };
        let reported = std::sync::Mutex::new(0usize);
        let progress = nnv::Progress::default();
        let o = nnv::verify(
            &c.net,
            &c.spec,
            &options,
            &nnv::simplex::DenseSimplex,
            &progress,
            &|_r| {
                *reported.lock().unwrap() += 1;
            },
        )
        .unwrap();
        let layers: Vec<(usize, bool)> = c.net.layers.iter().map(|l| (l.outputs, l.relu)).collect();
        let body = o
            .proof
            .as_ref()
            .expect("a finished all-regions run has a certificate");
        let cert =
            nnv::cert::write(body, c.net.input_dim(), &layers, &c.onnx, c.text.as_bytes()).unwrap();
        let s = check(&c, &cert).unwrap_or_else(|e| panic!("case {k}: invalid: {e}"));
        assert_eq!(s.regions.len(), *reported.lock().unwrap(), "case {k}");
        if o.verdict == Verdict::Unsat {
            assert!(s.regions.is_empty());
            continue;
        }
        with_regions += usize::from(!s.regions.is_empty());
        let parse = |v: &Vec<String>| -> Vec<nnv::Rational> {
            v.iter().map(|t| t.parse().unwrap()).collect()
        };
        let regions: Vec<_> = s
            .regions
            .iter()
            .map(|r| (parse(&r.lo), parse(&r.hi), r))
            .collect();
        for _ in 0..300 {
            let x: Vec<nnv::Rational> = c
                .boxes
                .iter()
                .map(|(lo, hi)| {
                    q(*lo)
                        + (q(*hi) - q(*lo))
                            * nnv::Rational::new(((rng.next() * 64.0) as i64).into(), 64.into())
                })
                .collect();
            let z = pre_activations(&c.net, &x);
            let y = z.last().unwrap().clone();
            let sat: Vec<usize> = (0..c.disjuncts.len())
                .filter(|&d| {
                    c.disjuncts[d].iter().all(|(g, h)| {
                        let v: nnv::Rational = g.iter().zip(&y).map(|(g, y)| q(*g) * y).sum();
                        v <= q(*h)
                    })
                })
                .collect();
            if sat.is_empty() || z.iter().flatten().any(|v| v.is_zero()) {
                continue;
            }
            sampled_cex += 1;
            let inside = regions.iter().any(|(lo, hi, r)| {
                sat.contains(&r.disjunct)
                    && x.iter()
                        .zip(lo.iter().zip(hi))
                        .all(|(v, (l, h))| l <= v && v <= h)
                    && c.net
                        .layers
                        .iter()
                        .zip(&z)
                        .filter(|(l, _)| l.relu)
                        .zip(&r.pattern)
                        .all(|((_, zl), p)| {
                            zl.iter().zip(p).all(|(v, p)| (*p == 1) == v.is_positive())
                        })
            });
            assert!(
                inside,
                "case {k}: a counterexample at {x:?} outside every open region"
            );
        }
    }
    eprintln!("all-regions certificates: {with_regions} with open regions, {sampled_cex} sampled counterexamples inside them");
    assert!(
        with_regions >= 10 && sampled_cex >= 200,
        "{with_regions} / {sampled_cex}"
    );
}
