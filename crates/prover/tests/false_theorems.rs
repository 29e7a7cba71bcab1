//! False formulas that earlier versions proved, and their variants: none may be proved, and each
//! gets an exactly re-checked counterexample where one exists.
//!
//! The causes were disagreements about what a name is: the SMT translation named the constant
//! `x()` and the variable `x` alike, the kernel's name sets ignored nullary functions and program
//! constants, and ODEs could write a variable twice. Every formula here is built directly as an
//! AST (without the archive checker, which now rejects some of them), so the kernel's own
//! defences are what is tested.

use logic::ast::{Formula, Program, Term};
use logic::parse_formula;
use prover::entry::prove_problem;
use prover::kernel::{self, Sequent};
use prover::{FailReason, ProveOptions, Status};
use std::time::Duration;

fn opts() -> ProveOptions {
    ProveOptions {
        timeout: Duration::from_secs(5),
        ..ProveOptions::default()
    }
}

fn parse(src: &str) -> Formula {
    parse_formula(src).unwrap_or_else(|e| panic!("{src}: {}", e.render()))
}

/// The formula must not be proved; returns the failure reason.
fn refuted(src: &str) -> FailReason {
    let f = parse(src);
    let r = prove_problem("t", &f, &opts()).unwrap();
    assert_ne!(
        r.status,
        Status::Proved,
        "a false formula was proved: {src}"
    );
    let fail = r.failure.expect("a failure report");
    eprintln!("{src}\n{}", prover::entry::describe_failure(&fail));
    *fail.reason
}

/// The formula must not be proved, and the counterexample must be exactly confirmed and give the
/// listed keys the listed distinct-ness (e.g. `x` and `x()` different values).
fn refuted_with_counterexample(src: &str, different: &[(&str, &str)]) {
    match refuted(src) {
        FailReason::Counterexample { values, confirmed } => {
            assert_eq!(confirmed, Some(true), "{src}: counterexample not confirmed");
            for (a, b) in different {
                let va = values.get(*a).map(|v| v.approx_f64()).unwrap_or(0.0);
                let vb = values.get(*b).map(|v| v.approx_f64()).unwrap_or(0.0);
                assert_ne!(
                    va, vb,
                    "{src}: {a} and {b} must differ in the counterexample"
                );
            }
        }
        other => panic!("{src}: expected a counterexample, got {other:?}"),
    }
}

fn proved(src: &str) {
    let f = parse(src);
    let r = prove_problem("t", &f, &opts()).unwrap();
    if let Some(fail) = &r.failure {
        eprintln!("{}", prover::entry::describe_failure(fail));
    }
    assert_eq!(
        r.status,
        Status::Proved,
        "a valid formula was not proved: {src}"
    );
}

// ---------------------------------------------------------------- the review's six formulas

#[test]
fn f1_constant_is_not_the_variable() {
    refuted_with_counterexample("x() = x", &[("x", "x()")]);
    refuted_with_counterexample("\\forall x (x() = x)", &[]);
    refuted_with_counterexample("x() = 0 -> x = 0", &[("x", "x()")]);
}

#[test]
fn f2_havoc_changes_the_variable_not_the_constant() {
    refuted_with_counterexample("x() = 0 -> [x := *;] x = 0", &[]);
    refuted_with_counterexample("x() = 0 -> [x := x + 1;] x = 0", &[]);
    // The constant is rigid: this one is valid.
    proved("x() = 0 -> [x := *;] x() = 0");
    proved("x = 0 -> [y := *;] x = 0");
}

#[test]
fn f3_fresh_names_avoid_declared_constants() {
    refuted_with_counterexample("x >= 3 & x_0() <= 2 -> [x := *;] false", &[]);
    // `[:=]` by an equation (the postcondition is modal): the old value's name must avoid x_0().
    refuted_with_counterexample("x >= 3 & x_0() <= 2 -> [x := x + 1;][y := *;] false", &[]);
    // ∀R renaming: `y_0` is taken by a constant.
    refuted_with_counterexample("y_0() > 0 & y > 0 -> \\forall y (y > 0)", &[]);
}

#[test]
fn f4_ode_time_avoids_declared_constants() {
    refuted_with_counterexample("tau_0() < 0 -> [{x' = 1}] x < -100", &[]);
    refuted_with_counterexample("tau_0() < 0 & tau_1() < 0 -> [{x' = 1}] x < -100", &[]);
    // Non-affine domain: the intermediate time `s` must avoid `s_0()` too.
    // (The goal keeps `∀s (0 <= s <= τ -> ..)`, so the counterexample is not re-checked.)
    refuted("s_0() < 0 & tau_0() < 0 -> [{x' = 1 & x*x <= 100}] x < -100");
}

#[test]
fn f5_program_constants_read_and_write_everything() {
    // Counterexample: `a` is `?x > 0` (no arithmetic counterexample: the prover cannot say).
    refuted("[a;]false -> [x := *;][a;]false");
    refuted("[a;]false -> [x := x + 1;][a;]false");
    refuted("[a;]false -> [{x := x + 1;}*@invariant(true)][a;]false");
    refuted("[a;]x > 0 -> [{x := x - 1;}*@invariant(true)][a;]x > 0");
    refuted("[a;]false -> [{x' = 1}][a;]false");
    refuted("[a;]false -> [{x' = 1}@invariant(x > 0)][a;]false");
    // A program constant inside the loop body writes everything, including what the context
    // talks about.
    refuted("y = 1 -> [{a; x := x + 1;}*@invariant(y = 1)] y = 1");
    // Predicationals (`P` without parentheses) are state-dependent too; `p()` is rigid.
    refuted("P -> [x := *;] P");
    refuted("P -> [{x := x + 1;}*@invariant(true)] P");
    proved("p() -> [x := *;] p()");
    proved("p() -> [{x := x + 1;}*@invariant(true)] p()");
    refuted("p(x) -> [x := *;] p(x)");
}

