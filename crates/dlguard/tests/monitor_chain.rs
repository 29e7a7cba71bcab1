//! The chain model -> ModelPlex controller monitor -> exported verification property -> network
//! verification, without hand-copied formulas: `dlguard monitor --emit spec --invariant ...`
//! feeds `dlguard verify --spec-kyx` directly.

mod common;

use common::{
    abz25, monitor_nn, read_json_lines, repo_file, repo_text, scratch, spec_export, write, Cmd,
    Run, ABZ25, ABZ25_NN_PROPERTY, NN_MONITOR_ENTRY,
};
use logic::ast::Formula;
use logic::Rational;
use modelplex::cases::{CaseProver, CaseVerdict};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The four observed variables of the small test networks, as the artifact scales them.
const SMALL_MAPPING: &str = "\"xfNet\" => (Input,1),\n\"vfNet\" => (Input,2),\n\"xlNet\" => (Input,3),\n\"vlNet\" => (Input,4),\n\"x1post\" => (Output,1),\n\"x2post\" => (Output,2),\n\"x3post\" => (Output,3)\n";
const SMALL_FIXED: &str = "\"Amax\"=>5.0,\n\"Amin\"=>5.0,\n\"Bmin\"=>5.0,\n\"Bmax\"=>5.0,\n\"T\"=>1.0,\n\"L\"=>5,\n\"V\"=>40,\n\"xf\" => \"5*40*xfNet\",\n\"vf\" => \"2*40*vfNet\",\n\"xl\" => \"5*40*(xlNet+xfNet)\",\n\"vl\" => \"2*40*(vlNet+vfNet)\"\n";
const SMALL_BOUNDS: &str = "0 <= xfNet & xfNet <= 1 & -1 <= vfNet & vfNet <= 1 & -1 <= xlNet & xlNet <= 1 & -1 <= vlNet & vlNet <= 1";

/// Runs the export on `model` with the input bounds in the file `bounds`.
fn export(model: &str, bounds: &str, extra: &[&str]) -> Run {
    spec_export(model, bounds).args(extra).run()
}

struct Exported {
    /// The emitted archive.
    path: String,
    /// The JSON report of the export (a second run with `--json`).
    report: serde_json::Value,
    dir: PathBuf,
}

/// The export of the unmodified model with the small networks' bounds, shared by the tests
/// (each export proves its side conditions with Z3, which takes a while).
fn exported() -> &'static Exported {
    static E: OnceLock<Exported> = OnceLock::new();
    E.get_or_init(|| {
        let dir = scratch("export");
        let bounds = write(&dir, "bounds", SMALL_BOUNDS);
        let report = export(ABZ25, &bounds, &["--json"]).assert_code(0).json();
        let text = report["emitted"]
            .as_str()
            .expect("emitted archive")
            .to_string();
        let path = write(&dir, "monitor.kyx", &text);
        Exported { path, report, dir }
    })
}

fn exported_problem(path: &str) -> Formula {
    let text = std::fs::read_to_string(path).unwrap();
    let archive = logic::parse_archive(path, &text).expect("the emitted archive parses");
    let entry = archive
        .entries
        .iter()
        .find(|e| e.name == NN_MONITOR_ENTRY)
        .expect("exported entry");
    entry.check().expect("the emitted entry is well-formed");
    entry.expanded_problem().unwrap()
}

fn split_imply(f: &Formula) -> (Formula, Formula) {
    match f {
        Formula::Imply(a, b) => ((**a).clone(), (**b).clone()),
        other => panic!("not an implication: {other:?}"),
    }
}

