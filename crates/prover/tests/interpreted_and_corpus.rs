//! Interpreted functions (`kyx.math`'s `abs`, `min`, `max`; refused `exp`, `pi`, user
//! interpretations), definition shadowing as the prover sees it, and the KeYmaera X corpus.
//!
//! The false theorems here are the ones the library support could let through: the library's
//! `abs` confused with a user's uninterpreted `abs`, an interpreted constant treated as a free
//! one, a shared definition winning over the entry's.

use prover::{prove_entry, FailReason, ProveOptions, Status};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn opts() -> ProveOptions {
    ProveOptions {
        timeout: Duration::from_secs(10),
        ..ProveOptions::default()
    }
}

/// Proves every entry of the archive text; (name, status, failure reason).
fn prove_all(src: &str) -> Vec<(String, Status, Option<FailReason>)> {
    let a = logic::parse_archive("t.kyx", src).unwrap_or_else(|e| panic!("{}", e.render()));
    a.entries
        .iter()
        .map(|e| {
            let r = prove_entry(e, &opts()).unwrap();
            (r.name, r.status, r.failure.map(|f| *f.reason))
        })
        .collect()
}

fn entry(name: &str, defs: &str, problem: &str) -> String {
    format!(
        "ArchiveEntry \"{name}\"\nDefinitions {defs} End.\nProgramVariables Real x, y; End.\nProblem {problem} End.\nEnd.\n"
    )
}

#[test]
fn library_abs_min_max_are_decided_exactly() {
    let lib = "import kyx.math.{abs,min,max};";
    let src = [
        entry("t1", lib, "abs(x) >= 0 & abs(-x) = abs(x)"),
        entry(
            "t2",
            lib,
            "min(x,y) <= max(x,y) & (min(x,y) = x | min(x,y) = y)",
        ),
        entry(
            "t3",
            lib,
            "abs(x) <= 1 -> [{x := -x;}*@invariant(abs(x) <= 1)] abs(x) <= 1",
        ),
        entry("f1", lib, "abs(x) = x"),
        entry("f2", lib, "max(x,y) = x"),
        entry("f3", lib, "abs(x) > 0"),
    ]
    .concat();
    for (name, status, reason) in prove_all(&src) {
        if name.starts_with('t') {
            assert_eq!(status, Status::Proved, "{name}: {reason:?}");
        } else {
            assert_eq!(status, Status::NotProved, "{name}");
            match reason {
                Some(FailReason::Counterexample { confirmed, .. }) => {
                    assert_eq!(confirmed, Some(true), "{name}: the counterexample is exact")
                }
                other => panic!("{name}: expected a counterexample, got {other:?}"),
            }
        }
    }
}

#[test]
fn no_interpreted_symbol_is_treated_as_uninterpreted_or_vice_versa() {
    let src = [
        // A user's uninterpreted `abs` may be negative: `abs(-1) = 1` is not valid for it.
        entry("uninterpreted abs", "Real abs(Real x);", "abs(-1) = 1"),
        // A user's interpretation is not the library's, even under the library's name.
        entry("own abs", "Real abs<< ._0 = x >>(Real x);", "abs(-1) = -1"),
        // Interpreted constants have a fixed value: never a free constant.
        entry("pi", "import kyx.math.pi;", "pi() > 3"),
        entry("pi free", "import kyx.math.pi;", "pi() = 0 | pi() != 0"),
        entry("c", "Real c<< ._0 = 2 >>;", "c() = 2"),
        entry("exp", "import kyx.math.exp;", "exp(x) > 0"),
    ]
    .concat();
    for (name, status, reason) in prove_all(&src) {
        assert_ne!(status, Status::Proved, "{name} must not be proved");
        if name != "uninterpreted abs" {
            assert!(
                matches!(reason, Some(FailReason::Unsupported(_))),
                "{name}: refused as unsupported, got {reason:?}"
            );
        }
    }
}

#[test]
fn the_entry_definition_wins_in_proofs() {
    let src = "Definitions Real c = 1; End.\n\
        ArchiveEntry \"shared\" Problem c = 1 End. End.\n\
        ArchiveEntry \"own\" Definitions Real c = 3; End. Problem c = 1 End. End.\n\
        ArchiveEntry \"own true\" Definitions Real c = 3; End. Problem c = 3 End. End.";
    let r = prove_all(src);
    assert_eq!(r[0].1, Status::Proved);
    assert_eq!(r[1].1, Status::NotProved, "3 = 1 is false");
    assert_eq!(r[2].1, Status::Proved);
}

