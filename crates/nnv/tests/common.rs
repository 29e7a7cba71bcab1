//! Helpers shared by the integration tests.
#![allow(dead_code)]

use nnv::{Mode, Options, Outcome, Progress, Region};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub fn shared() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared");
    p.is_dir().then_some(p)
}

pub fn run_files(
    net: &Path,
    prop: &Path,
    mode: Mode,
    threads: usize,
) -> (Outcome, Vec<Region>, nn::Network, nnv::Spec) {
    let network = nn::onnx::load(net).unwrap_or_else(|e| panic!("{}: {e}", net.display()));
    let text = std::fs::read_to_string(prop).unwrap();
    let spec = nnv::vnnlib::parse(&prop.display().to_string(), &text)
        .unwrap_or_else(|d| panic!("{}", d.render()));
    let (o, r) = run(&network, &spec, mode, threads);
    (o, r, network, spec)
}

pub fn run(
    net: &nn::Network,
    spec: &nnv::Spec,
    mode: Mode,
    threads: usize,
) -> (Outcome, Vec<Region>) {
    let options = Options {
        mode,
        threads,
        timeout: Some(std::time::Duration::from_secs(300)),
        settings: nnv::Settings::default(),
        certificate: false,
    };
    run_with(net, spec, &options)
}

pub fn run_with(net: &nn::Network, spec: &nnv::Spec, options: &Options) -> (Outcome, Vec<Region>) {
    run_lp(net, spec, options, &nnv::simplex::DenseSimplex)
}

pub fn run_lp(
    net: &nn::Network,
    spec: &nnv::Spec,
    options: &Options,
    lp: &dyn nnv::lp::LpSolver,
) -> (Outcome, Vec<Region>) {
    let regions = Mutex::new(Vec::new());
    let progress = Progress::default();
    let outcome = nnv::verify(net, spec, options, lp, &progress, &|r| {
        regions.lock().unwrap().push(r)
    })
    .unwrap();
    (outcome, regions.into_inner().unwrap())
}

/// Independent exact re-check of a counterexample: input and output satisfy the unsafe set.
pub fn check_counterexample(net: &nn::Network, spec: &nnv::Spec, x: &[nnv::Rational]) -> bool {
    let y = net.forward_exact(x);
    spec.unsafe_set.eval(x, &y)
}

pub fn parse_exact(s: &str) -> nnv::Rational {
    s.parse::<nnv::Rational>().unwrap()
}
