//! Benchmark of the polynomial all-regions pipeline on the paper's networks (one timed run per
//! case; these runs take seconds to minutes, so criterion's repetition is not used).
//!
//! `cargo bench -p nnv --bench poly_abz` runs the improved network with all cars;
//! `POLY_BENCH_FIRST=1` adds the first network with 2 cars. Prints counts and the time
//! breakdown as JSON lines. Skips when `../shared/abz25` is absent.

use logic::ncubev::{Source, Spec};
use nnv::poly::{verify_poly, PolyOptions, PolyProgress, PolySpec};
use std::path::{Path, PathBuf};

fn case(dir: &Path, net: &str, formula: &str, fixed: &str) {
    let read = |p: PathBuf| {
        (
            p.display().to_string(),
            std::fs::read_to_string(&p).unwrap(),
        )
    };
    let (f, ft) = read(dir.join("spec").join(formula));
    let (x, xt) = read(dir.join("spec").join(fixed));
    let (m, mt) = read(dir.join("spec/mapping"));
    let spec = Spec::load(
        Source {
            name: &f,
            text: &ft,
        },
        Source {
            name: &x,
            text: &xt,
        },
        Source {
            name: &m,
            text: &mt,
        },
    )
    .unwrap_or_else(|d| panic!("{}", d.render()));
    let poly = PolySpec::from_ncubev(&spec).unwrap();
    let network = nn::onnx::load(&dir.join("nets").join(net)).unwrap();
    let out = verify_poly(
        &network,
        &poly,
        &PolyOptions::default(),
        &nnv::lp::MicroLp,
        &PolyProgress::default(),
        &|_| {},
    )
    .unwrap();
    println!(
        "{}",
        serde_json::json!({"net": net, "formula": formula, "fixed": fixed, "outcome": out})
    );
}

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/abz25");
    if !dir.is_dir() {
        eprintln!("SKIP: ../shared/abz25 is absent");
        return;
    }
    case(
        &dir,
        "nn_small_improved-ld-adjusted.onnx",
        "formula-var-cars-arbitrary-cars",
        "fixed-bmin",
    );
    if std::env::var_os("POLY_BENCH_FIRST").is_some() {
        case(
            &dir,
            "highspeed-rew-1-adjusted.onnx",
            "formula-var-cars-2cars",
            "fixed",
        );
    }
}