#[test]
fn f6_an_ode_writes_each_variable_once() {
    // Built as an AST: the parser rejects `{x'=1, x'=-1}` (see logic's tests).
    let ode = logic::ast::OdeSystem {
        equations: vec![
            ("x".into(), Term::int(1)),
            ("x".into(), Term::Neg(Box::new(Term::int(1)))),
        ],
        domain: None,
        annotations: vec![logic::ast::Annotation::Invariant(vec![parse("x = 0")])],
    };
    let f = Formula::Imply(
        Box::new(parse("x = 0")),
        Box::new(Formula::Box(
            Box::new(Program::Ode(ode.clone())),
            Box::new(parse("x = 0")),
        )),
    );
    let r = prove_problem("t", &f, &opts()).unwrap();
    assert_ne!(r.status, Status::Proved);
    // Every ODE rule refuses the system.
    let goal = Sequent::new(
        vec![parse("x = 0")],
        Formula::Box(
            Box::new(Program::Ode(ode.clone())),
            Box::new(parse("x = 0")),
        ),
    );
    assert!(kernel::ode_dinv_condition(&ode, &parse("x = 0")).is_err());
    assert!(kernel::ode_solve_premise(&goal, "t_0", "s_0").is_err());
    assert!(prover::ode::solve(&ode.equations, "t_0").is_err());
}

// ---------------------------------------------------------------- variants

#[test]
fn unary_functions_next_to_variables_of_the_same_name() {
    refuted("f(x) > 0 -> [x := x + 1;] f(x) > 0");
    refuted("f(x) = f -> [x := *;] f(x) = f");
    refuted_with_counterexample("f = 1 -> [f := 2;] f = 1", &[]);
    // `f(x)` is rigid in `f`: writing the variable f does not change it.
    proved("f(x) > 0 -> [f := 2;] f(x) > 0");
}

#[test]
fn refinements_with_uninterpreted_programs_and_predicationals() {
    // Hoisting `y := *` out of a loop whose body may read y (through a predicational or a
    // program constant) changes the runs.
    for src in [
        "{y := *; ?P;}* <= y := *; {?P;}*",
        "{y := *; a;}* <= y := *; {a;}*",
    ] {
        let f = parse(src);
        assert!(
            kernel::refine_hoist(&Sequent::new(vec![], f.clone())).is_err(),
            "{src}"
        );
        let r = prove_problem("t", &f, &opts()).unwrap();
        assert_ne!(r.status, Status::Proved, "{src}");
    }
    // The hoist itself is fine when the body does not mention y.
    let ok = parse("{y := *; x := x + 1;}* <= y := *; {x := x + 1;}*");
    assert!(kernel::refine_hoist(&Sequent::new(vec![], ok)).is_ok());
    refuted("[a;]x = 1 -> ({x := *; y := x;} <= {x := *; y := 1;})");
    refuted("xc_0() = 1 -> ({x := *;} <= {x := 1;})");
}

#[test]
fn kernel_context_rules_see_uninterpreted_symbols() {
    let body = logic::parse_program("x := x + 1;").unwrap();
    let facts = vec![
        parse("[a;]false"),
        parse("P"),
        parse("p()"),
        parse("y > 0"),
        parse("x() > 0"),
        parse("x > 0"),
    ];
    let kept = kernel::constant_context(&facts, &body);
    assert_eq!(kept, vec![parse("p()"), parse("y > 0"), parse("x() > 0")]);
    // A program constant writes every variable: only facts without free variables stay.
    let a = logic::parse_program("a;").unwrap();
    assert_eq!(
        kernel::constant_context(&facts, &a),
        vec![parse("p()"), parse("x() > 0")]
    );
    // Renaming after a havoc: facts about x are renamed, modal facts about anything are
    // dropped, rigid facts stay.
    assert_eq!(
        kernel::rename_context(&facts, "x", "x_9"),
        vec![
            parse("p()"),
            parse("y > 0"),
            parse("x() > 0"),
            parse("x_9 > 0")
        ]
    );
}

#[test]
fn fresh_names_of_the_sequent_include_every_kind() {
    let s = Sequent::new(
        vec![parse("x_0() > 0"), parse("[b_0;]true"), parse("q_0(y)")],
        parse("P_0 & x' = 0"),
    );
    let names = s.names();
    for n in ["x_0", "b_0", "q_0", "y", "P_0", "x"] {
        assert!(names.contains(n), "{n} missing from {names:?}");
    }
}

/// Invented names avoid the entry's declarations too, even unused ones, so a counterexample never
/// shows a tool's `x_0` next to the user's `x_0`.
#[test]
fn fresh_names_avoid_the_entrys_declarations() {
    let src = "ArchiveEntry \"d\"\n Definitions Real x_0(); Real tau_0; End.\n \
               ProgramVariables Real x; End.\n Problem x >= 3 -> [x := *;][{x' = 1}] x < 3 End.\nEnd.";
    let a = logic::parse_archive("d.kyx", src).unwrap();
    let r = prover::prove_entry(&a.entries[0], &opts()).unwrap();
    assert_eq!(r.status, Status::NotProved);
    let fail = r.failure.unwrap();
    let names = fail.goal.names();
    assert!(
        !names.contains("x_0") && !names.contains("tau_0"),
        "{names:?}"
    );
    assert!(
        names.contains("x_1") && names.contains("tau_1"),
        "{names:?}"
    );
}
