//! Runs the built `dlguard prove` on a small archive written here.

use std::path::PathBuf;
use std::process::Command;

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

fn archive_file(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("dlguard-prove-{tag}-{}.kyx", std::process::id()));
    std::fs::write(&p, ARCHIVE).unwrap();
    p
}

fn prove(args: &[&str], file: &PathBuf) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .arg("prove")
        .arg(file)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn entries(stdout: &str) -> Vec<serde_json::Value> {
    let v: serde_json::Value = serde_json::from_str(stdout).expect("JSON output");
    v["entries"].as_array().unwrap().clone()
}

#[test]
fn statuses_reuse_and_exit_code() {
    let f = archive_file("all");
    let (code, out, err) = prove(&["--json"], &f);
    assert_eq!(code, Some(1), "one entry is not a theorem: {err}");
    let es = entries(&out);
    assert_eq!(es.len(), 3);
    assert_eq!(es[0]["status"], "proved");
    assert_eq!(es[1]["status"], "proved");
    assert_eq!(es[2]["status"], "not_proved");
    assert!(es[0]["goals"].as_u64().unwrap() > 0);
    // The second entry has the first one's loop, so its ODE lemma is reused.
    assert!(es[0].get("lemmas_reused").is_none());
    assert!(es[1]["lemmas_reused"].as_u64().unwrap() >= 1, "{}", es[1]);
    // Proved on their own, nothing is reused.
    let (code, out, _) = prove(
        &[
            "--json",
            "--no-reuse",
            "--entry",
            "Stopping car, safety margin",
        ],
        &f,
    );
    assert_eq!(code, Some(0));
    let es = entries(&out);
    assert_eq!(es[0]["status"], "proved");
    assert!(es[0].get("lemmas_reused").is_none());
    // Text output names the failing branch and a counterexample.
    let (code, out, _) = prove(&["--entry", "Stopping car, no reaction term"], &f);
    assert_eq!(code, Some(1));
    assert!(out.contains("NOT PROVED"), "{out}");
    assert!(out.contains("counterexample (re-checked"), "{out}");
    let _ = std::fs::remove_file(f);
}

#[test]
fn cross_check_reports_counts() {
    let have = ["cvc5", "z3"].iter().any(|b| {
        Command::new(b)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    });
    if !have {
        eprintln!("SKIP: neither cvc5 nor z3 on the PATH");
        return;
    }
    let f = archive_file("cross");
    let (code, out, err) = prove(&["--json", "--cross-check", "--entry", "Stopping car"], &f);
    assert_eq!(code, Some(0), "{err}");
    let es = entries(&out);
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
        let (code, _, err) = prove(args, &f);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains("error"), "{args:?}: {err}");
    }
    let _ = std::fs::remove_file(f);
}

#[test]
fn profile_reports_cpu_and_queries() {
    let f = archive_file("profile");
    let (code, out, err) = prove(&["--json", "--profile", "--entry", "Stopping car"], &f);
    assert_eq!(code, Some(0), "{err}");
    let es = entries(&out);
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
    let (_, out, _) = prove(&["--json", "--entry", "Stopping car"], &f);
    assert!(entries(&out)[0].get("profile").is_none());
    let _ = std::fs::remove_file(f);
}

