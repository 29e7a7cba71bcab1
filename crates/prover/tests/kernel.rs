//! The kernel refuses what it must refuse, and its trusted helpers agree with exact evaluation.
use logic::ast::{CmpOp, Formula, Term};
use proptest::prelude::*;
use prover::kernel::{self, Sequent};
use std::collections::BTreeMap;

fn f(s: &str) -> Formula {
    logic::parse_formula(s).unwrap()
}

#[test]
fn assignment_needs_a_fresh_name_and_the_right_premise() {
    // [x:=x+1]x>0 from x>-1: the equation form with x0 for the old value.
    let goal = Sequent::new(vec![f("x > -1")], f("[x:=x+1;]x > 0"));
    // A premise that "forgets" to rename the context is not accepted: build a fake premise by
    // proving something else (the kernel only hands out Provables for what rules derived).
    let wrong = kernel::close(&Sequent::new(vec![f("x > 0")], f("x > 0"))).unwrap();
    assert!(kernel::box_update(&goal, "x0", &wrong).is_err());
    // x is not fresh.
    assert!(kernel::box_update(&goal, "x", &wrong).is_err());
}

#[test]
fn loop_keeps_only_facts_the_loop_cannot_change() {
    // The step premise may use `A > 0` (unchanged) but not `x = 0` (x is written by the loop).
    let goal = Sequent::new(vec![f("A > 0"), f("x = 0")], f("[{x := x + A;}*]x >= 0"));
    let j = f("x >= 0");
    let init = kernel::close(&Sequent::new(vec![f("x >= 0")], f("x >= 0"))).unwrap();
    let bad_step =
        kernel::close(&Sequent::new(vec![f("x = 0")], f("[x := x + A;]x >= 0"))).unwrap_err();
    let _ = bad_step;
    // A "step" that uses x = 0 from the context: the rule must refuse it.
    let step_with_stale = Sequent::new(vec![f("x = 0"), j.clone()], f("[x := x + A;]x >= 0"));
    let fake = kernel::close(&Sequent::new(
        vec![f("x = 0"), j.clone(), f("[x := x + A;]x >= 0")],
        f("[x := x + A;]x >= 0"),
    ))
    .unwrap();
    let _ = step_with_stale;
    let use_ = kernel::close(&Sequent::new(vec![j.clone()], j.clone())).unwrap();
    assert!(kernel::loop_inv(&goal, &j, &init, &fake, &use_).is_err());
}

#[test]
fn ode_solution_is_refused_for_non_nilpotent_systems() {
    let goal = Sequent::new(vec![f("x > 0")], f("[{x' = -x}]x > 0"));
    assert!(kernel::ode_solve_premise(&goal, "tau", "s").is_err());
}

#[test]
fn ode_solution_of_the_braking_car() {
    let goal = Sequent::new(vec![], f("[{x' = v, v' = a & v >= 0}]x >= 0"));
    let (ante, succ) = kernel::ode_solve_premise(&goal, "tau", "s").unwrap();
    // Endpoint form: tau >= 0, the domain now and at tau.
    assert!(ante.contains(&f("tau >= 0")));
    assert!(ante.contains(&f("v >= 0")));
    let Formula::Cmp(CmpOp::Ge, lhs, _) = &succ else {
        panic!("{succ:?}")
    };
    // x(tau) = x + v tau + a tau^2/2, checked at a point.
    let env: BTreeMap<String, logic::Rational> = [("x", 1), ("v", 2), ("a", -4), ("tau", 3)]
        .into_iter()
        .map(|(k, v)| (k.to_string(), logic::Rational::from_integer(v.into())))
        .collect();
    let val = logic::eval::eval_term_exact(lhs, &env).unwrap();
    assert_eq!(
        val,
        logic::Rational::from_integer((1 + 2 * 3 - 2 * 9).into())
    );
}

#[test]
fn refinement_vc_rejects_a_wrong_refinement() {
    // x := 2 is not a run of x := 1.
    let goal = Sequent::new(
        vec![],
        Formula::Refines(
            Box::new(logic::parse_program("x := 2;").unwrap()),
            Box::new(logic::parse_program("x := 1;").unwrap()),
        ),
    );
    let vc = kernel::discrete_refinement_vc(&goal).unwrap();
    let z3 = smt::Z3Oracle::new();
    let oracles: Vec<(&str, &(dyn smt::ArithOracle + Sync))> = vec![("z3", &z3)];
    let r = kernel::close_arith(
        &Sequent::new(vec![], vc.vc),
        &oracles,
        &smt::QueryOptions::default(),
        None,
    );
    assert!(r.is_err());
}

proptest! {
    /// Clearing denominators with a certified positive divisor gives an equivalent atom wherever
    /// the certificate holds.
    #[test]
    fn clearing_preserves_truth(a in -20i64..20, b in -20i64..20, c in -20i64..20, d in 1i64..20, op in 0usize..6) {
        let ops = [CmpOp::Lt, CmpOp::Le, CmpOp::Gt, CmpOp::Ge, CmpOp::Eq, CmpOp::Ne];
        let atom = Formula::Cmp(ops[op], logic::parse_term("x^2/(2*B) + y").unwrap(), logic::parse_term("z/B - 1").unwrap());
        let signs = vec![
            (logic::poly::Poly::from_term(&logic::parse_term("2*B").unwrap()).unwrap(), prover::clear::Sign::Positive),
            (logic::poly::Poly::from_term(&logic::parse_term("B").unwrap()).unwrap(), prover::clear::Sign::Positive),
        ];
        let cleared = prover::clear::clear_formula(&atom, &signs);
        prop_assert!(!format!("{cleared:?}").contains("Div"), "not cleared: {cleared:?}");
        let env: BTreeMap<String, logic::Rational> = [("x", a), ("y", b), ("z", c), ("B", d)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), logic::Rational::from_integer(v.into())))
            .collect();
        prop_assert_eq!(
            logic::eval::eval_formula_exact(&atom, &env).unwrap(),
            logic::eval::eval_formula_exact(&cleared, &env).unwrap()
        );
    }

    /// The polynomial ODE solution satisfies the ODE: d/dtau x(tau) = v(tau), d/dtau v(tau) = a,
    /// checked by exact difference quotients of the (quadratic) solution.
    #[test]
    fn ode_solution_satisfies_the_ode(x in -10i64..10, v in -10i64..10, a in -10i64..10, t in 0i64..10) {
        let eqs = vec![("x".to_string(), Term::var("v")), ("v".to_string(), Term::var("a"))];
        let sol = prover::ode::solve(&eqs, "tau").unwrap();
        let r = |n: i64| logic::Rational::from_integer(n.into());
        let at = |p: &logic::poly::Poly, tau: logic::Rational| {
            p.eval(|s: &logic::poly::Symbol| match s.name() {
                "x" => Some(r(x)), "v" => Some(r(v)), "a" => Some(r(a)), "tau" => Some(tau.clone()), _ => None,
            }).unwrap()
        };
        // For a quadratic q, (q(t+h) - q(t-h)) / (2h) = q'(t) exactly.
        let h = r(1);
        let dx = (at(&sol["x"], r(t) + &h) - at(&sol["x"], r(t) - &h)) / (r(2) * &h);
        prop_assert_eq!(dx, at(&sol["v"], r(t)));
        prop_assert_eq!(at(&sol["x"], r(0)), r(x));
        let dv = (at(&sol["v"], r(t) + &h) - at(&sol["v"], r(t) - &h)) / (r(2) * &h);
        prop_assert_eq!(dv, r(a));
    }
}
