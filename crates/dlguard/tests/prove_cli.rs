//! Runs the built `dlguard prove` on a small archive written here.

mod common;

use common::{on_path, scratch, write, Cmd, Run, ABZ25, ABZ25_NN_PROPERTY};

const ARCHIVE: &str = r#"
ArchiveEntry "Stopping car"
  ProgramVariables Real x; Real v; Real a; Real t; End.
  Definitions Real A; Real B; Real S; Real ep; End.
  Problem
    A > 0 & B > 0 & ep > 0 & v >= 0 & x + v^2/(2*B) <= S
    -> [{ { ?x + v^2/(2*B) + (A/B+1)*(A/2*ep^2 + ep*v) <= S; a := A; ++ a := -B; }
          t := 0;
          {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep}
        }*@invariant(v >= 0 & x + v^2/(2*B) <= S)] x <= S
  End.
End.

ArchiveEntry "Stopping car, safety margin"
  ProgramVariables Real x; Real v; Real a; Real t; End.
  Definitions Real A; Real B; Real S; Real ep; End.
  Problem
    A > 0 & B > 0 & ep > 0 & v >= 0 & x + v^2/(2*B) <= S
    -> [{ { ?x + v^2/(2*B) + (A/B+1)*(A/2*ep^2 + ep*v) <= S; a := A; ++ a := -B; }
          t := 0;
          {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep}
        }*@invariant(v >= 0 & x + v^2/(2*B) <= S)] x <= S + 1
  End.
End.

ArchiveEntry "Stopping car, no reaction term"
  ProgramVariables Real x; Real v; Real a; Real t; End.
  Definitions Real A; Real B; Real S; Real ep; End.
  Problem
    A > 0 & B > 0 & ep > 0 & v >= 0 & x + v^2/(2*B) <= S
    -> [{ { ?x + v^2/(2*B) <= S; a := A; ++ a := -B; }
          t := 0;
          {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep}
        }*@invariant(v >= 0 & x + v^2/(2*B) <= S)] x <= S
  End.
End.
"#;

/// The archive above, in a scratch directory of its own.
fn archive_file(test: &str) -> String {
    write(&scratch(test), "archive.kyx", ARCHIVE)
}

/// `dlguard prove FILE ARGS`.
fn prove(args: &[&str], file: &str) -> Run {
    Cmd::new(&["prove", file]).args(args).run()
}

#[test]
fn statuses_reuse_and_exit_code() {
    let f = archive_file("all");
    let es = prove(&["--json"], &f).assert_code(1).entries();
    assert_eq!(es.len(), 3);
    assert_eq!(es[0]["status"], "proved");
    assert_eq!(es[1]["status"], "proved");
    assert_eq!(es[2]["status"], "not_proved");
    assert!(es[0]["goals"].as_u64().unwrap() > 0);
    // The second entry has the first one's loop, so its ODE lemma is reused.
    assert!(es[0].get("lemmas_reused").is_none());
    assert!(es[1]["lemmas_reused"].as_u64().unwrap() >= 1, "{}", es[1]);
    // Proved on their own, nothing is reused.
    let es = prove(
        &[
            "--json",
            "--no-reuse",
            "--entry",
            "Stopping car, safety margin",
        ],
        &f,
    )
    .assert_code(0)
    .entries();
    assert_eq!(es[0]["status"], "proved");
    assert!(es[0].get("lemmas_reused").is_none());
    // Text output names the failing branch and a counterexample.
    let run = prove(&["--entry", "Stopping car, no reaction term"], &f);
    let out = &run.assert_code(1).stdout;
    assert!(out.contains("NOT PROVED"), "{out}");
    assert!(out.contains("counterexample (re-checked"), "{out}");
    let _ = std::fs::remove_file(f);
}

