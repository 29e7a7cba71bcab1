//! VNN-COMP instances: the `test` set and all 297 `rl_benchmarks` instances against the verdicts
//! of nnenum and alpha-beta-CROWN (where the two agree).

mod common;
use common::*;
use nnv::{Mode, Verdict};
use std::collections::HashMap;

#[test]
fn vnncomp_test_set() {
    let Some(root) = shared() else {
        eprintln!("SKIP: ../shared not present");
        return;
    };
    let dir = root.join("vnncomp/test");
    let csv = std::fs::read_to_string(dir.join("test_instances.csv")).unwrap();
    let mut n = 0;
    for line in csv.lines().filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        // test_sat.onnx is expected sat; the others (test_unsat, nano, tiny, small) hold.
        let expected = if f[0].contains("_sat") {
            Verdict::Sat
        } else {
            Verdict::Unsat
        };
        let (o, _, net, spec) = run_files(
            &dir.join(f[0]),
            &dir.join(f[1]),
            Mode::FirstCounterexample,
            2,
        );
        assert_eq!(o.verdict, expected, "{line}");
        if let Some(c) = &o.counterexample {
            assert!(
                check_counterexample(&net, &spec, &c.input),
                "{line}: counterexample fails"
            );
        }
        n += 1;
    }
    assert_eq!(n, 5);
}

fn verdicts(path: &std::path::Path) -> HashMap<String, String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let vnnlib = f[2].rsplit('/').next().unwrap().to_string();
            (vnnlib, f[4].trim().to_string())
        })
        .collect()
}

/// Per-instance limit in the rl_benchmarks test (keeps the whole test to a few minutes).
const INSTANCE_TIMEOUT_S: u64 = 20;