#[test]
fn tactic_hints_are_used_and_cannot_prove_a_false_formula() {
    // The loop invariant is only in the tactic text.
    let good = "ArchiveEntry \"hinted\"\nProgramVariables Real x, v; End.\n\
        Problem x <= 5 & v = 0 -> [{{x := x + v;}; ?x + v <= 5;}*] x <= 5 End.\n\
        Tactic \"t\" implyR(1); loop(\"x <= 5\", 1); <(QE, QE, QE) End.\nEnd.";
    assert_eq!(prove_all(good)[0].1, Status::Proved);
    // A wrong hint on a false problem: not proved.
    let bad = "ArchiveEntry \"bad hint\"\nProgramVariables Real x; End.\n\
        Problem x = 0 -> [{x := x + 1;}*] x <= 5 End.\n\
        Tactic \"t\" loop(\"true\", 1) End.\nEnd.";
    assert_ne!(prove_all(bad)[0].1, Status::Proved);
    // ODE cuts from `dC` (the ODE is not solvable polynomially: x' = y, y' = -x).
    let ode = "ArchiveEntry \"ode\"\nProgramVariables Real x, y; End.\n\
        Problem x^2 + y^2 = 1 -> [{x' = y, y' = -x}] x <= 1 End.\n\
        Tactic \"t\" dC(\"x^2+y^2=1\", 1) End.\nEnd.";
    assert_eq!(prove_all(ode)[0].1, Status::Proved);
}

#[test]
fn keymaerax_corpus_prove_target() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/kyx-corpus");
    let Ok(list) = std::fs::read_dir(&dir) else {
        eprintln!("SKIP: {} is absent", dir.display());
        return;
    };
    let mut files: Vec<PathBuf> = list
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "kyx"))
        .collect();
    files.sort();
    let (mut complete, mut proved) = (0, 0);
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let src = std::fs::read_to_string(f).unwrap();
        let Ok(a) = logic::parse_archive(&name, &src) else {
            continue; // refused on purpose: see logic's corpus test
        };
        for e in &a.entries {
            let t = Instant::now();
            let r = prove_entry(e, &opts()).unwrap();
            let secs = t.elapsed().as_secs_f64();
            assert!(secs < 30.0, "{name}: {}: {secs:.1} s", e.name);
            // The deliberately false examples: not proved, with a counterexample.
            if name.contains("robo1-falsespeedsb") || name.contains("robo2-cex") {
                assert_eq!(r.status, Status::NotProved, "{name}");
                let f = r.failure.as_ref().expect("a failure");
                assert!(
                    matches!(*f.reason, FailReason::Counterexample { .. }),
                    "{name}: {:?}",
                    f.reason
                );
            }
            // KeYmaera X proves the entries whose tactic is complete (no `partial`).
            let has_complete_tactic = e.tactics.iter().any(|t| !t.text.contains("partial"));
            if has_complete_tactic && !e.uses_unsupported_interpretation() {
                complete += 1;
                proved += usize::from(r.status == Status::Proved);
                eprintln!("{name}: {}: {:?} ({secs:.2} s)", e.name, r.status);
            }
        }
    }
    eprintln!("proved {proved} of {complete} entries with a complete KeYmaera X tactic");
    assert!(complete >= 15, "{complete}");
    assert!(
        proved * 100 >= complete * 80,
        "{proved}/{complete} is below 80 %"
    );
}

/// The discrete ghost (used for `old(v)`) refuses a name that is not fresh: each refused case
/// would prove a false sequent from a true premise.
#[test]
fn ghost_names_must_be_fresh() {
    use logic::ast::{CmpOp, Formula, Term};
    use prover::kernel::{self, Sequent};
    let y = Term::Var("y".into());
    let one = Term::int(1);
    let y_is_1 = Formula::Cmp(CmpOp::Eq, y.clone(), one.clone());
    // `y = 1 ⊢ y = 1` is an axiom; ghosting `y = 1` into `⊢ y = 1` would prove a falsehood.
    let premise = kernel::close(&Sequent::new(vec![y_is_1.clone()], y_is_1.clone())).unwrap();
    let goal = Sequent::new(vec![], y_is_1.clone());
    assert!(kernel::ghost(&goal, "y", &one, &premise).is_err());
    // The ghost may not occur in its own value (`x = x + 1` is contradictory).
    let x_plus = Term::Add(Box::new(Term::Var("x".into())), Box::new(one.clone()));
    let contra = Formula::Cmp(CmpOp::Eq, Term::Var("x".into()), x_plus.clone());
    let premise = kernel::close(&Sequent::new(vec![contra.clone()], contra)).unwrap();
    let goal = Sequent::new(
        vec![],
        Formula::Cmp(CmpOp::Eq, Term::Var("x".into()), x_plus.clone()),
    );
    assert!(kernel::ghost(&goal, "x", &x_plus, &premise).is_err());
    // A fresh name is accepted.
    let goal = Sequent::new(vec![y_is_1.clone()], y_is_1.clone());
    let g_is_y = Formula::Cmp(CmpOp::Eq, Term::Var("g".into()), y.clone());
    let premise =
        kernel::close(&Sequent::new(vec![y_is_1.clone(), g_is_y], y_is_1.clone())).unwrap();
    assert!(kernel::ghost(&goal, "g", &y, &premise).is_ok());
}

