//! ModelPlex on the textbook stop-sign controller, against KeYmaera X's golden monitor
//! (ModelplexTacticTests, restated in the research notes): equivalence is decided by Z3, not by
//! string comparison, since simplifiers may print equivalent monitors differently.

use logic::ast::{Formula, Program};
use modelplex::cases::CaseVerdict;
use modelplex::{check_correctness, synthesize, MonitorKind};
use smt::{ArithOracle, QueryOptions, Validity, Z3Oracle};

const CTRL: &str = "{ {?S-x>=v^2/(2*b)+(A/b+1)*(A/2*ep^2+ep*v); a:=A; ++ ?v=0; a:=0; ++ a:=-b;} t:=0; {x'=v,v'=a,t'=1 & v>=0 & t<=ep} }";

const GOLDEN: &str = "S-x>=v^2/(2*b)+(A/b+1)*(A/2*ep^2+ep*v) & (v>=0 & 0<=ep) & xpost=x & vpost=v & apost=A & tpost=0
  | v=0 & 0<=ep & xpost=x & vpost=0 & apost=0 & tpost=0
  | (v>=0 & 0<=ep) & xpost=x & vpost=v & apost=-b & tpost=0";

fn vars() -> Vec<String> {
    ["x", "v", "a", "t"].iter().map(|s| s.to_string()).collect()
}

fn program() -> Program {
    logic::parse_program(CTRL).expect("controller parses")
}

#[test]
fn controller_monitor_is_equivalent_to_keymaera_x_golden() {
    let m = synthesize(&program(), &vars(), MonitorKind::Controller).unwrap();
    let golden = logic::parse_formula(GOLDEN).unwrap();
    let eq = Formula::Equiv(Box::new(m.formula.clone()), Box::new(golden));
    let r = Z3Oracle::shared_context()
        .valid(&eq, &QueryOptions::default())
        .unwrap();
    assert_eq!(
        r,
        Validity::Valid,
        "monitor {}",
        logic::printer::print_formula(&m.formula)
    );
    // No existential survives: every monitored variable was pinned by the one-point rule.
    assert!(!format!("{:?}", m.formula).contains("Exists"));
}

#[test]
fn controller_monitor_is_correct() {
    let m = synthesize(&program(), &vars(), MonitorKind::Controller).unwrap();
    let assumptions = logic::parse_formula("b>0 & A>=0 & ep>0").unwrap();
    let r = check_correctness(
        &m,
        &assumptions,
        &Z3Oracle::shared_context(),
        &QueryOptions::default(),
    );
    assert!(matches!(r, CaseVerdict::Valid { .. }), "{r:?}");
}

#[test]
fn a_wrong_monitor_fails_the_correctness_check() {
    // Drop the safety guard of the acceleration branch: the check must refute it.
    let mut m = synthesize(&program(), &vars(), MonitorKind::Controller).unwrap();
    m.formula =
        logic::parse_formula("xpost=x & vpost=v & apost=A & tpost=0 & v>=0 & 0<=ep").unwrap();
    let assumptions = logic::parse_formula("b>0 & A>0 & ep>0").unwrap();
    let r = check_correctness(
        &m,
        &assumptions,
        &Z3Oracle::shared_context(),
        &QueryOptions::default(),
    );
    assert!(matches!(r, CaseVerdict::Invalid(_)), "{r:?}");
}

#[test]
fn model_monitor_follows_the_solution() {
    let m = synthesize(&program(), &vars(), MonitorKind::Model).unwrap();
    let eval = |pt: &str| {
        let env: std::collections::BTreeMap<String, logic::Rational> = pt
            .split(',')
            .map(|kv| {
                let (k, v) = kv.split_once('=').unwrap();
                let t = logic::parse_term(v).unwrap();
                let r = logic::eval::eval_term_exact(
                    &t,
                    &std::collections::BTreeMap::<String, logic::Rational>::new(),
                )
                .unwrap();
                (k.to_string(), r)
            })
            .collect();
        logic::eval::eval_formula_exact(&m.formula, &env)
    };
    // Braking from v=2 with b=1 for 1s: x 0 -> 1.5, v 2 -> 1, t 0 -> 1 (ep = 1).
    let base = "S=100,b=1,A=1,ep=1,x=0,v=2,a=5,t=7";
    assert_eq!(
        eval(&format!("{base},xpost=3/2,vpost=1,apost=-1,tpost=1")),
        Ok(true)
    );
    // Wrong position: not a transition of the model.
    assert_eq!(
        eval(&format!("{base},xpost=2,vpost=1,apost=-1,tpost=1")),
        Ok(false)
    );
    // Longer than ep: violates the domain.
    assert_eq!(
        eval(&format!("{base},xpost=2,vpost=0,apost=-1,tpost=2")),
        Ok(false)
    );
}
