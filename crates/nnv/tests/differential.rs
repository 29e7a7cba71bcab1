//! Differential test on random small networks and random linear properties:
//! * the verdict agrees with an independent MILP (big-M ReLU encoding solved by good_lp's
//!   microlp branch and bound), skipping cases the MILP decides only within 1e-6;
//! * in all-regions mode every region's witness exactly violates the property, and every
//!   densely sampled unsafe point lies in a reported region.

mod common;
mod random;
use common::*;
use nn::{Layer, Network};
use nnv::{Mode, Rational, Verdict};
use random::*;

#[test]
fn random_networks_agree_with_milp() {
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let (mut sat, mut unsat, mut skipped) = (0, 0, 0);
    for case in 0..120 {
        let n_in = 1 + case % 3;
        let hidden: Vec<usize> = (0..1 + case % 2)
            .map(|_| 2 + (rng.next() * 4.0) as usize)
            .collect();
        let n_out = 1 + (rng.next() * 3.0) as usize;
        let net = random_net(&mut rng, n_in, &hidden, n_out);
        let (spec, boxes, disjuncts) = random_spec(&mut rng, &net);
        let t = disjuncts
            .iter()
            .map(|d| milp_min_violation(&net, &boxes, d))
            .fold(f64::INFINITY, f64::min);
        let (o, _) = run(&net, &spec, Mode::FirstCounterexample, 1);
        // Input splitting (on by default for few inputs) and the multiplier prefilter change
        // the search, never the verdict.
        let plain = nnv::Options {
            threads: 1,
            settings: nnv::Settings {
                input_split_depth: 0,
                dual_pool: 0,
                ..Default::default()
            },
            ..Default::default()
        };
        let (o3, _) = run_lp(&net, &spec, &plain, &nnv::simplex::DenseSimplex);
        assert_eq!(
            o.verdict, o3.verdict,
            "case {case}: input splitting changed the verdict"
        );
        // The good_lp backend (reference) must give the same verdict, with its LP answers
        // trusted (certification off) and certified (multipliers from the dense simplex).
        for certify in [false, true] {
            let opts = nnv::Options {
                threads: 1,
                settings: nnv::Settings {
                    certify,
                    ..Default::default()
                },
                ..Default::default()
            };
            let (o2, _) = run_lp(&net, &spec, &opts, &nnv::lp::GoodLp);
            assert_eq!(
                o.verdict, o2.verdict,
                "case {case}: dense simplex vs good_lp (certify={certify})"
            );
        }
        if let Some(c) = &o.counterexample {
            assert!(
                check_counterexample(&net, &spec, &c.input),
                "case {case}: counterexample fails"
            );
        }
        if t.abs() < 1e-6 {
            skipped += 1;
            continue;
        }
        let expected = if t < 0.0 {
            Verdict::Sat
        } else {
            Verdict::Unsat
        };
        assert_eq!(
            o.verdict,
            expected,
            "case {case}: MILP min violation {t}, net {:?}",
            net.layers.iter().map(|l| (&l.w, &l.b)).collect::<Vec<_>>()
        );
        if t < 0.0 {
            sat += 1;
        } else {
            unsat += 1;
        }
    }
    eprintln!("differential: {sat} sat, {unsat} unsat, {skipped} borderline skipped");
    assert!(
        sat >= 15 && unsat >= 15,
        "too one-sided: {sat} sat / {unsat} unsat"
    );
}