#[test]
fn rl_benchmarks_agree_with_nnenum_and_abcrown() {
    let Some(root) = shared() else {
        eprintln!("SKIP: ../shared not present");
        return;
    };
    let dir = root.join("vnncomp/rl_benchmarks");
    let nnenum = verdicts(&dir.join("results-nnenum.csv"));
    let abc = verdicts(&dir.join("results-alpha_beta_crown.csv"));
    // The result files list 297 instances: the 296 of instances.csv plus the competition's
    // test_nano row (from ../test).
    let instances = std::fs::read_to_string(dir.join("instances.csv")).unwrap();
    let mut lines: Vec<String> = instances
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(String::from)
        .collect();
    lines.push("../test/test_nano.onnx,../test/test_nano.vnnlib,60".into());
    assert_eq!(lines.len(), 297);
    assert_eq!(nnenum.len(), 297);
    // Debug builds are ~30x slower: run every 15th instance there, all of them in release.
    let step = if cfg!(debug_assertions) {
        eprintln!(
            "SKIP: debug build runs every 15th rl_benchmarks instance; use --release for all 297"
        );
        15
    } else {
        1
    };
    let mut compared = 0;
    let mut timeouts: Vec<String> = Vec::new();
    let mut only_one: Vec<(String, String)> = Vec::new();
    let (mut total, mut slowest) = (0.0f64, 0.0f64);
    let mut nets: HashMap<String, nn::Network> = HashMap::new();
    // Per family: (instances, total s, slowest s); per instance: (s, name, verdict, branches, LPs).
    let mut families: HashMap<String, (usize, f64, f64)> = HashMap::new();
    let mut times: Vec<(f64, String, String, u64, u64)> = Vec::new();
    let mut cert_failures = 0u64;
    for line in lines.iter().step_by(step) {
        let f: Vec<&str> = line.split(',').collect();
        let t0 = std::time::Instant::now();
        let name = f[1].rsplit('/').next().unwrap().to_string();
        let net = nets
            .entry(f[0].to_string())
            .or_insert_with(|| nn::onnx::load(&dir.join(f[0])).unwrap());
        let text = std::fs::read_to_string(dir.join(f[1])).unwrap();
        let spec = nnv::vnnlib::parse(f[1], &text).unwrap();
        let options = nnv::Options {
            threads: 2,
            timeout: Some(std::time::Duration::from_secs(INSTANCE_TIMEOUT_S)),
            ..Default::default()
        };
        let (o, _) = run_with(net, &spec, &options);
        let ours = o.verdict.as_str();
        let (a, b) = (
            nnenum.get(&name).map(String::as_str),
            abc.get(&name).map(String::as_str),
        );
        // Never contradict a tool that found a counterexample or proved the property.
        for tool in [a, b].into_iter().flatten() {
            if tool == "sat" || tool == "unsat" {
                assert!(
                    ours == tool || ours == "unknown",
                    "{name}: ours {ours}, a tool says {tool}"
                );
            }
        }
        let one_tool = [a, b]
            .iter()
            .any(|t| matches!(t, Some("sat") | Some("unsat")));
        if one_tool && a != b {
            // Decided by one tool only (the other timed out): counted, must be decided too.
            only_one.push((name.clone(), ours.to_string()));
        }
        if a == b && matches!(a, Some("sat") | Some("unsat")) {
            if ours == "unknown" {
                // Only a timeout may leave an agreed instance open; counted and reported below.
                assert_eq!(o.verdict, Verdict::Unknown("timeout".into()), "{name}");
                timeouts.push(name.clone());
            } else {
                assert_eq!(Some(ours), a, "{name}: both tools say {a:?}, ours {ours}");
                compared += 1;
            }
        }
        if let Some(c) = &o.counterexample {
            assert!(
                check_counterexample(net, &spec, &c.input),
                "{name}: counterexample fails"
            );
        }
        let dt = t0.elapsed().as_secs_f64();
        slowest = slowest.max(dt);
        total += dt;
        let family = name.split("_case").next().unwrap_or(&name).to_string();
        let e = families.entry(family).or_insert((0, 0.0, 0.0));
        e.0 += 1;
        e.1 += dt;
        e.2 = f64::max(e.2, dt);
        times.push((dt, name.clone(), ours.to_string(), o.branches, o.lps));
        cert_failures += o.certificate_failures;
    }
    let mut fams: Vec<_> = families.into_iter().collect();
    fams.sort_by(|a, b| a.0.cmp(&b.0));
    for (f, (k, t, m)) in fams {
        eprintln!("rl_benchmarks: {f}: {k} instances, total {t:.2} s, slowest {m:.2} s");
    }
    eprintln!("rl_benchmarks: LP certificates that failed the exact check: {cert_failures}");
    times.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (dt, name, verdict, branches, lps) in times.iter().take(10) {
        eprintln!(
            "rl_benchmarks: slow: {name} {verdict} {dt:.3} s ({branches} branches, {lps} LPs)"
        );
    }
    eprintln!(
        "rl_benchmarks: {} instances, {compared} agreed verdicts matched, total {total:.2} s, slowest {slowest:.2} s",
        lines.len().div_ceil(step)
    );
    eprintln!("rl_benchmarks: agreed instances left open by the {INSTANCE_TIMEOUT_S} s timeout: {timeouts:?}");
    eprintln!("rl_benchmarks: decided by one tool only (ours): {only_one:?}");
    // Every agreed verdict is matched (a wrong verdict fails above regardless), and so is every
    // instance that only one tool decided (dubinsrejoin unsafe_25 and _53, nnenum timed out;
    // input splitting proves them; the slowest instance takes < 1 s of the 20 s limit).
    assert!(
        timeouts.is_empty() && only_one.iter().all(|(_, v)| v != "unknown"),
        "timeouts: {timeouts:?}, one-tool instances: {only_one:?}"
    );
    assert!(
        compared + timeouts.len() >= 295 / step,
        "compared {compared}"
    );
}

/// The library LP backend (microlp) as a cross-check of the dense simplex on a subset of the
/// rl_benchmarks: the same verdict on every instance both decide within the limit.
#[test]
fn rl_benchmarks_subset_microlp_agrees_with_dense_simplex() {
    let Some(root) = shared() else {
        eprintln!("SKIP: ../shared not present");
        return;
    };
    let dir = root.join("vnncomp/rl_benchmarks");
    let instances = std::fs::read_to_string(dir.join("instances.csv")).unwrap();
    let lines: Vec<&str> = instances.lines().filter(|l| !l.trim().is_empty()).collect();
    // Every 12th instance in release (25 instances of all three families), every 48th in debug.
    let step = if cfg!(debug_assertions) { 48 } else { 12 };
    let mut nets: HashMap<String, nn::Network> = HashMap::new();
    let (mut compared, mut sat, mut unsat) = (0, 0, 0);
    for line in lines.iter().step_by(step) {
        let f: Vec<&str> = line.split(',').collect();
        let net = nets
            .entry(f[0].to_string())
            .or_insert_with(|| nn::onnx::load(&dir.join(f[0])).unwrap());
        let text = std::fs::read_to_string(dir.join(f[1])).unwrap();
        let spec = nnv::vnnlib::parse(f[1], &text).unwrap();
        let options = nnv::Options {
            threads: 2,
            timeout: Some(std::time::Duration::from_secs(20)),
            ..Default::default()
        };
        let (dense, _) = run_lp(net, &spec, &options, &nnv::simplex::DenseSimplex);
        let (micro, _) = run_lp(net, &spec, &options, &nnv::lp::MicroLp);
        if dense.verdict == Verdict::Unknown("timeout".into())
            || micro.verdict == Verdict::Unknown("timeout".into())
        {
            continue;
        }
        assert_eq!(dense.verdict, micro.verdict, "{}", f[1]);
        compared += 1;
        match dense.verdict {
            Verdict::Sat => sat += 1,
            Verdict::Unsat => unsat += 1,
            _ => {}
        }
    }
    eprintln!("microlp cross-check: {compared} instances agree ({sat} sat, {unsat} unsat)");
    assert!(
        compared >= lines.len() / step - 2,
        "only {compared} compared"
    );
    assert!(sat > 0 && unsat > 0, "{sat} sat / {unsat} unsat");
}

