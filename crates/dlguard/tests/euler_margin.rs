//! The Euler-margin lemmas (`models/highway/euler-margin.kyx`, issue 16 §3) are proved by
//! `dlguard prove`, and each one with the margin or the shift made too small is not.

mod common;

use common::{dlguard, repo_text, scratch, write};

const MODEL: &str = "models/highway/euler-margin.kyx";

#[test]
fn every_euler_lemma_is_proved() {
    let run = dlguard(&["prove", "--json", MODEL]);
    let out = &run.assert_code(0).stdout;
    let entries = run.entries();
    assert_eq!(entries.len(), 5, "{out}");
    assert!(entries.iter().all(|e| e["status"] == "proved"), "{out}");
}

/// Each mutant weakens one lemma to a false formula; the prover must refuse every one.
#[test]
fn weakened_euler_lemmas_are_refused() {
    let src = repo_text(MODEL);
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
    let dir = scratch("weakened_euler_lemmas");
    for (k, (from, to)) in mutants.iter().enumerate() {
        assert_eq!(
            src.matches(from).count(),
            1,
            "mutant {k}: `{from}` must occur once"
        );
        let path = write(&dir, &format!("mutant{k}.kyx"), &src.replacen(from, to, 1));
        let run = dlguard(&["prove", "--json", &path]);
        let out = &run.stdout;
        assert_eq!(
            run.code,
            Some(1),
            "mutant {k} ({to}) was not refused: {out}"
        );
        let refused = run
            .entries()
            .iter()
            .filter(|e| e["status"] != "proved")
            .count();
        assert_eq!(refused, 1, "mutant {k}: {out}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