/// Pinned inputs (a box that is a point, as in the paper's specifications) are what the LP
/// projection (`lp_project_narrow`) removes and what lets known points skip LPs
/// (`overapprox_point_skip`): with both on, off, and certification on or off, the verdict is
/// the MILP's.
#[test]
fn pinned_inputs_agree_with_milp_with_and_without_projection() {
    let mut rng = Rng(0x0bad_cafe_1234_5679);
    let (mut sat, mut unsat) = (0, 0);
    for case in 0..100 {
        let n_in = 2 + case % 4;
        let hidden: Vec<usize> = (0..1 + case % 2)
            .map(|_| 2 + (rng.next() * 5.0) as usize)
            .collect();
        let n_out = 1 + (rng.next() * 3.0) as usize;
        let net = random_net(&mut rng, n_in, &hidden, n_out);
        // At least one input free and one pinned.
        let pin = |i: usize| i % 2 == 1;
        let (spec, boxes, disjuncts) = random_spec_pinned(&mut rng, &net, &pin);
        let t = disjuncts
            .iter()
            .map(|d| milp_min_violation(&net, &boxes, d))
            .fold(f64::INFINITY, f64::min);
        let mut verdicts = Vec::new();
        for (project, skip, certify) in [
            (true, true, true),
            (false, false, true),
            (true, true, false),
            (true, false, true),
        ] {
            let opts = nnv::Options {
                threads: 1,
                settings: nnv::Settings {
                    lp_project_narrow: project,
                    overapprox_point_skip: skip,
                    certify,
                    ..Default::default()
                },
                ..Default::default()
            };
            let (o, _) = run_lp(&net, &spec, &opts, &nnv::simplex::DenseSimplex);
            if let Some(c) = &o.counterexample {
                assert!(
                    check_counterexample(&net, &spec, &c.input),
                    "case {case}: counterexample fails"
                );
            }
            verdicts.push(((project, skip, certify), o.verdict));
        }
        if t.abs() < 1e-6 {
            continue;
        }
        let expected = if t < 0.0 {
            sat += 1;
            Verdict::Sat
        } else {
            unsat += 1;
            Verdict::Unsat
        };
        for (switches, v) in verdicts {
            assert_eq!(
                v, expected,
                "case {case}: (project, skip, certify) = {switches:?}, MILP min violation {t}"
            );
        }
    }
    eprintln!("pinned inputs: {sat} sat, {unsat} unsat");
    assert!(
        sat >= 10 && unsat >= 10,
        "too one-sided: {sat} sat / {unsat} unsat"
    );
}

#[test]
fn all_regions_are_real_and_cover_sampled_counterexamples() {
    all_regions_check(0);
}

/// The same with input splitting before ReLU splitting (regions cut at the split boxes).
#[test]
fn all_regions_with_input_splitting_are_real_and_cover_sampled_counterexamples() {
    all_regions_check(6);
}