/// The bundled model proves whole (exit 0: every entry is a theorem); its NN property, in its own
/// file, is not a theorem of the model (exit 1, its counterexample in the JSON).
#[test]
fn the_model_proves_and_its_nn_property_is_not_a_theorem() {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/highway"));
    let (code, out, err) = prove(&["--json"], &dir.join("abz25.kyx"));
    assert_eq!(code, Some(0), "{err}");
    let es = entries(&out);
    assert!(es.len() >= 8);
    assert!(es.iter().all(|e| e["status"] == "proved"), "{out}");
    let (code, out, err) = prove(&["--json"], &dir.join("abz25-nn-property.kyx"));
    assert_eq!(code, Some(1), "{err}");
    let es = entries(&out);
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
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/highway/abz25.kyx"
    );
    let model = PathBuf::from(model);
    let names = [
        "ABZ/Safety - Back",
        "ABZ/Refinement modelNN",
        "ABZ/Safety Back - NN",
    ];
    let mut args = vec!["--json"];
    for n in &names {
        args.extend(["--entry", n]);
    }
    let (code, out, err) = prove(&args, &model);
    assert_eq!(code, Some(0), "{err}");
    let es = entries(&out);
    assert_eq!(es[2]["name"], names[2]);
    assert_eq!(es[2]["refinements_used"], 1, "{}", es[2]);
    let (code, out, err) = prove(&["--json", "--entry", names[2]], &model);
    assert_eq!(code, Some(0), "{err}");
    let es = entries(&out);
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
    for (i, (decls, problem, code, expect)) in cases.iter().enumerate() {
        let p = std::env::temp_dir().join(format!("dlguard-false-{i}-{}.kyx", std::process::id()));
        std::fs::write(
            &p,
            format!("ArchiveEntry \"f{i}\"\n {decls} Problem {problem} End.\nEnd.\n")
                .replace("\n  Problem", "\n Problem"),
        )
        .unwrap();
        let (status, stdout, stderr) = prove(&["--timeout", "5"], &p);
        let all = format!("{stdout}{stderr}");
        assert_eq!(status, Some(*code), "{problem}: {all}");
        assert!(
            all.contains(expect),
            "{problem}: expected {expect:?} in {all}"
        );
        assert!(!stdout.contains("    proved"), "{problem}: {all}");
        let (_, json, _) = prove(&["--json", "--timeout", "5"], &p);
        assert!(!json.contains("\"proved\""), "{problem}: {json}");
        let _ = std::fs::remove_file(p);
    }
}

/// Legacy archives are detected (no flag), `--legacy` forces the legacy reader, and a tactic's
/// loop invariant is used where the problem has none.
#[test]
fn legacy_detection_and_tactic_hints() {
    let legacy =
        std::env::temp_dir().join(format!("dlguard-prove-legacy-{}.kyx", std::process::id()));
    std::fs::write(
        &legacy,
        "Functions.\n  R m.\nEnd.\nProgramVariables.\n  R x.\nEnd.\nProblem.\n  x <= m -> [{x := x;}*@invariant(x <= m)] x <= m\nEnd.\n",
    )
    .unwrap();
    let (code, out, err) = prove(&["--json"], &legacy);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(entries(&out)[0]["status"], "proved");
    // The legacy reader also takes the current syntax: forcing it changes nothing there.
    let f = archive_file("forced");
    let (code, out, _) = prove(&["--legacy", "--json"], &f);
    let (code2, out2, _) = prove(&["--json"], &f);
    assert_eq!(code, code2);
    let statuses =
        |o: &str| -> Vec<String> { entries(o).iter().map(|e| e["status"].to_string()).collect() };
    assert_eq!(statuses(&out), statuses(&out2));
    let hinted =
        std::env::temp_dir().join(format!("dlguard-prove-hint-{}.kyx", std::process::id()));
    std::fs::write(
        &hinted,
        "ArchiveEntry \"h\"\nProgramVariables Real x, v; End.\n\
         Problem x <= 5 & v = 0 -> [{{x := x + v;}; ?x + v <= 5;}*] x <= 5 End.\n\
         Tactic \"t\" implyR(1); loop(\"x <= 5\", 1); <(QE, QE, QE) End.\nEnd.\n",
    )
    .unwrap();
    let (code, out, err) = prove(&["--json"], &hinted);
    assert_eq!(code, Some(0), "{err}");
    let note = entries(&out)[0]["note"].as_str().unwrap_or("").to_string();
    assert!(note.contains("1 invariant hint"), "{note}");
}
