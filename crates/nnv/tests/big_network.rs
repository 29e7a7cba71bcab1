//! Diagnosis of the all-regions search on the paper's first network (25-256-256-3,
//! `highspeed-rew-1-adjusted.onnx`, two-car formula): prints the engine's counters (LPs by
//! purpose, mean LP time and size, leaves, closed subtrees, depth, stars per layer, input groups)
//! every few seconds. Ignored (minutes); run with
//! `NNV_BIG_TIMEOUT=120 cargo test --release -p nnv --test big_network -- --ignored --nocapture`
//! (`NNV_SETTINGS=...` overrides engine settings; `NNV_BIG_ENGINE_ONLY=1` exits when the engine
//! phase ends, before the per-region decisions).

use logic::ncubev::{Source, Spec};
use nnv::poly::{verify_poly, PolyOptions, PolyProgress, PolySpec};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::{Duration, Instant};

fn report(p: &nnv::Progress, t0: Instant) {
    let lps = p.lps.load(Relaxed).max(1);
    let kinds: Vec<String> = nnv::engine::LpKind::ALL
        .iter()
        .map(|k| format!("{k:?} {}", p.lps_by_kind[*k as usize].load(Relaxed)))
        .collect();
    let layers: Vec<u64> = p.layer_entries.iter().map(|a| a.load(Relaxed)).collect();
    eprintln!(
        "[{:6.1} s] groups {} branches {} open {} leaves {} closed {} regions {} certain + {} uncertain depth {} dual-fixes {} \
         stars/layer {layers:?}; LPs {lps} ({}), mean {:.1} us, {:.1} rows",
        t0.elapsed().as_secs_f64(),
        p.groups_started.load(Relaxed),
        p.branches.load(Relaxed),
        p.open.load(Relaxed),
        p.leaves.load(Relaxed),
        p.pruned.load(Relaxed),
        p.regions_certain.load(Relaxed),
        p.regions_uncertain.load(Relaxed),
        p.max_depth.load(Relaxed),
        p.dual_fixes.load(Relaxed),
        kinds.join(", "),
        p.lp_nanos.load(Relaxed) as f64 / lps as f64 / 1e3,
        p.lp_rows.load(Relaxed) as f64 / lps as f64,
    );
}

#[test]
#[ignore = "probe (diagnosis aid, not a check): run it by name with -- --ignored --nocapture"]
fn probe_first_network_all_regions() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/abz25");
    if !dir.is_dir() {
        eprintln!("SKIP: ../shared/abz25 is not available");
        return;
    }
    let read = |p: &str| {
        let path = dir.join(p);
        (
            path.display().to_string(),
            std::fs::read_to_string(&path).unwrap(),
        )
    };
    let (f, x, m) = (
        read("spec/formula-var-cars-2cars"),
        read("spec/fixed"),
        read("spec/mapping"),
    );
    let spec = Spec::load(
        Source {
            name: &f.0,
            text: &f.1,
        },
        Source {
            name: &x.0,
            text: &x.1,
        },
        Source {
            name: &m.0,
            text: &m.1,
        },
    )
    .unwrap_or_else(|d| panic!("{}", d.render()));
    let poly = PolySpec::from_ncubev(&spec).unwrap();
    let net = nn::onnx::load(&dir.join("nets/highspeed-rew-1-adjusted.onnx")).unwrap();
    let secs = std::env::var("NNV_BIG_TIMEOUT").map_or(60, |v| v.parse().unwrap());
    let mut settings = nnv::Settings::default();
    if let Ok(s) = std::env::var("NNV_SETTINGS") {
        settings.apply_overrides(&s).unwrap();
    }
    let opts = PolyOptions {
        threads: 2,
        timeout: Some(Duration::from_secs(secs)),
        no_smt: true,
        settings,
        ..PolyOptions::default()
    };
    let progress = PolyProgress::default();
    let done = AtomicBool::new(false);
    let t0 = Instant::now();
    let out = std::thread::scope(|s| {
        s.spawn(|| {
            let engine_only = std::env::var("NNV_BIG_ENGINE_ONLY").is_ok();
            while !done.load(Relaxed) {
                for _ in 0..50 {
                    std::thread::sleep(Duration::from_millis(100));
                    let phase = progress.phase.lock().unwrap().clone();
                    if engine_only && phase == "decide" {
                        // The engine phase is over; the per-region decisions are not measured.
                        report(&progress.engine, t0);
                        eprintln!(
                            "engine phase done after {:.1} s",
                            t0.elapsed().as_secs_f64()
                        );
                        std::process::exit(0);
                    }
                }
                report(&progress.engine, t0);
            }
        });
        let r = verify_poly(
            &net,
            &poly,
            &opts,
            &nnv::simplex::DenseSimplex,
            &progress,
            &|_| {},
        );
        done.store(true, Relaxed);
        r
    })
    .unwrap();
    report(&progress.engine, t0);
    eprintln!("{}", serde_json::to_string(&out).unwrap());
}
