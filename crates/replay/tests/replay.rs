//! Counterexample replay: regions that must crash do, the Euler check, samples exactly inside
//! their regions, and always-brake in the model's own physics.
//!
//! `tests/data/improved-regions.jsonl` holds 12 lines of this project's own verification run of
//! `nets/improved.onnx` (regenerate with `dlguard verify --net nets/improved.onnx --spec
//! ../shared/abz25/spec/formula-var-cars-arbitrary-cars --fixed ../shared/abz25/spec/fixed-bmin
//! --mapping ../shared/abz25/spec/mapping --all-regions --regions R.jsonl`, lines 1, 2, 3, 15,
//! 17, 31, 36, 45, 48, 49, 77, 210).

use logic::Rational;
use nn::{Layer, Network};
use replay::input::{check_line, CheckedRegion, Line};
use replay::{sample, ReplayConfig, ReplayController, Replayer};
use shield::EvalEnv;

fn repo(p: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(p)
}

fn model_entry() -> logic::Entry {
    let path = repo("models/highway/abz25.kyx");
    let src = std::fs::read_to_string(&path).unwrap();
    logic::parse_archive("abz25.kyx", &src)
        .unwrap()
        .entries
        .into_iter()
        .find(|e| e.name == "ABZ/NN controller step")
        .unwrap()
}

fn config(env: EvalEnv, controller: ReplayController) -> ReplayConfig {
    ReplayConfig {
        env,
        controller,
        sim_freq: 15,
        samples_per_region: 0,
        seed: 0,
        b_min: 5.0,
        euler_margin: false,
        invariant_speeds: (-0.5, 40.5),
        spec_physics: false,
    }
}

fn improved() -> Network {
    nn::onnx::load(&repo("nets/improved.onnx")).unwrap()
}

fn fixture(net: &Network) -> Vec<CheckedRegion> {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/improved-regions.jsonl"),
    )
    .unwrap();
    text.lines()
        .enumerate()
        .map(|(i, t)| match check_line(net, i + 1, t).unwrap() {
            Line::Replay(r) => *r,
            Line::Skip(s) => panic!("line {}: {s:?}", i + 1),
        })
        .collect()
}

/// A region record around `witness` (box rows only: a linear network has no phases), with the
/// x and v of the ego and the first car free by `eps` and everything else pinned.
fn box_region(witness: [f64; 25], eps: f64) -> String {
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (j, &w) in witness.iter().enumerate() {
        let free = [1, 3, 6, 8].contains(&j);
        let e = if free { eps } else { 0.0 };
        let mut row = vec![0.0; 25];
        row[j] = 1.0;
        a.push(row.clone());
        b.push(w + e);
        row[j] = -1.0;
        a.push(row);
        b.push(-(w - e));
    }
    let exact: Vec<String> = witness
        .iter()
        .map(|&w| Rational::from_float(w).unwrap().to_string())
        .collect();
    serde_json::json!({
        "A": a, "b": b, "M": vec![vec![0.0; 25]; 3], "c": [0.0, 0.5, 1.0],
        "pattern": [], "status": "certain", "witness_input_exact": exact,
    })
    .to_string()
}

/// A network that always prefers to accelerate (Q = 0, 0.5, 1 everywhere).
fn accelerator() -> Network {
    let l = Layer::from_f64(25, 3, vec![0.0; 75], vec![0.0, 0.5, 1.0], false).unwrap();
    Network::new(vec![l]).unwrap()
}

fn scene(gap_m: f64, ego_v: f64, leader_v: f64) -> [f64; 25] {
    let mut o = [0.0; 25];
    o[0] = 1.0;
    o[1] = 0.5;
    o[3] = ego_v / 80.0;
    o[5] = 1.0;
    o[6] = (5.0 + gap_m) / 200.0;
    o[8] = (leader_v - ego_v) / 80.0;
    o
}

#[test]
fn a_region_that_must_crash_does_and_a_safe_one_does_not() {
    let net = accelerator();
    let entry = model_entry();
    // 1 m between the bumpers, 4 m/s faster than the car ahead, accelerating: the cars touch
    // within 0.25 s, inside the first policy step.
    let close = match check_line(&net, 1, &box_region(scene(1.0, 20.0, 16.0), 0.001)).unwrap() {
        Line::Replay(r) => *r,
        Line::Skip(_) => unreachable!(),
    };
    let far = match check_line(&net, 2, &box_region(scene(150.0, 20.0, 20.0), 0.001)).unwrap() {
        Line::Replay(r) => *r,
        Line::Skip(_) => unreachable!(),
    };
    let nn = Replayer::new(&net, &entry, config(EvalEnv::Idm, ReplayController::Nn)).unwrap();
    let r = nn.replay(&close).unwrap().unwrap();
    assert!(r.crashed, "{r:?}");
    assert_eq!(r.crash_step, Some(0), "{r:?}");
    assert_eq!(r.crash_persists_1000hz, Some(true), "{r:?}");
    let brake = Replayer::new(&net, &entry, config(EvalEnv::Idm, ReplayController::Brake)).unwrap();
    let r = brake.replay(&far).unwrap().unwrap();
    assert!(!r.crashed && !r.brake_crashed, "{r:?}");
    assert!(r.euler.is_none() && r.crash_persists_1000hz.is_none());
}

