//! The loop end to end on a toy property: a 2-input, 2-action network that starts unsafe and
//! ends `safe`; the verdict is re-checked by the independent certificate checker and by dense
//! sampling in exact arithmetic. And a budget it cannot meet ends `unsafe`, never `safe`.

use logic::ncubev::{Source, Spec};
use nnv::poly::PolySpec;
use repair::labels::ActionLabeler;
use rl::{RepairMethod, VerifyLoopConfig};

const FORMULA: &str =
    "(0 <= a & a <= 1 & 0 <= b & b <= 1) -> (o1 >= o2 | (o2 > o1 & a^2 + b^2 < 0.5))";
const MAPPING: &str =
    "\"a\" => (Input,1),\n\"b\" => (Input,2),\n\"o1\" => (Output,1),\n\"o2\" => (Output,2)\n";

fn spec() -> PolySpec {
    let src = |name, text| Source { name, text };
    let s = Spec::load(
        src("formula", FORMULA),
        src("fixed", ""),
        src("mapping", MAPPING),
    )
    .unwrap();
    PolySpec::from_ncubev(&s).unwrap()
}

/// 2-8-8-2 with fixed pseudo-random weights; the second output's bias favours action 2
/// (unsafe outside the disk) nearly everywhere.
fn start_net() -> nn::Network {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) as f32 as f64
    };
    let mut layer = |i: usize, o: usize, relu: bool, bias: &[f64]| {
        let w: Vec<f64> = (0..i * o).map(|_| next()).collect();
        nn::Layer::from_f64(i, o, w, bias.to_vec(), relu).unwrap()
    };
    nn::Network::new(vec![
        layer(2, 8, true, &[0.1; 8]),
        layer(8, 8, true, &[0.1; 8]),
        layer(8, 2, false, &[0.0, 1.0]),
    ])
    .unwrap()
}

fn settings(max_rounds: usize) -> VerifyLoopConfig {
    VerifyLoopConfig {
        formula: "toy".into(),
        fixed: String::new(),
        mapping: "toy".into(),
        method: RepairMethod::Margin,
        init: None,
        max_rounds,
        q_margin: 0.2,
        state_margin: 0.02,
        samples: 3000,
        region_samples: 8,
        epochs: 1500,
        batch_size: 256,
        learning_rate: 1e-2,
        distill_weight: 0.0,
        distill_episodes: 0,
        verify_threads: 1,
        verify_timeout_s: 60.0,
    }
}

fn run(net: nn::Network, lc: &VerifyLoopConfig) -> repair::LoopOutcome {
    let spec = spec();
    let job = repair::Repair {
        spec: &spec,
        settings: lc,
        distill: Vec::new(),
        seed: 7,
        eval: None,
    };
    repair::repair(net, &job, &|_| {}).unwrap()
}

/// Every grid point's action, checked exactly against the property.
fn unsafe_grid_points(net: &nn::Network, n: usize) -> usize {
    let labeler = ActionLabeler::new(&spec(), 0.0);
    let mut bad = 0;
    for i in 0..=n {
        for j in 0..=n {
            let x = [i as f64 / n as f64, j as f64 / n as f64];
            let y = net.forward_f64(&x);
            // Ties go to the first action (the property's o1 >= o2).
            let a = usize::from(y[1] > y[0]);
            bad += usize::from(labeler.exactly_unsafe(&x, a));
        }
    }
    bad
}

