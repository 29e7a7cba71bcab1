//! `dlguard monitor` end to end: synthesis from the bundled model, the paper's Lemma against the
//! artifact's simplified property (when ../shared is present), refutation of a wrong property,
//! and exit status 2 on bad input.

use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn dlguard(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .current_dir(repo())
        .args(args)
        .output()
        .expect("run dlguard");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const NN: &[&str] = &[
    "monitor",
    "models/highway/abz25.kyx",
    "--entry",
    "ABZ/NN controller step",
    "--rename",
    "y1post=x1post,y2post=x2post,y3post=x3post",
];

#[test]
fn synthesises_the_nn_monitor_as_json() {
    let mut a = NN.to_vec();
    a.push("--json");
    let (code, out, err) = dlguard(&a);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v["monitored"],
        serde_json::json!(["af", "t0", "y1", "y2", "y3"])
    );
    let mon = v["monitor"].as_str().unwrap();
    assert!(mon.contains("x1post") && mon.contains("afpost") && !mon.contains("exists"));
}

#[test]
fn proves_the_papers_simplification_lemma() {
    let spec = repo().join("../shared/abz25/spec/versaille-property.txt");
    if !spec.exists() {
        eprintln!("SKIP: ../shared/abz25 is absent");
        return;
    }
    let mut a = NN.to_vec();
    let s = spec.display().to_string();
    a.extend(["--check-against", &s]);
    let (code, _, err) = dlguard(&a);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("proved"), "{err}");
}

#[test]
fn refutes_a_too_permissive_property_with_a_counterexample() {
    let dir = std::env::temp_dir().join(format!("dlguard-mon-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("loose.txt");
    // Idle is always allowed: wrong, idling can be unsafe close behind a braking car.
    std::fs::write(
        &f,
        "Bmin > 0 & Bmax >= Bmin & Amax >= Amin & Amin > 0 & T > 0 & L > 0 & V > 0 & vf >= 0 & vl >= 0 & vf <= V & vl <= V & xf + L <= xl & xf + vf^2/(2*Bmin) + L < xl + vl^2/(2*Bmax) -> x1post >= x2post & x1post >= x3post | x2post > x1post & x2post >= x3post",
    )
    .unwrap();
    let mut a = NN.to_vec();
    let s = f.display().to_string();
    a.extend(["--check-against", &s]);
    let (code, _, err) = dlguard(&a);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("counterexample"), "{err}");
}

#[test]
fn bad_input_exits_2() {
    let (code, _, err) = dlguard(&["monitor", "models/highway/abz25.kyx", "--entry", "nope"]);
    assert_eq!(code, 2);
    assert!(err.contains("no entry"), "{err}");
    let (code, _, _) = dlguard(&["monitor", "does-not-exist.kyx", "--entry", "x"]);
    assert_eq!(code, 2);
}

#[test]
fn emitted_rust_compiles_and_agrees_with_exact_evaluation() {
    let mut a = NN.to_vec();
    a.extend(["--emit", "rust"]);
    let (code, src, err) = dlguard(&a);
    assert_eq!(code, 0, "{err}");
    let dir = std::env::temp_dir().join(format!("dlguard-emit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A driver: brake is allowed whenever the ego car is behind (x1 maximal); accelerating right
    // behind a slow car is not.
    let driver = format!(
        "{src}\nfn main() {{\n  let mut i = Inputs::default();\n  i.Amax = 5.0; i.Amin = 5.0; i.Bmax = 5.0; i.Bmin = 5.0; i.T = 1.0; i.L = 5.0; i.V = 40.0;\n  i.xf = 0.0; i.vf = 20.0; i.xl = 30.0; i.vl = 5.0; i.t = 3.0; i.t0post = 3.0;\n  i.x1post = 1.0; i.x2post = 0.0; i.x3post = 0.0; i.afpost = -5.0;\n  let brake = check(&i);\n  i.x1post = 0.0; i.x3post = 1.0; i.afpost = 5.0;\n  let accel = check(&i);\n  println!(\"{{brake}} {{accel}}\");\n}}\n"
    );
    let path = dir.join("m.rs");
    std::fs::write(&path, driver).unwrap();
    let exe = dir.join("m");
    let st = Command::new("rustc")
        .args(["--edition", "2021", "-O", "-o"])
        .arg(&exe)
        .arg(&path)
        .status()
        .expect("rustc");
    assert!(st.success(), "generated monitor does not compile");
    let out = Command::new(&exe).output().unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "true false");
}

/// Contradictory input bounds would make every exported property vacuous: refused.
#[test]
fn contradictory_input_bounds_are_refused() {
    let p = std::env::temp_dir().join(format!("dlguard-bounds-{}.txt", std::process::id()));
    std::fs::write(&p, "0 <= xf & xf <= -1").unwrap();
    let bounds = p.display().to_string();
    let mut a = NN.to_vec();
    a.extend([
        "--kind",
        "ctrl",
        "--emit",
        "spec",
        "--invariant",
        "invariantSimplified",
        "--input-bounds",
        &bounds,
    ]);
    let (code, _, err) = dlguard(&a);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("contradictory"), "{err}");
    let _ = std::fs::remove_file(p);
}