/// The fixture's regions replay as in the full run they were taken from (each region's scene
/// seed comes from its witness, so the subset replays exactly like the whole file), including
/// the Euler classification: two always-brake crashes vanish at 1000 Hz, one stays.
#[test]
fn fixture_regions_replay_as_in_the_full_run() {
    let net = improved();
    let entry = model_entry();
    let rp = Replayer::new(&net, &entry, config(EvalEnv::Idm, ReplayController::Nn)).unwrap();
    let got: Vec<_> = fixture(&net)
        .iter()
        .map(|r| rp.replay(r).unwrap().unwrap())
        .collect();
    let crashed: Vec<usize> = got.iter().filter(|r| r.crashed).map(|r| r.region).collect();
    assert_eq!(crashed, vec![6, 7, 8, 9, 10, 11], "{got:?}");
    let euler: Vec<(usize, bool)> = got
        .iter()
        .filter_map(|r| r.euler.as_ref().map(|e| (r.region, e.euler_crash)))
        .collect();
    assert_eq!(euler, vec![(9, true), (10, true), (11, false)], "{got:?}");
    // Every Euler crash is a crash at 15 Hz that is gone at 1000 Hz.
    for r in &got {
        if let Some(e) = &r.euler {
            assert!(r.brake_crashed);
            assert_eq!(e.euler_crash, !e.brake_crashed_1000hz);
        }
    }
}

/// Every sampled point lies in its region, checked independently of the sampler: the `BigInt`
/// reference pass gives the region's activation pattern, every row holds in rationals, and the
/// point is a valid observation seed. The walk moves (points differ from the witness and from
/// each other) and keeps the pinned coordinates.
#[test]
fn samples_lie_inside_their_regions_exactly() {
    let net = improved();
    let mut total = 0;
    for region in fixture(&net) {
        let s = sample::hit_and_run(&net, &region, 20, 7);
        assert!(
            s.points.len() >= 15,
            "line {}: {} points",
            region.line,
            s.points.len()
        );
        total += s.points.len();
        for p in &s.points {
            let x: Vec<Rational> = p
                .iter()
                .map(|&v| Rational::from_float(v).unwrap())
                .collect();
            let (_, pattern) = nn::exact::forward_bigint(&net, &x);
            assert!(
                nnv::exact::same_pattern(&pattern, &region.record.pattern),
                "line {}: pattern",
                region.line
            );
            for (row, &b) in region.record.a.iter().zip(&region.record.b) {
                let dot: Rational = row
                    .iter()
                    .zip(&x)
                    .map(|(a, q)| Rational::from_float(*a).unwrap() * q)
                    .sum();
                assert!(
                    dot <= Rational::from_float(b).unwrap(),
                    "line {}: row",
                    region.line
                );
            }
            assert!(highway::env::validate_observation_seed(p).is_ok());
            for j in [0, 2, 4, 5, 7, 9] {
                assert_eq!(p[j], region.seed_observation[j], "pinned coordinate {j}");
            }
        }
        let distinct: std::collections::BTreeSet<Vec<u64>> = s
            .points
            .iter()
            .map(|p| p.iter().map(|v| v.to_bits()).collect())
            .collect();
        assert_eq!(distinct.len(), s.points.len(), "line {}", region.line);
        assert!(s.points.iter().all(|p| *p != region.seed_observation));
    }
    assert!(total >= 12 * 15);
}

/// In the simulator's ABZ-spec physics (exact integration, the car ahead braking at Bmax),
/// always-brake from a verified counterexample never crashes when the gap exceeds L: the dL
/// proof's guarantee. The model's safety is `xf + L <= xl`, so it allows touching, which
/// highway-env's polygon test counts as a collision; the fixture's region with a witness at
/// `xl - xf = L + 2.8e-16` (seeded in `f64` at about 200 m, where one rounding step is 2.8e-14,
/// so the seeded cars touch) shows that boundary and is the only one that crashes. Gaps within
/// 1e-9 m of L count as touching.
#[test]
fn always_brake_never_crashes_in_the_models_physics() {
    let net = improved();
    let entry = model_entry();
    let mut cfg = config(EvalEnv::Idm, ReplayController::Brake);
    cfg.spec_physics = true;
    let rp = Replayer::new(&net, &entry, cfg).unwrap();
    let l = Rational::from_integer(5.into());
    let mut replayed = 0;
    let mut touching = 0;
    for region in fixture(&net) {
        let Some(r) = rp.replay(&region).unwrap() else {
            continue;
        };
        replayed += 1;
        let gap = Rational::from_integer(200.into()) * &region.witness[6];
        let eps = Rational::new(1.into(), 1_000_000_000.into());
        if gap > &l + &eps {
            assert!(!r.brake_crashed, "line {}: {r:?}", region.line);
        } else {
            assert!(
                gap >= l,
                "line {}: the witness violates xf + L <= xl",
                region.line
            );
            touching += 1;
            assert!(
                r.brake_crashed,
                "line {}: touching is a collision",
                region.line
            );
        }
    }
    assert!(replayed >= 5, "{replayed}");
    assert_eq!(touching, 1);
}

