//! `dlguard train --verify-loop` (issue 21): a budget it cannot meet ends `unsafe` with the
//! regions and no certificate; bad configurations are refused; the committed property is the
//! model's export; the committed verified network is re-verified and its certificate re-checked.

mod common;

use common::{read_json_lines, repo_file, scratch, spec_export, write, Cmd, NN_MONITOR_ENTRY};

const VERIFIED_CONFIG: &str = include_str!("../../../configs/train/verified.toml");
const PROPERTY: &str = "models/highway/nn-interface/all-cars-property.txt";
/// The 2-car property (the paper's set-up for its first network), Bmin = 3 with `fixed`.
const TWO_CARS_PROPERTY: &str = "models/highway/nn-interface/two-cars-property.txt";
const FIXED: &str = "models/highway/nn-interface/fixed-bmin";
const MAPPING: &str = "models/highway/nn-interface/mapping";

/// The committed configuration, started from the committed improved network (no training).
fn from_improved(extra: &str) -> String {
    VERIFIED_CONFIG.replace(
        "method = \"margin\"",
        &format!(
            "method = \"margin\"\ninit = \"{}\"{extra}",
            repo_file("nets/improved.onnx")
        ),
    )
}

#[test]
fn one_round_cannot_make_the_improved_network_safe_and_the_loop_says_unsafe() {
    let dir = scratch("verify_loop_one_round");
    let cfg = write(&dir, "loop.toml", &from_improved(""));
    let out = dir.join("v.onnx").display().to_string();
    let r = Cmd::new(&[
        "train",
        "--config",
        &cfg,
        "--verify-loop",
        "--rounds",
        "1",
        "--out",
        &out,
        "--json",
    ])
    .run();
    r.assert_code(1);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(j["verdict"], "unsafe", "{}", r.describe());
    assert_eq!(j["rounds"].as_array().unwrap().len(), 1);
    assert!(j["certificate"].is_null());
    assert!(!dir.join("v.cert.gz").exists(), "no certificate for unsafe");
    let regions = read_json_lines(&dir.join("v.regions.jsonl").display().to_string());
    let certain: Vec<_> = regions
        .iter()
        .filter(|r| r["status"] == "certain")
        .collect();
    assert_eq!(
        certain.len() as u64,
        j["final"]["certain"].as_u64().unwrap()
    );
    assert!(!certain.is_empty());
    assert!(certain.iter().all(|r| r["witness_input_exact"].is_array()));
    // The round log has the round.
    let log = std::fs::read_to_string(dir.join("v.rounds.csv")).unwrap();
    assert_eq!(log.lines().count(), 2, "{log}");
    assert!(log.lines().nth(1).unwrap().starts_with("1,unsafe,"));
}

#[test]
fn bad_loop_configurations_are_refused_with_exit_2() {
    let dir = scratch("verify_loop_bad_config");
    let out = dir.join("v.onnx").display().to_string();
    // `train --config CFG --verify-loop` exits 2 with `needle` in its message.
    let refused = |cfg: &str, needle: &str| {
        Cmd::new(&["train", "--config", cfg, "--verify-loop", "--out", &out])
            .run()
            .assert_code(2)
            .assert_stderr(needle);
    };
    // No [verify_loop] section.
    let plain = write(
        &dir,
        "plain.toml",
        include_str!("../../../configs/train/improved.toml"),
    );
    refused(&plain, "[verify_loop]");
    // An out-of-range key, located.
    let bad = write(
        &dir,
        "bad.toml",
        &VERIFIED_CONFIG.replace("q_margin = 0.5", "q_margin = -1"),
    );
    refused(&bad, "q_margin");
    // A property file that does not exist.
    let missing = write(
        &dir,
        "missing.toml",
        &VERIFIED_CONFIG.replace(PROPERTY, "no/such/property.txt"),
    );
    refused(&missing, "no/such/property.txt");
    // A property over other dimensions than the network's (refused before any training).
    let toy = write(&dir, "toy.txt", "(0 <= a & a <= 1) -> (o1 >= o2 | a < 1/2)");
    let toy_map = write(
        &dir,
        "toy-mapping",
        "\"a\" => (Input,1),\n\"o1\" => (Output,1),\n\"o2\" => (Output,2)\n",
    );
    let dims = write(
        &dir,
        "dims.toml",
        &VERIFIED_CONFIG
            .replace(PROPERTY, &toy)
            .replace(MAPPING, &toy_map)
            .replace(FIXED, ""),
    );
    refused(&dims, "1 inputs and 2 outputs, the network 25 and 3");
    // A starting network that is not ONNX, named.
    let junk = write(&dir, "junk.onnx", "not a protobuf \u{1F697}");
    let bad_init = write(
        &dir,
        "bad-init.toml",
        &from_improved("").replace(&repo_file("nets/improved.onnx"), &junk),
    );
    refused(&bad_init, "junk.onnx");
    // `parse --problem` with an entry the archive lacks.
    Cmd::new(&[
        "parse",
        "models/highway/abz25.kyx",
        "--problem",
        "ABZ/no such entry",
    ])
    .run()
    .assert_code(2)
    .assert_stderr("no entry named");
    // --rounds without --verify-loop, and --rounds 0.
    Cmd::new(&["train", "--config", &plain, "--rounds", "2", "--out", &out])
        .run()
        .assert_code(2);
    let cfg = write(&dir, "loop.toml", &from_improved(""));
    Cmd::new(&[
        "train",
        "--config",
        &cfg,
        "--verify-loop",
        "--rounds",
        "0",
        "--out",
        &out,
    ])
    .run()
    .assert_code(2)
    .assert_stderr("--rounds");
}

