//! Golden traces made with the real highway-env 1.12.1 by `tools/highway_env_traces.py`
//! (committed in `tests/data`, so this runs on a fresh clone without Python).
//!
//! Each case is replayed from its seed and actions and must agree bit for bit, and the CSV
//! line we print must equal the one Python wrote (floats as `repr`). The edge cases each
//! case was chosen for (crashes, pending impacts, negative speeds, overshoot, perception
//! limits, ...) are checked to really occur, so a regenerated data set cannot silently
//! lose coverage.

mod common;

use common::{cell_f64, crate_dir, read_csv, DiffTracker};
use highway::config::{ActionConfig, EnvConfig, OtherVehicles};
use highway::trace::{csv_header, csv_line, run_trace};
use highway::HighwayEnv;
use serde_json::Value;
use std::collections::BTreeSet;

/// The manifest's highway-env config dict as an [`EnvConfig`], read by the one reader of such
/// dicts (`highway::dict`, which the Python package uses too) onto the case's preset.
fn config_from(case: &Value) -> EnvConfig {
    let env_id = case["env_id"].as_str().unwrap();
    let base = EnvConfig::preset(env_id).unwrap_or_else(|| panic!("unknown env {env_id}"));
    highway::dict::apply(&base, &case["config"]).unwrap_or_else(|e| panic!("{env_id}: {e}"))
}

fn steps(case: &Value, key: &str) -> Vec<usize> {
    case["observed"][key]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect()
}

#[test]
fn golden_traces_match_highway_env() {
    let data = crate_dir().join("tests/data");
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("golden_manifest.json")).unwrap())
            .unwrap();
    let cases = manifest["cases"].as_array().unwrap();
    assert!(
        cases.len() >= 20,
        "expected the full golden set, found {} cases",
        cases.len()
    );
    let mut diffs = DiffTracker::default();
    let mut covered: BTreeSet<&str> = BTreeSet::new();
    let columns: Vec<String> = csv_header().split(',').map(str::to_string).collect();
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let cfg = config_from(case);
        let actions: Vec<usize> = case["actions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_u64().unwrap() as usize)
            .collect();
        let seed = case["seed"].as_u64().unwrap();
        let file = data.join(case["file"].as_str().unwrap());
        let expected = read_csv(&file);
        let raw = std::fs::read_to_string(&file).unwrap();
        let mut lines = raw.lines();
        assert_eq!(lines.next().unwrap(), csv_header(), "{name}: header");
        let mut env = HighwayEnv::new(cfg.clone()).unwrap();
        let rows = run_trace(&mut env, seed, &actions).unwrap();
        assert_eq!(rows.len(), expected.len(), "{name}: row count");
        for (r, (ours, theirs)) in rows.iter().zip(&expected).enumerate() {
            let ours_line = csv_line(ours);
            let ours_cells: Vec<&str> = ours_line.split(',').collect();
            for (c, col) in columns.iter().enumerate() {
                let t = &theirs[col];
                if t.is_empty() {
                    assert_eq!(ours_cells[c], "", "{name} row {r} {col}");
                } else {
                    let ctx = format!("{name} row {r}");
                    diffs.check(
                        col,
                        cell_f64(theirs, col),
                        ours_cells[c].parse().unwrap(),
                        &ctx,
                    );
                }
            }
            let line = lines.next().unwrap();
            if diffs.max() == 0.0 {
                assert_eq!(
                    ours_line, line,
                    "{name} row {r}: printed form differs from Python repr"
                );
            }
        }
        // Edge-case coverage, re-derived from our own run of the case.
        for row in &expected {
            let v = cell_f64(row, "ego_v");
            if v < 0.0 {
                covered.insert("negative speed");
            }
            if v > 40.0 {
                covered.insert("speed above 40");
            }
            if row["ego_crashed"] == "1" {
                covered.insert("crash");
            }
            let gap = cell_f64(row, "v1_x") - cell_f64(row, "ego_x") - 5.0;
            if gap < 0.0 {
                covered.insert("visible overlap");
            }
        }
        if cfg.simulation_frequency == 5 {
            covered.insert("5 Hz");
        }
        if matches!(cfg.action, ActionConfig::Meta { lateral: true, .. }) {
            covered.insert("5-action meta");
        }
        if cfg.traffic.others == OtherVehicles::Braking {
            covered.insert("braking traffic");
            if cfg.traffic.braking_min_speed > 0.0 {
                // The braking cars settle at their minimum speed, from below it never.
                let last = expected.last().unwrap();
                let v1 = cell_f64(last, "v1_v");
                if (v1 - cfg.traffic.braking_min_speed).abs() < 0.05 {
                    covered.insert("braking cars held at MIN_SPEED 1.0");
                }
            }
        }
        if matches!(cfg.action, ActionConfig::Asymmetric { .. }) {
            covered.insert("asymmetric ego action");
        }
        if cfg.vehicles_count == 20 && cfg.vehicles_density == 0.5 && !cfg.others_check_collisions {
            covered.insert("highway-fast-v0 20 cars density 0.5");
        }
        let mut env = HighwayEnv::new(cfg).unwrap();
        env.reset(seed);
        let pending = steps(case, "pending_impact");
        let hidden = steps(case, "hidden_behind");
        let visible = steps(case, "visible_behind");
        let beyond = steps(case, "beyond_200");
        let sideways = steps(case, "y_displaced");
        let idm_crash = steps(case, "others_crashed");
        for (k, &a) in actions.iter().enumerate() {
            let res = env.step(a).unwrap();
            let step = k + 1;
            let ego = env.cars()[0];
            let ours_pending = ego.impact.is_some() && !ego.crashed;
            assert_eq!(
                ours_pending,
                pending.contains(&step),
                "{name} step {step}: pending impact"
            );
            if ours_pending {
                assert!(
                    !res.terminated,
                    "{name}: a pending impact is not yet a crash"
                );
                covered.insert("pending impact on the last sub-step");
            }
            let dxs: Vec<f64> = env.cars()[1..].iter().map(|c| c.x - ego.x).collect();
            assert_eq!(
                dxs.iter().any(|&d| d <= -10.0),
                hidden.contains(&step),
                "{name} step {step}: hidden car"
            );
            assert_eq!(
                dxs.iter().any(|&d| -10.0 < d && d < 0.0),
                visible.contains(&step),
                "{name} step {step}"
            );
            assert_eq!(
                dxs.iter().any(|&d| d >= 200.0),
                beyond.contains(&step),
                "{name} step {step}: 200 m"
            );
            let others_only = !ego.crashed && env.cars()[1..].iter().any(|c| c.crashed);
            assert_eq!(
                others_only,
                idm_crash.contains(&step),
                "{name} step {step}: IDM-IDM crash"
            );
            if others_only {
                covered.insert("collision between IDM cars");
            }
            let displaced = env.cars().iter().any(|c| c.y != 0.0);
            assert_eq!(
                displaced,
                sideways.contains(&step),
                "{name} step {step}: sideways impact"
            );
            if displaced {
                covered.insert("sideways impact (5 Hz deep overlap)");
            }
            if hidden.contains(&step) {
                covered.insert("car more than 10 m behind");
            }
            if visible.contains(&step) {
                covered.insert("car less than 10 m behind");
            }
            if beyond.contains(&step) {
                covered.insert("car beyond 200 m");
            }
        }
    }
    eprintln!(
        "compared {} values over {} cases, max |diff| = {:e}",
        diffs.compared,
        cases.len(),
        diffs.max()
    );
    assert!(
        diffs.max() == 0.0,
        "golden traces differ:\n{}",
        diffs.report()
    );
    for needed in [
        "braking traffic",
        "braking cars held at MIN_SPEED 1.0",
        "asymmetric ego action",
        "negative speed",
        "speed above 40",
        "crash",
        "visible overlap",
        "5 Hz",
        "5-action meta",
        "highway-fast-v0 20 cars density 0.5",
        "pending impact on the last sub-step",
        "car more than 10 m behind",
        "car less than 10 m behind",
        "car beyond 200 m",
        "sideways impact (5 Hz deep overlap)",
        "collision between IDM cars",
    ] {
        assert!(
            covered.contains(needed),
            "golden data no longer covers: {needed}"
        );
    }
}

