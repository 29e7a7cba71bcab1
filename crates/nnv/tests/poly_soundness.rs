//! Soundness of the polynomial pipeline on small networks and properties whose unsafe sets are
//! known analytically: every grid point that is exactly unsafe lies in a reported (certain or
//! uncertain) region, every certain witness is exactly unsafe, and a property that holds is
//! reported safe (also after an ONNX round trip).

use nn::{Layer, Network};
use nnv::poly::{verify_poly, PolyOptions, PolyProgress, PolyRegion, PolySpec, Status};
use nnv::Rational;
use num_traits::ToPrimitive;
use proptest::prelude::*;
use std::sync::Mutex;

fn net(dims: &[usize], vals: &[i32]) -> Network {
    let mut it = vals.iter().cycle();
    let layers = dims
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let ws = (0..w[0] * w[1])
                .map(|_| *it.next().unwrap() as f64 / 8.0)
                .collect();
            let bs = (0..w[1])
                .map(|_| *it.next().unwrap() as f64 / 16.0)
                .collect();
            Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    Network::new(layers).unwrap()
}

fn spec(property: &str, inputs: &[&str], outputs: &[&str]) -> PolySpec {
    let f = logic::parse_formula(property).unwrap_or_else(|d| panic!("{}", d.render()));
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    PolySpec::from_property(&f, &names(inputs), &names(outputs)).unwrap()
}

fn run(
    net: &Network,
    spec: &PolySpec,
    opts: &PolyOptions,
) -> (nnv::poly::PolyOutcome, Vec<PolyRegion>) {
    let regions = Mutex::new(Vec::new());
    let out = verify_poly(
        net,
        spec,
        opts,
        &nnv::lp::MicroLp,
        &PolyProgress::default(),
        &|r: &PolyRegion| regions.lock().unwrap().push(r.clone()),
    )
    .unwrap();
    (out, regions.into_inner().unwrap())
}

/// Is `x` inside the region's float polytope (with a small tolerance) with the same pattern?
fn in_region(net: &Network, r: &PolyRegion, x: &[Rational]) -> bool {
    let xf: Vec<f64> = x.iter().map(|v| v.to_f64().unwrap()).collect();
    let inside = r.a.iter().zip(&r.b).all(|(a, b)| {
        let s: f64 = a.iter().zip(&xf).map(|(p, q)| p * q).sum();
        s <= b + 1e-7 * (1.0 + b.abs())
    });
    if !inside {
        return false;
    }
    // Exactly inside the pattern's activation region (its phase rows are non-strict, so a
    // tie `z = 0` may be on either side).
    nnv::exact::region_constraints(net, &r.pattern)
        .unwrap()
        .contains(x)
}

/// Dense grid check of soundness and witness validity; returns the number of unsafe points.
fn check(net: &Network, spec: &PolySpec, steps: i64) -> usize {
    check_with(net, spec, steps, nnv::Settings::default())
}

/// [`check`] with the given engine settings.
fn check_with(net: &Network, spec: &PolySpec, steps: i64, settings: nnv::Settings) -> usize {
    let opts = PolyOptions {
        smt_timeout: std::time::Duration::from_secs(5),
        settings,
        ..PolyOptions::default()
    };
    let (out, regions) = run(net, spec, &opts);
    for r in regions.iter().filter(|r| r.status == Status::Certain) {
        let x: Vec<Rational> = r
            .witness_input_exact
            .as_ref()
            .unwrap()
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        let y = net.forward_exact(&x);
        assert!(
            spec.is_unsafe(&x, &y),
            "certain witness {x:?} is not unsafe"
        );
    }
    let reported: Vec<&PolyRegion> = regions
        .iter()
        .filter(|r| r.status != Status::Refuted)
        .collect();
    let mut unsafe_points = 0;
    for i in 0..=steps {
        for j in 0..=steps {
            let x = vec![
                Rational::new((2 * i - steps).into(), steps.into()),
                Rational::new((2 * j - steps).into(), steps.into()),
            ];
            let y = net.forward_exact(&x);
            if !spec.is_unsafe(&x, &y) {
                continue;
            }
            unsafe_points += 1;
            assert!(
                reported.iter().any(|r| in_region(net, r, &x)),
                "unsafe point {x:?} (output {y:?}) is in no reported region; outcome {out:?}"
            );
        }
    }
    if unsafe_points > 0 {
        assert_ne!(
            out.verdict, "safe",
            "unsafe points exist but the verdict is safe"
        );
    }
    if out.verdict == "unsafe" {
        assert!(out.certain > 0 && out.patterns > 0);
    }
    assert!(out.engine_pieces >= out.leaf_regions);
    assert_eq!(
        out.certain + out.uncertain + out.refuted,
        out.leaf_regions,
        "every leaf is reported once"
    );
    unsafe_points
}

const DISK: &str = "-1 <= a & a <= 1 & -1 <= b & b <= 1 -> a^2 + b^2 >= 1/4 | y0 <= a/2";
const HYPERBOLA: &str =
    "-1 <= a & a <= 1 & -1 <= b & b <= 1 & a*b > 1/8 -> y0 + y1 >= 0 | (a - b)^2 > 1";
const CUBIC: &str =
    "-1 <= a & a <= 1 & -1 <= b & b <= 1 -> a^3 - b <= 0 & y0 >= -2 | y0 <= 1/4 & a <= 0";

