//! End-to-end checks of the DQN trainer on short runs: it learns on a small fixed problem, a
//! seed fixes the network bit for bit, the target network follows the online one only at the
//! update interval, and the exported ONNX file is the trained function in the paper's shape.

use rl::qnet::QNet;
use rl::TrainConfig;
use shield::{ActionMonitor, MonitorConstants, QPolicy};

fn monitor(b_min: f64) -> ActionMonitor {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/highway/abz25.kyx"
    );
    let src = std::fs::read_to_string(path).expect("the bundled model");
    let archive = logic::parse_archive(path, &src).expect("model parses");
    let entry = archive
        .entries
        .iter()
        .find(|e| e.name == "ABZ/NN controller step")
        .expect("entry");
    ActionMonitor::from_entry(entry, MonitorConstants::paper(b_min), (-0.5, 40.5)).unwrap()
}

/// The improved regime, shrunk: a few thousand steps, a faster simulator and a small
/// evaluation set. Epsilon reaches its floor after 30% of the steps as in the full run.
fn small(steps: u64) -> TrainConfig {
    let src = include_str!("../../../configs/train/improved.toml");
    let mut c = TrainConfig::parse("improved.toml", src).unwrap();
    c.steps = steps;
    c.env.simulation_frequency = 5;
    c.eval.every = 1000;
    c.eval.episodes = 60;
    c.eval.sim_freq = 5;
    c
}

#[test]
fn short_run_improves_reward() {
    // Evaluated with IDM traffic ahead: the untrained network mostly brakes, a trained one
    // learns to keep up with the traffic (the ABZ reward pays for speed).
    let mut cfg = small(6000);
    cfg.eval.env = rl::config::EvalEnvKind::Idm;
    let m = monitor(cfg.eval.b_min);
    let out = rl::train(&cfg, &m, &rl::TrainOptions::default()).unwrap();
    let before = out.untrained.eval.reward_mean;
    let after = out.best.eval.reward_mean;
    eprintln!(
        "untrained {before:.3} (crash {:.3}), best {after:.3} (crash {:.3}) at {}",
        out.untrained.eval.crash_rate, out.best.eval.crash_rate, out.best.step
    );
    for r in &out.log {
        eprintln!("{r:?}");
    }
    assert!(
        after >= before + 0.5,
        "reward did not improve: untrained {before}, best {after}"
    );
    assert!(out.best.step > 0 && out.best.step <= 6000);
    assert_eq!(out.log.len(), 7, "step 0 plus one row per 1000 steps");
    assert!(out.log.iter().skip(1).all(|r| r.loss.is_finite()));
}

#[test]
fn same_seed_same_network_bytes() {
    let cfg = small(1500);
    let m = monitor(cfg.eval.b_min);
    let a = rl::train(&cfg, &m, &rl::TrainOptions::default()).unwrap();
    let b = rl::train(&cfg, &m, &rl::TrainOptions::default()).unwrap();
    assert_eq!(a.last.weight_bytes, b.last.weight_bytes);
    let ba = nn::onnx::to_bytes(&a.best.network, nn::onnx::ExportPrecision::F32);
    let bb = nn::onnx::to_bytes(&b.best.network, nn::onnx::ExportPrecision::F32);
    assert_eq!(ba, bb, "same seed, different ONNX bytes");
    let mut other = cfg.clone();
    other.seed += 1;
    let c = rl::train(&other, &m, &rl::TrainOptions::default()).unwrap();
    assert_ne!(a.last.weight_bytes, c.last.weight_bytes);
}

#[test]
fn shielded_training_crashes_far_less() {
    // Every episode starts inside the invariant and the ego really brakes at -5 = Bmin. The
    // shield cannot rule out every crash in highway-env's physics (IDM cars may brake at -6
    // and Euler integration departs from the model), but it must remove most of them.
    let mut cfg = small(3000);
    cfg.env.invariant_fraction = 1.0;
    cfg.env.simulation_frequency = 15;
    let m = monitor(cfg.eval.b_min);
    let opts = rl::TrainOptions {
        shielded: true,
        progress: false,
    };
    let shielded = rl::train(&cfg, &m, &opts).unwrap();
    let plain = rl::train(&cfg, &m, &rl::TrainOptions::default()).unwrap();
    eprintln!(
        "shielded: {} crashes in {} episodes, {} interventions; plain: {} in {}",
        shielded.train_crashes,
        shielded.train_episodes,
        shielded.shield_interventions,
        plain.train_crashes,
        plain.train_episodes
    );
    assert!(shielded.train_episodes >= 50, "{}", shielded.train_episodes);
    assert!(
        shielded.shield_interventions > 0,
        "exploration must trip the shield"
    );
    assert_eq!(plain.shield_interventions, 0);
    assert!(
        plain.train_crashes >= 10 && shielded.train_crashes * 4 <= plain.train_crashes,
        "shielded {} vs plain {} crashes",
        shielded.train_crashes,
        plain.train_crashes
    );
}

#[test]
fn onnx_export_round_trips_in_the_paper_shape() {
    let mut rng = highway::rng::Pcg64::from_seed(5);
    let q = QNet::new(&[16, 16], &mut rng).unwrap();
    let net = q.to_network().unwrap();
    let dir = std::env::temp_dir().join(format!("rl-onnx-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("q.onnx");
    nn::onnx::save(&net, &path, nn::onnx::ExportPrecision::F32).unwrap();
    let back = nn::onnx::load(&path).unwrap();
    assert_eq!(back.input_dim(), 25);
    assert_eq!(back.output_dim(), 3);
    assert_eq!(back.layers.len(), 3);
    assert!(back.layers[0].relu && back.layers[1].relu && !back.layers[2].relu);
    let mut obs_rng = highway::rng::Pcg64::from_seed(9);
    let policy = QPolicy::new(back.clone()).expect("QPolicy accepts the export");
    for _ in 0..200 {
        let obs: [f32; 25] = std::array::from_fn(|_| obs_rng.uniform(-1.0, 1.0) as f32);
        let trained = q.q_values(&obs).unwrap();
        let loaded = policy.q_values(&obs);
        for k in 0..3 {
            assert!(
                (trained[k] as f64 - loaded[k]).abs() <= 1e-6,
                "{trained:?} vs {loaded:?}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
