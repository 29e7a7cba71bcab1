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
    // `POLY_BENCH_REGIONS=FILE`: one JSON line per decided region (status, how, cube).
    let log = std::env::var_os("POLY_BENCH_REGIONS")
        .map(|p| std::sync::Mutex::new(std::fs::File::create(p).unwrap()));
    let opts = PolyOptions {
        timeout: std::env::var("POLY_BENCH_TIMEOUT")
            .ok()
            .and_then(|s| s.parse().ok())
            .map(std::time::Duration::from_secs),
        ..PolyOptions::default()
    };
    let out = verify_poly(
        &network,
        &poly,
        &opts,
        &nnv::simplex::DenseSimplex,
        &PolyProgress::default(),
        &|r| {
            if let Some(f) = &log {
                use std::io::Write;
                let line = serde_json::json!({"status": r.status, "how": r.decided_by, "cube": r.cube, "s": r.decide_s});
                writeln!(f.lock().unwrap(), "{line}").unwrap();
            }
        },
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
    // `POLY_BENCH_FIRST=1` adds the first network, `POLY_BENCH_FIRST=only` runs only it;
    // `POLY_BENCH_TIMEOUT=S` limits each engine run.
    let first = std::env::var("POLY_BENCH_FIRST").ok();
    if first.as_deref() != Some("only") {
        case(
            &dir,
            "nn_small_improved-ld-adjusted.onnx",
            "formula-var-cars-arbitrary-cars",
            "fixed-bmin",
        );
    }
    if first.is_some() {
        case(
            &dir,
            "highspeed-rew-1-adjusted.onnx",
            "formula-var-cars-2cars",
            "fixed",
        );
    }
}