#[test]
fn disk_unsafe_set_is_covered() {
    let n = net(
        &[2, 4, 3, 1],
        &[3, -5, 7, 2, -1, 4, -6, 5, 1, -3, 2, 8, -4, 6, -2, 3, 5, -7],
    );
    let s = spec(DISK, &["a", "b"], &["y0"]);
    assert!(
        check(&n, &s, 40) > 0,
        "the fixture should have unsafe points"
    );
}

/// The same with the engine's all-regions input splitting forced on (the default applies it to
/// wide networks only): leaves cut at the split boxes, merged by pattern, still cover every
/// unsafe point.
#[test]
fn disk_unsafe_set_is_covered_with_input_splitting() {
    let n = net(
        &[2, 4, 3, 1],
        &[3, -5, 7, 2, -1, 4, -6, 5, 1, -3, 2, 8, -4, 6, -2, 3, 5, -7],
    );
    let s = spec(DISK, &["a", "b"], &["y0"]);
    let settings = nnv::Settings {
        input_split_depth_all_regions: 4,
        input_split_min_relus_all_regions: 0,
        ..Default::default()
    };
    assert!(check_with(&n, &s, 40, settings) > 0);
}

#[test]
fn hyperbola_unsafe_set_is_covered() {
    let n = net(&[2, 5, 2], &[2, -3, 5, -1, 4, 1, -2, 6, -5, 3, 2, -4, 1, 7]);
    let s = spec(HYPERBOLA, &["a", "b"], &["y0", "y1"]);
    check(&n, &s, 40);
}

#[test]
fn cubic_unsafe_set_is_covered() {
    let n = net(&[2, 3, 3, 1], &[5, -2, 3, 4, -6, 1, 2, -3, 7, -1]);
    let s = spec(CUBIC, &["a", "b"], &["y0"]);
    check(&n, &s, 40);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]
    /// Random small networks against the disk property.
    #[test]
    fn random_networks_disk(vals in proptest::collection::vec(-12i32..12, 10..40)) {
        let n = net(&[2, 4, 1], &vals);
        let s = spec(DISK, &["a", "b"], &["y0"]);
        check(&n, &s, 24);
    }
}

/// A network whose first output (brake) always wins: the property "brake is chosen" holds on
/// the disk, through an ONNX export and reload.
#[test]
fn always_brake_network_is_safe() {
    // y0 = 10 + relu(a) + relu(b); y1 = a - 3; y2 = b - 3.
    let l1 = Layer::from_f64(2, 2, vec![1.0, 0.0, 0.0, 1.0], vec![0.0, 0.0], true).unwrap();
    let l2 = Layer::from_f64(
        2,
        3,
        vec![1.0, 1.0, 1.0, 0.0, 0.0, 1.0],
        vec![10.0, -3.0, -3.0],
        false,
    )
    .unwrap();
    let n = Network::new(vec![l1, l2]).unwrap();
    let dir = std::env::temp_dir().join(format!("dlguard-poly-brake-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("always-brake.onnx");
    nn::onnx::save(&n, &path, nn::onnx::ExportPrecision::F32).unwrap();
    let loaded = nn::onnx::load(&path).unwrap();
    let s = spec(
        "-1 <= a & a <= 1 & -1 <= b & b <= 1 & a^2 + b^2 <= 1 -> y0 >= y1 & y0 >= y2",
        &["a", "b"],
        &["y0", "y1", "y2"],
    );
    let (out, regions) = run(&loaded, &s, &PolyOptions::default());
    assert_eq!(out.verdict, "safe", "{out:?}");
    assert_eq!(out.certain + out.uncertain, 0);
    assert!(regions.iter().all(|r| r.status == Status::Refuted));
    // The same network with brake losing near the disk's rim is unsafe.
    let l2 = Layer::from_f64(
        2,
        3,
        vec![1.0, 1.0, 20.0, 0.0, 0.0, 1.0],
        vec![0.0, -3.0, -3.0],
        false,
    )
    .unwrap();
    let bad = Network::new(vec![n.layers[0].clone(), l2]).unwrap();
    let (out, _) = run(&bad, &s, &PolyOptions::default());
    assert_eq!(out.verdict, "unsafe", "{out:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A run out of time is `unknown` (or `unsafe` with what it found), never `safe`, and says why.
#[test]
fn timeout_gives_unknown_not_safe() {
    let n = net(
        &[2, 4, 3, 1],
        &[3, -5, 7, 2, -1, 4, -6, 5, 1, -3, 2, 8, -4, 6, -2, 3, 5, -7],
    );
    let s = spec(DISK, &["a", "b"], &["y0"]);
    let opts = PolyOptions {
        timeout: Some(std::time::Duration::ZERO),
        ..PolyOptions::default()
    };
    let (out, regions) = run(&n, &s, &opts);
    assert_ne!(out.verdict, "safe");
    assert!(out.reason.as_deref().is_some_and(|r| r.contains("timeout")));
    assert!(regions
        .iter()
        .all(|r| r.status != Status::Refuted || r.decided_by != "timeout"));
    // Leaves left undecided keep their pattern and drop the polytope it determines (the unit
    // test `decide::report::tests::undecided_leaves_omit_their_polytope` covers the rule itself).
    for r in regions.iter().filter(|r| r.decided_by == "timeout") {
        assert!(r.polytope_omitted && r.a.is_empty() && r.b.is_empty());
        assert!(!r.pattern.is_empty());
        assert_eq!(r.status, Status::Uncertain);
    }
    assert!(regions
        .iter()
        .filter(|r| r.decided_by != "timeout")
        .all(|r| !r.polytope_omitted && !r.a.is_empty()));
}