fn all_regions_check(input_split_depth: usize) {
    let options = nnv::Options {
        mode: Mode::AllRegions,
        threads: 2,
        timeout: Some(std::time::Duration::from_secs(300)),
        settings: nnv::Settings {
            input_split_depth_all_regions: input_split_depth,
            // The networks here are small; split them anyway.
            input_split_min_relus_all_regions: 0,
            ..Default::default()
        },
        certificate: false,
    };
    let mut rng = Rng(0x0bad_cafe_f00d_1234);
    let mut regions_seen = 0;
    for case in 0..40 {
        let n_in = 1 + case % 2;
        let net = random_net(&mut rng, n_in, &[3, 3], 2);
        let (spec, boxes, _) = random_spec(&mut rng, &net);
        let (o, regions) = run_with(&net, &spec, &options);
        assert_ne!(o.verdict, Verdict::Unknown("timeout".into()), "case {case}");
        for r in &regions {
            let x: Vec<Rational> = r
                .witness_input_exact
                .iter()
                .map(|s| parse_exact(s))
                .collect();
            if r.status == nnv::RegionStatus::Certain {
                assert!(
                    check_counterexample(&net, &spec, &x),
                    "case {case}: region witness is not unsafe"
                );
            }
            // The witness lies in the region's polytope, and the map agrees with the network there.
            let xf: Vec<f64> = r.witness_input.clone();
            for (a, b) in r.a.iter().zip(&r.b) {
                let v: f64 = a.iter().zip(&xf).map(|(p, q)| p * q).sum();
                assert!(v <= b + 1e-6, "case {case}: witness outside its region");
            }
            let y = net.forward_f64(&xf);
            for (j, row) in r.m.iter().enumerate() {
                let v: f64 = row.iter().zip(&xf).map(|(p, q)| p * q).sum::<f64>() + r.c[j];
                assert!(
                    (v - y[j]).abs() <= 1e-6 * (1.0 + y[j].abs()),
                    "case {case}: map disagrees"
                );
            }
        }
        regions_seen += regions.len();
        // The activation pattern rebuilds each region exactly: its exact map is the float map
        // (to rounding), and at a witness inside the exact region the map is the network.
        let exact_net = nnv::exact::ExactNetwork::new(&net);
        let exact: Vec<nnv::exact::ExactRegion> = regions
            .iter()
            .map(|r| {
                exact_net
                    .region(&r.pattern)
                    .expect("pattern fits the network")
            })
            .collect();
        for (r, e) in regions.iter().zip(&exact) {
            assert!(
                r.pattern.iter().flatten().all(|&p| p == 0 || p == 1),
                "case {case}: undecided neuron in a leaf pattern {:?}",
                r.pattern
            );
            for (row_f, row_e) in r.m.iter().zip(&e.m) {
                for (f, q) in row_f.iter().zip(row_e) {
                    let qf = nnv::region::to_f64(q);
                    assert!((f - qf).abs() <= 1e-9 * (1.0 + qf.abs()), "case {case}: M");
                }
            }
            let x: Vec<Rational> = r
                .witness_input_exact
                .iter()
                .map(|s| parse_exact(s))
                .collect();
            if e.contains(&x) {
                assert_eq!(e.output(&x), net.forward_exact(&x), "case {case}");
            }
        }
        // Dense sampling: every point clearly unsafe (exactly) lies in some region, and in the
        // exact region rebuilt from some region's pattern.
        for _ in 0..400 {
            let x: Vec<f64> = boxes.iter().map(|&(l, h)| rng.range(l, h)).collect();
            let xr: Vec<Rational> = x.iter().map(|&v| q(v)).collect();
            if !check_counterexample(&net, &spec, &xr) {
                continue;
            }
            let inside = regions.iter().any(|r| {
                r.a.iter()
                    .zip(&r.b)
                    .all(|(a, b)| a.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() <= b + 1e-9)
            });
            assert!(
                inside,
                "case {case}: unsafe point {x:?} not in any of {} regions",
                regions.len()
            );
            assert!(
                exact.iter().any(|e| e.contains(&xr)),
                "case {case}: unsafe point {x:?} in no exact pattern region"
            );
            assert_eq!(o.verdict, Verdict::Sat, "case {case}");
        }
    }
    eprintln!("all regions (input split depth {input_split_depth}): {regions_seen} regions");
    assert!(
        regions_seen > 20,
        "only {regions_seen} regions over all cases"
    );
}

/// All-regions enumeration on a random 25-16-16-3 network (the bench's), for profiling with
/// settings from `NNV_SETTINGS`:
/// `cargo test --release -p nnv --test differential probe_all_regions -- --ignored --nocapture`.
#[test]
#[ignore = "probe (profiling aid, not a check): run it by name with -- --ignored --nocapture"]
fn probe_all_regions() {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let dims = [25usize, 16, 16, 3];
    let layers = dims
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let scale = 1.0 / (w[0] as f64).sqrt() * 1.6;
            let ws = (0..w[0] * w[1]).map(|_| next() * scale).collect();
            let bs = (0..w[1]).map(|_| next() * 0.2).collect();
            Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    let net = Network::new(layers).unwrap();
    let mut text = String::new();
    for i in 0..25 {
        text += &format!("(declare-const X_{i} Real)");
    }
    for j in 0..3 {
        text += &format!("(declare-const Y_{j} Real)");
    }
    for i in 0..25 {
        text += &format!("(assert (<= X_{i} 0.05))(assert (>= X_{i} -0.05))");
    }
    text += "(assert (>= Y_0 Y_1))";
    let spec = nnv::vnnlib::parse("probe", &text).unwrap();
    let mut settings = nnv::Settings::default();
    if let Ok(s) = std::env::var("NNV_SETTINGS") {
        settings.apply_overrides(&s).unwrap();
    }
    let options = nnv::Options {
        mode: Mode::AllRegions,
        threads: 1,
        settings,
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    let (o, regions) = run_with(&net, &spec, &options);
    eprintln!(
        "all-regions probe: {} regions ({} certain) in {:.3} s, {} branches, {} LPs",
        regions.len(),
        o.regions_certain,
        t0.elapsed().as_secs_f64(),
        o.branches,
        o.lps
    );
}