/// The same cases made with numpy's AVX-512 (SVML) `exp`/`pow` left on
/// (`tools/highway_env_traces.py --native-simd`, `tests/data/native_simd`): those differ from
/// libm in the last bit, so here agreement is to 1e-9 (the tolerance), with all
/// flags equal, instead of bit for bit.
#[test]
fn native_simd_traces_agree_to_1e_9() {
    let data = crate_dir().join("tests/data/native_simd");
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("golden_manifest.json")).unwrap())
            .unwrap();
    assert_eq!(
        manifest["NPY_DISABLE_CPU_FEATURES"], "",
        "made with numpy's own dispatch"
    );
    let columns: Vec<String> = csv_header().split(',').map(str::to_string).collect();
    let mut diffs = DiffTracker::default();
    let mut some_differ = false;
    for case in manifest["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let actions: Vec<usize> = case["actions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_u64().unwrap() as usize)
            .collect();
        let mut env = HighwayEnv::new(config_from(case)).unwrap();
        let rows = run_trace(&mut env, case["seed"].as_u64().unwrap(), &actions).unwrap();
        let expected = read_csv(&data.join(case["file"].as_str().unwrap()));
        assert_eq!(rows.len(), expected.len(), "{name}");
        for (r, (ours, theirs)) in rows.iter().zip(&expected).enumerate() {
            let line = csv_line(ours);
            for (col, cell) in columns.iter().zip(line.split(',')) {
                let t = &theirs[col];
                if t.is_empty()
                    || col.ends_with("crashed")
                    || col == "terminated"
                    || col == "truncated"
                {
                    assert_eq!(cell, t, "{name} row {r} {col}");
                    continue;
                }
                let (a, b): (f64, f64) = (cell.parse().unwrap(), t.parse().unwrap());
                some_differ |= a.to_bits() != b.to_bits() && !(a.is_nan() && b.is_nan());
                diffs.check(col, b, a, &format!("{name} row {r}"));
            }
        }
    }
    eprintln!(
        "native-SIMD highway-env vs port: max |diff| = {:e}",
        diffs.max()
    );
    assert!(diffs.max() <= 1e-9, "{}", diffs.report());
    assert!(
        some_differ,
        "expected last-bit differences from SVML exp/pow in this data set"
    );
}