/// `abs(x) = x` fails in the case `x < 0` of the kernel's case split, with a counterexample
/// there; the split refuses sequents with binders and premises of the wrong cases.
#[test]
fn interpreted_case_split_is_used_and_checked() {
    use logic::ast::{CmpOp, Formula, Term};
    use prover::kernel::{self, Sequent};
    let a =
        logic::parse_archive("t.kyx", &entry("f", "import kyx.math.abs;", "abs(x) = x")).unwrap();
    let r = prove_entry(&a.entries[0], &opts()).unwrap();
    let f = r.failure.expect("not proved");
    assert!(
        f.path.iter().any(|s| s.contains("abs case x < 0")),
        "{:?}",
        f.path
    );
    // The kernel rule itself.
    let x = Term::Var("x".into());
    let abs = Term::FuncApp("kyx.math.abs".into(), vec![x.clone()]);
    let zero = Term::int(0);
    let nonneg = Formula::Cmp(CmpOp::Ge, abs.clone(), zero.clone());
    let goal = Sequent::new(vec![], nonneg.clone());
    let neg_x = Term::Neg(Box::new(x.clone()));
    // Premises proved by the oracle would be `x < 0 ⊢ -x >= 0` and `x >= 0 ⊢ x >= 0`; a premise
    // for another case split (here: the wrong replacement) is refused.
    let wrong = kernel::close(&Sequent::new(
        vec![Formula::Cmp(CmpOp::Ge, x.clone(), zero.clone())],
        Formula::Cmp(CmpOp::Ge, x.clone(), zero.clone()),
    ))
    .unwrap();
    assert!(kernel::interpreted_cases(&goal, &abs, &wrong, &wrong).is_err());
    // Under a quantifier the replacement would not be sound in general: refused.
    let q = Formula::Forall(vec!["x".into()], Box::new(nonneg));
    let qgoal = Sequent::new(vec![], q);
    assert!(kernel::interpreted_cases(&qgoal, &abs, &wrong, &wrong).is_err());
    let _ = neg_x;
}

/// Differential invariants whose ODE or invariant divides by a parameter (`x' = 1/c`): the
/// parameter's quotients are constants along the ODE; quotients of variables the ODE changes
/// are not, and false variants stay unproved.
#[test]
fn constant_quotients_in_differential_invariants() {
    let src = "ArchiveEntry \"up\"\nDefinitions Real c; End.\nProgramVariables Real x; End.\n\
        Problem c > 0 & x = 0 -> [{x' = 1/c}] x >= 0 End.\nEnd.\n\
        ArchiveEntry \"down\"\nDefinitions Real c; End.\nProgramVariables Real x; End.\n\
        Problem c > 0 & x = 0 -> [{x' = -1/c}] x >= 0 End.\nEnd.\n\
        ArchiveEntry \"self quotient\"\nProgramVariables Real x; End.\n\
        Problem x = 1 -> [{x' = -x/x}] x >= 1 End.\nEnd.\n\
        ArchiveEntry \"scaled\"\nDefinitions Real c; End.\nProgramVariables Real x, y; End.\n\
        Problem c > 0 & x = y/c -> [{x' = 1/c, y' = 1}@invariant(x = y/c)] x = y/c End.\nEnd.\n";
    let r = prove_all(src);
    assert_eq!(r[0].1, Status::Proved, "up: {:?}", r[0].2);
    assert_ne!(r[1].1, Status::Proved, "down is false");
    assert_ne!(r[2].1, Status::Proved, "x' = -1 makes x < 1");
    assert_eq!(r[3].1, Status::Proved, "scaled: {:?}", r[3].2);
}