/// A committed property file equals the model's export with the given input bounds.
fn assert_property_is_the_models_export(property: &str, bounds: &str) {
    let dir = scratch(&format!(
        "verify_loop_property_{}",
        property.replace('/', "_")
    ));
    let r = spec_export("models/highway/abz25.kyx", bounds).run();
    r.assert_code(0);
    let kyx = write(&dir, "monitor.kyx", &r.stdout);
    let p = Cmd::new(&["parse", &kyx, "--problem", NN_MONITOR_ENTRY]).run();
    p.assert_code(0);
    assert_eq!(
        p.stdout,
        std::fs::read_to_string(repo_file(property)).unwrap(),
        "the committed property {property} differs from the model's export"
    );
}

#[test]
fn committed_properties_are_the_models_exports() {
    assert_property_is_the_models_export(
        PROPERTY,
        "models/highway/nn-interface/all-cars-bounds.txt",
    );
    assert_property_is_the_models_export(
        TWO_CARS_PROPERTY,
        "models/highway/nn-interface/two-cars-bounds.txt",
    );
}

/// A committed network's verdict against a property, re-verified with a fresh certificate, and
/// both that certificate and the committed one checked by the independent checker. No
/// `--setting`: `--certificate` alone must give a safe verdict a certificate without open regions.
fn assert_committed_network_is_safe(net: &str, committed_cert: &str, property: &str, fixed: &str) {
    let dir = scratch(&format!("verify_loop_committed_{}", net.replace('/', "_")));
    let cert = dir.join("again.cert.gz").display().to_string();
    let r = Cmd::new(&[
        "verify",
        "--net",
        net,
        "--spec",
        property,
        "--fixed",
        fixed,
        "--mapping",
        MAPPING,
        "--all-regions",
        "--certificate",
        &cert,
        "--quiet",
        "--json",
    ])
    .run();
    r.assert_code(0);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(j["verdict"], "safe", "{net}");
    assert_eq!(j["certificate"]["open_regions"], 0, "{net}");
    let text = |p: &str| std::fs::read_to_string(repo_file(p)).unwrap();
    let (formula, fixed, mapping) = (text(property), text(fixed), text(MAPPING));
    let onnx = std::fs::read(repo_file(net)).unwrap();
    for c in [repo_file(committed_cert), cert] {
        let bytes = certcheck::gunzip(&c, std::fs::read(&c).unwrap()).unwrap();
        let s = certcheck::check_property(
            &onnx,
            certcheck::Property::Ncubev {
                formula: &formula,
                fixed: &fixed,
                mapping: &mapping,
            },
            &bytes,
            &certcheck::Options::default(),
        )
        .unwrap_or_else(|e| panic!("{c}: {e:?}"));
        assert!(s.regions.is_empty(), "{c}: open regions");
    }
}

/// The improved regime's verified network (about a minute to verify, a minute to check).
#[test]
#[ignore = "slow: verifies nets/verified.onnx over all regions and checks its certificate"]
fn committed_verified_network_is_safe_and_its_certificate_checks() {
    assert_committed_network_is_safe(
        "nets/verified.onnx",
        "nets/verified.cert.gz",
        PROPERTY,
        FIXED,
    );
}

/// The first regime's verified 25-64-64-3 network, 2-car property, Bmin = 3 (under a second).
#[test]
fn committed_first_regime_verified_network_is_safe_and_its_certificate_checks() {
    assert_committed_network_is_safe(
        "nets/verified-first.onnx",
        "nets/verified-first.cert.gz",
        TWO_CARS_PROPERTY,
        "models/highway/nn-interface/fixed",
    );
}
