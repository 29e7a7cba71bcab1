//! ModelPlex keeps symbols of different kinds apart: the constant `x()` is not the variable `x`,
//! fresh names avoid every symbol of every kind, and a post-state name may not already be taken.

use logic::ast::Formula;
use modelplex::cases::CaseVerdict;
use modelplex::{check_correctness, synthesize, MonitorError, MonitorKind};
use smt::{ArithOracle, QueryOptions, Validity, Z3Oracle};
use std::collections::BTreeSet;

fn binders(f: &Formula, out: &mut BTreeSet<String>) {
    match f {
        Formula::Exists(vs, b) | Formula::Forall(vs, b) => {
            out.extend(vs.iter().cloned());
            binders(b, out);
        }
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            binders(a, out);
            binders(b, out);
        }
        Formula::Not(a) => binders(a, out),
        _ => {}
    }
}

fn proved_correct(m: &modelplex::Monitor) -> bool {
    let v = check_correctness(
        m,
        &Formula::True,
        &Z3Oracle::shared_context(),
        &QueryOptions::default(),
    );
    matches!(v, CaseVerdict::Valid { .. })
}

#[test]
fn constants_stay_constants_in_monitors() {
    // The controller may set x to anything at least the constant x_0(); it also adds the
    // constant x() to y.
    let prog = logic::parse_program("x := *; ?x >= x_0(); y := y + x();").unwrap();
    let m = synthesize(&prog, &["x".into(), "y".into()], MonitorKind::Controller).unwrap();
    // The havoc's fresh name avoids the constant's name `x_0`.
    let mut bound = BTreeSet::new();
    binders(&m.raw, &mut bound);
    assert!(!bound.contains("x_0"), "{bound:?}");
    let expected = logic::parse_formula("xpost >= x_0() & ypost = y + x()").unwrap();
    let eq = Formula::Equiv(Box::new(m.formula.clone()), Box::new(expected));
    let r = Z3Oracle::shared_context()
        .valid(&eq, &QueryOptions::default())
        .unwrap();
    assert_eq!(
        r,
        Validity::Valid,
        "{}",
        logic::printer::print_formula(&m.formula)
    );
    // The monitor is proved correct; and a monitor that confuses x() with x is not.
    assert!(proved_correct(&m));
    let mut wrong = m.clone();
    wrong.formula = logic::parse_formula("xpost >= x_0() & ypost = y + x").unwrap();
    assert!(!proved_correct(&wrong));
}

#[test]
fn post_names_must_be_free() {
    let prog = logic::parse_program("x := 1; xpost := 2;").unwrap();
    let e = synthesize(&prog, &["x".into()], MonitorKind::Controller).unwrap_err();
    assert_eq!(e, MonitorError::PostNameTaken("x".into(), "xpost".into()));
    // As a constant too.
    let prog = logic::parse_program("x := xpost();").unwrap();
    let e = synthesize(&prog, &["x".into()], MonitorKind::Controller).unwrap_err();
    assert_eq!(e, MonitorError::PostNameTaken("x".into(), "xpost".into()));
    // A monitored name must be a variable of the program, not a constant of it.
    let prog = logic::parse_program("y := z();").unwrap();
    let e = synthesize(&prog, &["z".into()], MonitorKind::Controller).unwrap_err();
    assert_eq!(e, MonitorError::UnknownVariable("z".into()));
}

#[test]
fn model_monitor_time_names_avoid_constants() {
    // `t_0()` and `s_0()` are constants of the plant; the solved ODE's time must not be them.
    let prog = logic::parse_program("{x' = t_0() & x <= s_0()}").unwrap();
    let m = synthesize(&prog, &["x".into()], MonitorKind::Model).unwrap();
    let mut bound = BTreeSet::new();
    binders(&m.raw, &mut bound);
    assert!(
        !bound.contains("t_0") && !bound.contains("s_0"),
        "{bound:?}"
    );
    assert!(proved_correct(&m));
}