#[test]
fn cross_check_reports_counts() {
    if !["cvc5", "z3"].into_iter().any(on_path) {
        eprintln!("SKIP: neither cvc5 nor z3 on the PATH");
        return;
    }
    let f = archive_file("cross");
    let es = prove(&["--json", "--cross-check", "--entry", "Stopping car"], &f)
        .assert_code(0)
        .entries();
    let c = &es[0]["cross_check"];
    assert_eq!(c["disagree"], 0);
    assert!(c["agree"].as_u64().unwrap() > 0, "{c}");
    assert!(c["unknown"].is_u64());
    let _ = std::fs::remove_file(f);
}

#[test]
fn bad_options_are_input_errors() {
    let f = archive_file("bad");
    for args in [
        &["--timeout", "0"][..],
        &["--cross-check-timeout", "nan"][..],
        &["--entry", "No such entry"][..],
        &["--invariant", "Stopping car"][..],
    ] {
        prove(args, &f).assert_code(2).assert_stderr("error");
    }
    let _ = std::fs::remove_file(f);
}

#[test]
fn profile_reports_cpu_and_queries() {
    let f = archive_file("profile");
    let es = prove(&["--json", "--profile", "--entry", "Stopping car"], &f)
        .assert_code(0)
        .entries();
    let e = &es[0];
    assert!(e["cpu_s"].as_f64().unwrap() > 0.0, "{e}");
    assert!(e["arith_cpu_s"].is_f64(), "{e}");
    let p = &e["profile"];
    // Every query sent to the oracle is recorded, and its slowest ones are listed.
    assert_eq!(p["all"]["queries"], e["goals"], "{p}");
    let slow = p["slowest"].as_array().unwrap();
    assert!(!slow.is_empty() && slow.len() <= 8, "{p}");
    assert!(slow[0]["atoms"].as_u64().unwrap() > 0, "{p}");
    assert!(["valid", "invalid", "unknown"].contains(&slow[0]["verdict"].as_str().unwrap()));
    // Without --profile there is no profile.
    let es = prove(&["--json", "--entry", "Stopping car"], &f).entries();
    assert!(es[0].get("profile").is_none());
    let _ = std::fs::remove_file(f);
}

/// The bundled model proves whole (exit 0: every entry is a theorem); its NN property, in its own
/// file, is not a theorem of the model (exit 1, its counterexample in the JSON).
#[test]
fn the_model_proves_and_its_nn_property_is_not_a_theorem() {
    let run = prove(&["--json"], ABZ25);
    let out = &run.assert_code(0).stdout;
    let es = run.entries();
    assert!(es.len() >= 8);
    assert!(es.iter().all(|e| e["status"] == "proved"), "{out}");
    let es = prove(&["--json"], ABZ25_NN_PROPERTY)
        .assert_code(1)
        .entries();
    assert_eq!(es[0]["status"], "not_proved");
    let failure = &es[0]["failure"];
    assert_eq!(failure["reason"], "counterexample", "{failure}");
    assert_eq!(failure["confirmed"], true, "{failure}");
    assert!(failure["counterexample"]["x1post"].is_string(), "{failure}");
}

/// The NN theorem in an archive run goes through the refinement rule (the lemma and the proven
/// loop come first in the model), and is also proved on its own (directly).
#[test]
fn nn_theorem_by_refinement_in_an_archive_run() {
    let names = [
        "ABZ/Safety - Back",
        "ABZ/Refinement modelNN",
        "ABZ/Safety Back - NN",
    ];
    let mut args = vec!["--json"];
    for n in &names {
        args.extend(["--entry", n]);
    }
    let es = prove(&args, ABZ25).assert_code(0).entries();
    assert_eq!(es[2]["name"], names[2]);
    assert_eq!(es[2]["refinements_used"], 1, "{}", es[2]);
    let es = prove(&["--json", "--entry", names[2]], ABZ25)
        .assert_code(0)
        .entries();
    assert!(es[0].get("refinements_used").is_none(), "{}", es[0]);
    assert!(es[0]["goals"].as_u64().unwrap() > 100, "{}", es[0]);
}

