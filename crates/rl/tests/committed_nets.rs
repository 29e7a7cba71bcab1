//! The committed networks under `nets/`: the improved one meets the acceptance numbers
//! in `dlguard evaluate`'s set-up, and retraining it from its recorded configuration gives the
//! same ONNX bytes.

use shield::{
    evaluate_from, initial_states, ActionMonitor, Controller, EvalConfig, EvalEnv,
    MonitorConstants, QPolicy, Sampler,
};
use std::path::PathBuf;

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join(rel)
}

fn monitor() -> ActionMonitor {
    let path = repo("models/highway/abz25.kyx");
    let src = std::fs::read_to_string(&path).unwrap();
    let archive = logic::parse_archive(&path.display().to_string(), &src).unwrap();
    let entry = archive
        .entries
        .iter()
        .find(|e| e.name == "ABZ/NN controller step")
        .unwrap();
    ActionMonitor::from_entry(entry, MonitorConstants::paper(5.0), (-0.5, 40.5)).unwrap()
}

#[test]
fn improved_net_meets_the_acceptance_numbers() {
    // `dlguard evaluate --net nets/improved.onnx --env front-brake --controller nn
    // --episodes 1000` (seed 0, 15 Hz, Bmin 5): mean reward >= 16.0 and no crash.
    let net = nn::onnx::load(&repo("nets/improved.onnx")).unwrap();
    let policy = QPolicy::new(net).unwrap();
    let cfg = EvalConfig {
        env: EvalEnv::FrontBrake,
        sampler: Sampler::Scenes,
        controller: Controller::Nn,
        episodes: 1000,
        sim_freq: 15,
        seed: 0,
        b_min: 5.0,
    };
    let init = initial_states(&cfg, &monitor()).unwrap();
    let r = evaluate_from(&policy, &monitor(), &cfg, &init).unwrap();
    assert_eq!(r.episodes, 1000);
    assert_eq!(r.crashes, 0, "{r:?}");
    assert!(r.reward_mean >= 16.0, "{r:?}");
}

#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn improved_net_is_reproduced_from_its_recorded_config() {
    let used = repo("nets/improved.toml");
    let src = std::fs::read_to_string(&used).unwrap();
    let cfg = rl::TrainConfig::parse(&used.display().to_string(), &src).unwrap();
    let out = rl::train(&cfg, &monitor(), &rl::TrainOptions::default()).unwrap();
    let bytes = nn::onnx::to_bytes(&out.best.network, nn::onnx::ExportPrecision::F32);
    let committed = std::fs::read(repo("nets/improved.onnx")).unwrap();
    assert!(
        bytes == committed,
        "retrained network differs from nets/improved.onnx"
    );
}