#[test]
fn the_start_is_unsafe_and_the_loop_ends_safe_with_a_valid_certificate() {
    let net0 = start_net();
    assert!(
        unsafe_grid_points(&net0, 100) > 1000,
        "the toy must start unsafe"
    );
    let out = run(net0, &settings(15));
    assert_eq!(out.verdict, "safe", "rounds: {:?}", out.rounds);
    assert!(out.rounds.len() >= 2, "the first round is unsafe");
    assert_eq!(out.rounds[0].verdict, "unsafe");
    assert_eq!(out.last.leaf_regions, 0);
    // Dense sampling, exactly: no grid point picks an unsafe action.
    assert_eq!(unsafe_grid_points(&out.network, 400), 0);
    // The independent checker accepts the certificate of the final network.
    let body = match &out.last.proof {
        Some(Ok(b)) => b.clone(),
        other => panic!("no certificate: {other:?}"),
    };
    let net = &out.network;
    let onnx = nn::onnx::to_bytes(net, nn::onnx::ExportPrecision::Auto);
    let layers: Vec<(usize, bool)> = net.layers.iter().map(|l| (l.outputs, l.relu)).collect();
    let spec_bytes = [FORMULA.as_bytes(), b"", MAPPING.as_bytes()].join(&0u8);
    let cert = nnv::cert::write(&body, 2, &layers, &onnx, &spec_bytes).unwrap();
    let summary = certcheck::check_property(
        &onnx,
        certcheck::Property::Ncubev {
            formula: FORMULA,
            fixed: "",
            mapping: MAPPING,
        },
        &cert,
        &certcheck::Options::default(),
    )
    .expect("the checker accepts the certificate");
    assert!(summary.regions.is_empty(), "no open region");
}

#[test]
fn one_round_cannot_make_it_safe_and_says_unsafe_with_regions() {
    let out = run(start_net(), &settings(1));
    assert_eq!(out.verdict, "unsafe");
    assert!(out.last.certain > 0);
    assert!(out
        .regions
        .iter()
        .any(|r| r.status == nnv::poly::Status::Certain && r.witness_input.is_some()));
}

#[test]
fn labels_agree_with_the_exact_property_without_margin_and_grow_with_it() {
    let s = spec();
    let exact = ActionLabeler::new(&s, 0.0);
    let wide = ActionLabeler::new(&s, 0.05);
    let mut grown = 0;
    for i in 0..=50 {
        for j in 0..=50 {
            let x = [i as f64 / 50.0, j as f64 / 50.0];
            let (e, w) = (exact.unsafe_actions(&x), wide.unsafe_actions(&x));
            for a in 0..2 {
                assert_eq!(e[a], exact.exactly_unsafe(&x, a), "at {x:?}, action {a}");
                // The margin only adds unsafe labels.
                assert!(!e[a] || w[a], "at {x:?}, action {a}");
                grown += usize::from(w[a] && !e[a]);
            }
            assert!(!e[0], "action 1 is always safe");
        }
    }
    assert!(grown > 0, "the margin labels points near the disk's edge");
}

#[test]
fn the_last_layer_lp_meets_the_margin_at_its_points_and_changes_nothing_else() {
    let s = spec();
    let labeler = ActionLabeler::new(&s, 0.0);
    let sampler = repair::points::BoxSampler::of_spec(&s).unwrap();
    let mut rng = highway::rng::Pcg64::from_seed(3);
    let pts = repair::points::sample_box(&labeler, &sampler, 200, &mut rng);
    assert!(pts.len() > 50);
    let mut net = start_net();
    let before = net.clone();
    let margin = 0.1;
    let rep = repair::last_layer::repair(&mut net, &pts, &[], margin).unwrap();
    assert!(rep.constraints > 0 && rep.change_l1 > 0.0);
    // The hidden layers are untouched.
    for k in 0..net.layers.len() - 1 {
        assert_eq!(net.layers[k].w, before.layers[k].w);
        assert_eq!(net.layers[k].b, before.layers[k].b);
    }
    if rep.violated == 0 {
        // Every point's unsafe action is now at least the margin below the safe one (up to
        // the f32 rounding of the new weights).
        for p in &pts {
            let y = net.forward_f64(&p.x);
            assert!(y[1] - y[0] <= -margin + 1e-4, "at {:?}: {y:?}", p.x);
        }
    }
}