#[test]
fn export_parses_and_every_side_condition_is_proved() {
    let e = exported();
    let r = &e.report["export"];
    assert_eq!(r["status"], "proved", "{r}");
    let eliminated: Vec<&str> = r["eliminated"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(eliminated, ["afpost", "t0post"], "{r}");
    let names: Vec<&str> = r["side_conditions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(names.iter().any(|n| n.starts_with("(a)")), "{r}");
    assert!(names.iter().any(|n| n.starts_with("(b)")), "{r}");
    for c in r["side_conditions"].as_array().unwrap() {
        assert!(c["cases"].as_u64().unwrap() >= 1, "{c}");
    }
    // Three branches (brake, idle, accelerate): braking is accepted for every deceleration in the
    // context's interval (nothing pinned, the branch simplifies to true), idle and accelerate
    // pin afpost by the one-point rule.
    let branches = r["branches"].as_array().unwrap();
    assert_eq!(branches.len(), 3, "{r}");
    assert!(branches.iter().all(|b| b["dead"] == false), "{r}");
    assert_eq!(branches[0]["monitor"], "true", "{r}");
    assert_eq!(branches[0]["pinned"].as_array().unwrap().len(), 0, "{r}");
    assert_eq!(branches[1]["pinned"][0], "afpost := 0", "{r}");
    assert_eq!(branches[2]["pinned"][0], "afpost := Amax", "{r}");
    assert_eq!(r["equations"][0], "t0post := t", "{r}");
    // The property speaks only of what the network observes, its outputs and the constants.
    let problem = exported_problem(&e.path);
    let free = modelplex::free_vars(&problem);
    let allowed = [
        "xf", "vf", "xl", "vl", "x1post", "x2post", "x3post", "xfNet", "vfNet", "xlNet", "vlNet",
        "Amax", "Amin", "Bmax", "Bmin", "T", "L", "V",
    ];
    for v in &free {
        assert!(
            allowed.contains(&v.as_str()),
            "unexpected `{v}` in {problem:?}"
        );
    }
    for v in ["af", "al", "t", "t0", "afpost", "t0post", "y1post"] {
        assert!(!free.contains(v), "`{v}` left in the exported property");
    }
}

/// The artifact's property (`versaille-property.txt`, verbatim as the problem of the entry
/// "ABZ/Simplified NN property" beside the model), split at its implication.
fn artifact_property() -> (Formula, Formula) {
    let text = repo_text(ABZ25_NN_PROPERTY);
    let archive = logic::parse_archive(&repo_file(ABZ25_NN_PROPERTY), &text).unwrap();
    let entry = archive
        .entries
        .iter()
        .find(|e| e.name == "ABZ/Simplified NN property")
        .unwrap();
    split_imply(&entry.expanded_problem().unwrap())
}

#[test]
fn exported_monitor_is_equivalent_to_the_artifact_property_under_the_invariant() {
    let e = exported();
    let (pre, post) = split_imply(&exported_problem(&e.path));
    let (artifact_pre, artifact_post) = artifact_property();
    let oracle = smt::Z3Oracle::shared_context();
    let opts = smt::QueryOptions {
        timeout: Some(std::time::Duration::from_secs(60)),
    };
    let mut prover = CaseProver::new(&oracle, opts);
    // invariant -> (exported <-> artifact postcondition)
    let goal = Formula::Equiv(Box::new(post.clone()), Box::new(artifact_post.clone()));
    let v = prover.prove(vec![artifact_pre.clone()], goal);
    assert!(matches!(v, CaseVerdict::Valid { .. }), "{v:?}");
    // The exported precondition is the bounds and the same invariant.
    let bounds = logic::parse_formula(SMALL_BOUNDS).unwrap();
    let same_pre = Formula::Equiv(
        Box::new(pre),
        Box::new(Formula::And(Box::new(bounds), Box::new(artifact_pre))),
    );
    let v = prover.prove(vec![], same_pre);
    assert!(matches!(v, CaseVerdict::Valid { .. }), "{v:?}");
    // The check can fail: the artifact's postcondition without its accelerate case differs.
    let no_accel = logic::parse_formula("x1post >= x2post & x1post >= x3post").unwrap();
    let goal = Formula::Equiv(Box::new(post), Box::new(no_accel));
    let mut prover = CaseProver::new(&oracle, smt::QueryOptions::default());
    let v = prover.prove(vec![artifact_property().0], goal);
    assert!(matches!(v, CaseVerdict::Invalid(_)), "{v:?}");
}

/// A 4-input network: hidden `h1 = relu(5.5 - 10 xlNet)`, `h2 = relu(10 vfNet - 0.5)`, outputs
/// `(brake, idle, accelerate)` given by `kind`.
fn small_net(dir: &Path, kind: &str) -> String {
    let hidden = nn::Layer::from_f64(
        4,
        2,
        vec![0.0, 0.0, -10.0, 0.0, 0.0, 10.0, 0.0, 0.0],
        vec![5.5, -0.5],
        true,
    )
    .unwrap();
    let (w, b) = match kind {
        "brake" => (vec![0.0; 6], vec![1.0, 0.0, 0.0]),
        "accelerate" => (vec![0.0; 6], vec![0.0, 0.0, 1.0]),
        // Accelerates only when h1 + h2 < 1/2, i.e. xlNet > 1/2 (a gap over 100 m) and
        // vfNet < 1/10 (under 8 m/s): safe with Bmin = 5 (the stopping distance is < 33 m).
        "careful" => (vec![0.0, 0.0, 0.0, 0.0, -1.0, -1.0], vec![0.5, 0.0, 1.0]),
        other => panic!("{other}"),
    };
    let out = nn::Layer::from_f64(2, 3, w, b, false).unwrap();
    let net = nn::Network::new(vec![hidden, out]).unwrap();
    let p = dir.join(format!("{kind}.onnx"));
    nn::onnx::save(&net, &p, nn::onnx::ExportPrecision::F32).unwrap();
    p.display().to_string()
}

/// `dlguard verify` of the small network `net` against the exported archive `spec`.
fn verify_small(dir: &Path, net: &str, spec: &str, regions: Option<&str>) -> serde_json::Value {
    let mapping = write(dir, "mapping", SMALL_MAPPING);
    let fixed = write(dir, "fixed", SMALL_FIXED);
    let mut args = vec![
        "verify",
        "--net",
        net,
        "--spec-kyx",
        spec,
        "--entry",
        NN_MONITOR_ENTRY,
        "--fixed",
        &fixed,
        "--mapping",
        &mapping,
        "--all-regions",
        "--json",
        "--quiet",
    ];
    if let Some(r) = regions {
        args.extend_from_slice(&["--regions", r]);
    }
    Cmd::new(&args).run().verdict_json()
}

fn rational(s: &str) -> Rational {
    s.parse::<Rational>()
        .unwrap_or_else(|e| panic!("{s}: {e:?}"))
}

#[test]
fn always_brake_is_safe_and_always_accelerate_is_unsafe_with_exact_witnesses() {
    let e = exported();
    let dir = scratch("small");
    let brake = small_net(&dir, "brake");
    let v = verify_small(&dir, &brake, &e.path, None);
    assert_eq!(v["verdict"], "safe", "{v}");

    let accel = small_net(&dir, "accelerate");
    let regions = dir.join("regions.jsonl").display().to_string();
    let v = verify_small(&dir, &accel, &e.path, Some(&regions));
    assert_eq!(v["verdict"], "unsafe", "{v}");
    let certain = v["regions"]["certain"].as_u64().unwrap();
    assert!(certain > 0, "{v}");

    // Re-evaluate every certain witness in exact rationals: the network exactly, the physical
    // variables by the fixed scaling, the exported precondition true and the monitor false.
    let (pre, post) = split_imply(&exported_problem(&e.path));
    let net = nn::onnx::load(Path::new(&accel)).unwrap();
    let consts = [
        ("Amax", 5),
        ("Amin", 5),
        ("Bmin", 5),
        ("Bmax", 5),
        ("T", 1),
        ("L", 5),
        ("V", 40),
    ];
    let mut checked = 0;
    for r in read_json_lines(&regions) {
        if r["status"] != "certain" {
            continue;
        }
        let x: Vec<Rational> = r["witness_input_exact"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| rational(s.as_str().unwrap()))
            .collect();
        let y = net.forward_exact(&x);
        let mut env: BTreeMap<String, Rational> = BTreeMap::new();
        for (k, c) in consts {
            env.insert(k.into(), Rational::from_integer(c.into()));
        }
        let n = |i: usize| x[i].clone();
        let k200 = Rational::from_integer(200.into());
        let k80 = Rational::from_integer(80.into());
        env.insert("xfNet".into(), n(0));
        env.insert("vfNet".into(), n(1));
        env.insert("xlNet".into(), n(2));
        env.insert("vlNet".into(), n(3));
        env.insert("xf".into(), &k200 * n(0));
        env.insert("vf".into(), &k80 * n(1));
        env.insert("xl".into(), &k200 * (n(2) + n(0)));
        env.insert("vl".into(), &k80 * (n(3) + n(1)));
        for (j, name) in ["x1post", "x2post", "x3post"].iter().enumerate() {
            env.insert((*name).into(), y[j].clone());
        }
        assert_eq!(
            logic::eval::eval_formula_exact(&pre, &env),
            Ok(true),
            "witness outside the precondition: {r}"
        );
        assert_eq!(
            logic::eval::eval_formula_exact(&post, &env),
            Ok(false),
            "witness satisfies the exported monitor: {r}"
        );
        checked += 1;
    }
    assert_eq!(checked as u64, certain);
}

#[test]
fn wrong_contexts_and_invariants_change_the_verdict_or_are_refused() {
    let e = exported();
    let dir = scratch("mutants");
    let careful = small_net(&dir, "careful");
    let v = verify_small(&dir, &careful, &e.path, None);
    assert_eq!(
        v["verdict"], "safe",
        "the careful network accelerates only safely: {v}"
    );

    let model = repo_text(ABZ25);
    let bounds = write(&dir, "bounds", SMALL_BOUNDS);
    let mutant = |name: &str, from: &str, to: &str| -> String {
        assert!(model.contains(from), "{from}");
        write(&dir, name, &model.replacen(from, to, 1))
    };

    // The software accelerates with Amax + 1, which the model does not allow: accelerating is
    // never accepted, so the careful network now violates the exported property.
    let m = mutant("accel.kyx", "-> afpost = Amax)", "-> afpost = Amax + 1)");
    let run = export(&m, &bounds, &[]);
    let (stdout, err) = (&run.stdout, &run.stderr);
    match run.code {
        Some(3) => assert!(err.contains("refused"), "{err}"),
        Some(0) => {
            assert!(err.contains("rejects the context's choice"), "{err}");
            let spec = write(&dir, "accel-monitor.kyx", stdout);
            let v = verify_small(&dir, &careful, &spec, None);
            assert_eq!(v["verdict"], "unsafe", "{v}");
        }
        other => panic!("exit {other:?}: {err}"),
    }

    // A context that does not say how t0 is set leaves the clock in the monitor: refused.
    let m = mutant("clock.kyx", "t0post = t & ", "");
    let run = export(&m, &bounds, &[]);
    let err = &run.assert_code(3).stderr;
    assert!(
        err.contains("t0post") || err.contains("not observed"),
        "{err}"
    );

    // An invariant stronger than what invBack gives (twice the gap): side condition (a) fails.
    let m = mutant(
        "strong.kyx",
        "xf + L <= xl & xf + vf^2/(2*Bmin) + L < xl + vl^2/(2*Bmax);",
        "xf + 2*L <= xl & xf + vf^2/(2*Bmin) + L < xl + vl^2/(2*Bmax);",
    );
    export(&m, &bounds, &[]).assert_code(3).assert_stderr("(a)");
}

/// The conjuncts of the artifact's precondition that are not conjuncts of its simplified
/// property's precondition: the input box, the presence flags and the ordering of the other cars.
fn artifact_observation_bounds(shared: &Path) -> String {
    let text =
        std::fs::read_to_string(shared.join("spec/formula-var-cars-arbitrary-cars")).unwrap();
    let full = logic::parse_formula(&text).expect("artifact formula parses as dL");
    let (pre, _) = split_imply(&full);
    let (inv, _) = artifact_property();
    let mut inv_parts = Vec::new();
    modelplex::onepoint::flatten_and(inv, &mut inv_parts);
    let mut parts = Vec::new();
    modelplex::onepoint::flatten_and(pre, &mut parts);
    let before = parts.len();
    parts.retain(|p| !inv_parts.contains(p));
    assert_eq!(
        before - parts.len(),
        inv_parts.len(),
        "every invariant conjunct found"
    );
    logic::printer::print_formula(&modelplex::onepoint::rebuild_and(parts))
}

/// On the paper's improved network the chain and the artifact's formula give the same verdict.
/// Takes about 35 s in release on the 2-core machine (two all-regions runs and the export's Z3
/// side conditions).
#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn chain_agrees_with_the_artifact_formula_on_the_improved_network() {
    let Some(abz) = abz25("") else {
        return;
    };
    let dir = scratch("improved");
    let bounds = write(&dir, "bounds", &artifact_observation_bounds(&abz.dir));
    let exported = export(ABZ25, &bounds, &[]);
    let spec = write(&dir, "monitor.kyx", &exported.assert_code(0).stdout);
    let net = abz.file("nets/nn_small_improved-ld-adjusted.onnx");
    let run = |prop: &[&str]| -> serde_json::Value {
        let cmd = Cmd::new(&["verify", "--net", &net])
            .args(prop)
            .args(abz.fixed_mapping("fixed-bmin"))
            .args(["--all-regions", "--json", "--quiet"]);
        let v = cmd.run().json();
        eprintln!("{}: {v}", cmd.line());
        v
    };
    let chain = run(&["--spec-kyx", &spec, "--entry", NN_MONITOR_ENTRY]);
    let artifact = run(&["--spec", &abz.file("spec/formula-var-cars-arbitrary-cars")]);
    assert_eq!(chain["verdict"], artifact["verdict"], "{chain}\n{artifact}");
    assert_eq!(chain["verdict"], "unsafe");
    // Same precondition, and postconditions proved equivalent under it: the search sees the
    // same problem (measured twice: identical counts, 2534 certain of 2761 leaf regions in 168
    // patterns). The engine is deterministic; which regions end up certain or uncertain can
    // depend on Z3 timeouts on a loaded machine, so the certain counts may differ by at most the
    // other run's uncertain regions.
    let n = |v: &serde_json::Value, k: &str| v["regions"][k].as_u64().unwrap();
    assert_eq!(
        n(&chain, "leaves"),
        n(&artifact, "leaves"),
        "{chain}\n{artifact}"
    );
    assert!(n(&chain, "certain") + n(&chain, "uncertain") >= n(&artifact, "certain"));
    assert!(n(&artifact, "certain") + n(&artifact, "uncertain") >= n(&chain, "certain"));
}

#[test]
fn rename_onto_an_observed_variable_is_bad_input() {
    let dir = scratch("rename");
    let bounds = write(&dir, "bounds", SMALL_BOUNDS);
    monitor_nn(ABZ25)
        .args([
            "--emit",
            "spec",
            "--invariant",
            "invariantSimplified",
            "--input-bounds",
            &bounds,
            "--rename",
            "y1post=vf",
        ])
        .run()
        .assert_code(2)
        .assert_stderr("already occurs");
    // An unknown invariant name is bad input too.
    monitor_nn(ABZ25)
        .args(["--emit", "spec", "--invariant", "noSuchInvariant"])
        .run()
        .assert_code(2)
        .assert_stderr("noSuchInvariant");
}

/// Keeps the scratch directory of the shared export alive until the tests end.
#[test]
fn export_scratch_exists() {
    assert!(exported().dir.is_dir());
}