/// The data behind the replay figures: the crash trajectory marks the first crashed frame, where
/// the cars overlap; the Euler figure has the crash at 15 Hz and none at 100 Hz; the region maps
/// hold one point per region at its witness, by the network's exact action.
#[test]
fn figure_data_shows_the_crash_the_euler_crash_and_the_regions() {
    let net = improved();
    let entry = model_entry();
    let rp = Replayer::new(&net, &entry, config(EvalEnv::Idm, ReplayController::Nn)).unwrap();
    let regions = fixture(&net);
    // Line 6 crashes with the network (see the full-run test above).
    let r = &regions[5];
    let frames = rp
        .trajectory(ReplayController::Nn, 15, rp.seed_of(r), &r.seed_observation)
        .unwrap();
    let fig = replay::plots::crash_trajectory(&frames, "crash");
    fig.check().unwrap();
    assert!(fig.has_legend());
    assert_eq!(fig.series.len(), 2);
    assert_eq!(fig.markers.len(), 1);
    let first_crash = frames.iter().find(|f| f.cars[0].2).unwrap();
    assert_eq!(fig.markers[0].at, (first_crash.t, first_crash.cars[0].0));
    assert!((first_crash.cars[1].0 - first_crash.cars[0].0).abs() <= 5.0 + 1.0);
    // Line 10: an Euler crash already gone at 100 Hz.
    let r = &regions[9];
    let seed = rp.seed_of(r);
    let coarse = rp
        .trajectory(ReplayController::Brake, 15, seed, &r.seed_observation)
        .unwrap();
    let fine = rp
        .trajectory(ReplayController::Brake, 100, seed, &r.seed_observation)
        .unwrap();
    assert!(coarse.iter().any(|f| f.cars[0].2), "crashes at 15 Hz");
    assert!(!fine.iter().any(|f| f.cars[0].2), "no crash at 100 Hz");
    let figs = replay::plots::euler_crash(&[("15 Hz", &coarse), ("100 Hz", &fine)], "euler");
    assert_eq!(figs.len(), 2);
    for f in &figs {
        f.check().unwrap();
        assert_eq!(f.series.len(), 2);
        assert_eq!(f.markers.len(), 1, "only the 15 Hz run crashes");
        assert!(f.markers[0].label.contains("15 Hz"));
    }
    let zoom = &figs[1];
    assert!(zoom
        .series
        .iter()
        .all(|s| s.points.len() < coarse.len() * 7));
    // Region maps: every region once, at its witness's physical values.
    let [gap, speeds] = replay::plots::region_maps(&net, &regions, "net");
    gap.check().unwrap();
    speeds.check().unwrap();
    let n: usize = gap.series.iter().map(|s| s.points.len()).sum();
    assert_eq!(n, regions.len());
    for r in &regions {
        let a = replay::plots::witness_action(&net, r);
        let series = gap
            .series
            .iter()
            .find(|s| s.name.starts_with(replay::plots::ACTIONS[a]))
            .unwrap();
        let p = (
            200.0 * r.seed_observation[6] - 5.0,
            80.0 * r.seed_observation[3],
        );
        assert!(series.points.contains(&p), "line {}", r.line);
    }
}

/// A leaf the verifier's limit left undecided is written without its polytope
/// (`"polytope_omitted": true`, empty `A` and `b`): it is read, counted as skipped, not an error.
#[test]
fn undecided_records_without_polytope_are_skipped() {
    let net = improved();
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/improved-regions.jsonl"),
    )
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    v["A"] = serde_json::json!([]);
    v["b"] = serde_json::json!([]);
    v["status"] = serde_json::json!("uncertain");
    v["decided_by"] = serde_json::json!("timeout");
    v["polytope_omitted"] = serde_json::json!(true);
    v["witness_input_exact"] = serde_json::Value::Null;
    match check_line(&net, 1, &v.to_string()).unwrap() {
        Line::Skip(s) => assert_eq!(format!("{s:?}"), "Uncertain"),
        Line::Replay(_) => panic!("an undecided leaf has nothing to replay"),
    }
    // A certain region must keep its polytope rows consistent: an A without b is refused.
    let mut w: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    w["b"] = serde_json::json!([]);
    assert!(check_line(&net, 1, &w.to_string()).is_err());
}