/// One rl_benchmarks instance named by `NNV_INSTANCE` (e.g. `dubinsrejoin_case_unsafe_18`), for
/// profiling: `NNV_INSTANCE=... cargo test --release -p nnv --test vnncomp probe_one_instance -- --ignored --nocapture`.
#[test]
#[ignore = "probe (profiling aid, not a check): run it by name with -- --ignored --nocapture"]
fn probe_one_instance() {
    let Some(root) = shared() else {
        eprintln!("SKIP: ../shared not present");
        return;
    };
    let Ok(name) = std::env::var("NNV_INSTANCE") else {
        eprintln!("SKIP: NNV_INSTANCE not set");
        return;
    };
    let dir = root.join("vnncomp/rl_benchmarks");
    let onnx = name.split("_case").next().unwrap();
    let threads = std::env::var("NNV_THREADS").map_or(1, |t| t.parse().unwrap());
    let t0 = std::time::Instant::now();
    let network = nn::onnx::load(&dir.join(format!("onnx/{onnx}.onnx"))).unwrap();
    let text = std::fs::read_to_string(dir.join(format!("vnnlib/{name}.vnnlib"))).unwrap();
    let spec = nnv::vnnlib::parse(&name, &text).unwrap();
    let mut settings = nnv::Settings::default();
    if let Ok(s) = std::env::var("NNV_SETTINGS") {
        settings.apply_overrides(&s).unwrap();
    }
    let options = nnv::Options {
        threads,
        timeout: Some(std::time::Duration::from_secs(
            std::env::var("NNV_TIMEOUT").map_or(120, |t| t.parse().unwrap()),
        )),
        settings,
        ..Default::default()
    };
    let progress = nnv::Progress::default();
    let o = nnv::verify(
        &network,
        &spec,
        &options,
        &nnv::simplex::DenseSimplex,
        &progress,
        &|_| {},
    )
    .unwrap();
    let net = network;
    let kinds: Vec<String> = nnv::engine::LpKind::ALL
        .iter()
        .map(|k| {
            format!(
                "{k:?} {}",
                progress.lps_by_kind[*k as usize].load(std::sync::atomic::Ordering::Relaxed)
            )
        })
        .collect();
    eprintln!(
        "LPs: {}; certificate failures {}",
        kinds.join(", "),
        o.certificate_failures
    );
    let load = |a: &std::sync::atomic::AtomicU64| a.load(std::sync::atomic::Ordering::Relaxed);
    let lps = load(&progress.lps).max(1);
    eprintln!(
        "closed subtrees {} (leaves {}), deepest star {} split rows, stars entering each layer {:?}, \
         neurons decided by earlier multipliers {}, mean LP {:.1} us with {:.1} rows",
        load(&progress.pruned),
        load(&progress.leaves),
        load(&progress.max_depth),
        progress.layer_entries.iter().map(load).collect::<Vec<_>>(),
        load(&progress.dual_fixes),
        load(&progress.lp_nanos) as f64 / lps as f64 / 1e3,
        load(&progress.lp_rows) as f64 / lps as f64,
    );
    eprintln!(
        "{name} (layers {:?}): {} in {:.3} s, {} branches, {} LPs",
        net.layers
            .iter()
            .map(|l| (l.inputs, l.outputs, l.relu))
            .collect::<Vec<_>>(),
        o.verdict.as_str(),
        t0.elapsed().as_secs_f64(),
        o.branches,
        o.lps
    );
}
