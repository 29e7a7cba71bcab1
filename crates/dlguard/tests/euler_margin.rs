//! The Euler-margin lemmas (`models/highway/euler-margin.kyx`, issue 16 §3) are proved by
//! `dlguard prove`, and each one with the margin or the shift made too small is not.

use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn prove(path: &std::path::Path) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .args(["prove", "--json"])
        .arg(path)
        .output()
        .expect("run dlguard");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

fn model() -> String {
    std::fs::read_to_string(repo().join("models/highway/euler-margin.kyx")).expect("bundled model")
}

#[test]
fn every_euler_lemma_is_proved() {
    let (code, out) = prove(&repo().join("models/highway/euler-margin.kyx"));
    assert_eq!(code, 0, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    let entries = v["entries"].as_array().expect("entries");
    assert_eq!(entries.len(), 5, "{out}");
    assert!(entries.iter().all(|e| e["status"] == "proved"), "{out}");
}

/// Each mutant weakens one lemma to a false formula; the prover must refuse every one.
#[test]
fn weakened_euler_lemmas_are_refused() {
    let src = model();
    let mutants = [
        // The shift is dt/2·v, not dt/3·v.
        ("dt/2*(v + a*dt)", "dt/3*(v + a*dt)"),
        // The frames' closed form with the wrong acceleration term.
        (
            "(x + dt/2*v = x0 + dt/2*v0 + v0*(k*dt) + a/2*(k*dt)^2)\n",
            "(x + dt/2*v = x0 + dt/2*v0 + v0*(k*dt) + a/3*(k*dt)^2)\n",
        ),
        // A margin without the braking term does not give the strict gap.
        (
            "d = dt/2*(vhi - vlo) + B*dt^2/2\n",
            "d = dt/2*(vhi - vlo)\n",
        ),
        // Euler's stop overshoots the plant's by more than a quarter frame of braking.
        (
            "v*dt - B/2*dt^2 <= v^2/(2*B)",
            "v*dt - B/4*dt^2 <= v^2/(2*B)",
        ),
        // Rolling back faster than one frame of braking leaves the margin.
        ("-B*dt <= v & v <= 0", "-3*B*dt <= v & v <= 0"),
    ];
    let dir = std::env::temp_dir().join(format!("dlguard-euler-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (k, (from, to)) in mutants.iter().enumerate() {
        assert_eq!(
            src.matches(from).count(),
            1,
            "mutant {k}: `{from}` must occur once"
        );
        let path = dir.join(format!("mutant{k}.kyx"));
        std::fs::write(&path, src.replacen(from, to, 1)).unwrap();
        let (code, out) = prove(&path);
        assert_eq!(code, 1, "mutant {k} ({to}) was not refused: {out}");
        let v: serde_json::Value = serde_json::from_str(&out).expect("json");
        let refused = v["entries"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["status"] != "proved")
            .count();
        assert_eq!(refused, 1, "mutant {k}: {out}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