/// The review's false formulas through the front door: the archive checker rejects the ones
/// that mix symbol kinds or write a variable twice in one ODE (exit 2, located), and the prover
/// refutes the others with a counterexample (exit 1). None is reported proved.
#[test]
fn false_theorems_are_rejected_or_refuted() {
    let cases: [(&str, &str, i32, &str); 6] = [
        ("", "x() = x", 2, ":2:16:"),
        ("", "x() = 0 -> [x := *;] x = 0", 2, ":2:22:"),
        (
            "Definitions Real x_0(); End. ProgramVariables Real x; End.",
            "x >= 3 & x_0() <= 2 -> [x := *;] false",
            1,
            "x_0 = 2",
        ),
        (
            "Definitions Real tau_0(); End. ProgramVariables Real x; End.",
            "tau_0() < 0 -> [{x' = 1}] x < -100",
            1,
            "counterexample (re-checked",
        ),
        (
            "Definitions HP a; End. ProgramVariables Real x; End.",
            "[a;]false -> [{x := x + 1;}*@invariant(true)][a;]false",
            1,
            "NOT PROVED",
        ),
        (
            "",
            "x = 0 -> [{x' = 1, x' = -1}] x = 0",
            2,
            "appears twice in one ODE",
        ),
    ];
    let dir = scratch("false_theorems");
    for (i, (decls, problem, code, expect)) in cases.iter().enumerate() {
        let p = write(
            &dir,
            &format!("false-{i}.kyx"),
            &format!("ArchiveEntry \"f{i}\"\n {decls} Problem {problem} End.\nEnd.\n")
                .replace("\n  Problem", "\n Problem"),
        );
        let run = prove(&["--timeout", "5"], &p);
        let (stdout, all) = (&run.stdout, format!("{}{}", run.stdout, run.stderr));
        assert_eq!(run.code, Some(*code), "{problem}: {all}");
        assert!(
            all.contains(expect),
            "{problem}: expected {expect:?} in {all}"
        );
        assert!(!stdout.contains("    proved"), "{problem}: {all}");
        let json = prove(&["--json", "--timeout", "5"], &p).stdout;
        assert!(!json.contains("\"proved\""), "{problem}: {json}");
        let _ = std::fs::remove_file(p);
    }
}

/// Legacy archives are detected (no flag), `--legacy` forces the legacy reader, and a tactic's
/// loop invariant is used where the problem has none.
#[test]
fn legacy_detection_and_tactic_hints() {
    let dir = scratch("legacy");
    let legacy = write(
        &dir,
        "legacy.kyx",
        "Functions.\n  R m.\nEnd.\nProgramVariables.\n  R x.\nEnd.\nProblem.\n  x <= m -> [{x := x;}*@invariant(x <= m)] x <= m\nEnd.\n",
    );
    let es = prove(&["--json"], &legacy).assert_code(0).entries();
    assert_eq!(es[0]["status"], "proved");
    // The legacy reader also takes the current syntax: forcing it changes nothing there.
    let f = archive_file("forced");
    let forced = prove(&["--legacy", "--json"], &f);
    let detected = prove(&["--json"], &f);
    assert_eq!(forced.code, detected.code);
    let statuses = |r: &Run| -> Vec<String> {
        r.entries()
            .iter()
            .map(|e| e["status"].to_string())
            .collect()
    };
    assert_eq!(statuses(&forced), statuses(&detected));
    let hinted = write(
        &dir,
        "hint.kyx",
        "ArchiveEntry \"h\"\nProgramVariables Real x, v; End.\n\
         Problem x <= 5 & v = 0 -> [{{x := x + v;}; ?x + v <= 5;}*] x <= 5 End.\n\
         Tactic \"t\" implyR(1); loop(\"x <= 5\", 1); <(QE, QE, QE) End.\nEnd.\n",
    );
    let es = prove(&["--json"], &hinted).assert_code(0).entries();
    let note = es[0]["note"].as_str().unwrap_or("").to_string();
    assert!(note.contains("1 invariant hint"), "{note}");
}
