//! The Z3 oracle on goals with known answers, and counterexamples re-checked by evaluation.

use logic::ast::{CmpOp, Formula, Term};
use smt::{ArithOracle, ModelValue, QueryOptions, Validity, Z3Oracle};

fn v(n: &str) -> Term {
    Term::var(n)
}
fn cmp(op: CmpOp, a: Term, b: Term) -> Formula {
    Formula::Cmp(op, a, b)
}
fn mul(a: Term, b: Term) -> Term {
    Term::Mul(Box::new(a), Box::new(b))
}
fn add(a: Term, b: Term) -> Term {
    Term::Add(Box::new(a), Box::new(b))
}
fn imp(a: Formula, b: Formula) -> Formula {
    Formula::Imply(Box::new(a), Box::new(b))
}
fn and(a: Formula, b: Formula) -> Formula {
    Formula::And(Box::new(a), Box::new(b))
}

#[test]
fn squares_are_nonnegative() {
    let f = cmp(CmpOp::Ge, mul(v("x"), v("x")), Term::int(0));
    let r = Z3Oracle::new().valid(&f, &QueryOptions::default()).unwrap();
    assert_eq!(r, Validity::Valid);
}

#[test]
fn braking_invariant_step_is_valid() {
    // J & B>0 & tau>=0 & v-B*tau>=0 -> x + v*tau - B/2 tau^2 + (v-B tau)^2/(2B) <= m, with
    // J == x + v^2/(2B) <= m. Division by 2B is cleared by hand here: multiply by 2B > 0.
    let b = v("B");
    let tau = v("tau");
    let two = Term::int(2);
    let lhs_j = add(
        mul(mul(two.clone(), b.clone()), v("x")),
        mul(v("v"), v("v")),
    );
    let rhs_j = mul(mul(two.clone(), b.clone()), v("m"));
    let j = cmp(CmpOp::Le, lhs_j, rhs_j.clone());
    let vt = Term::Sub(Box::new(v("v")), Box::new(mul(b.clone(), tau.clone())));
    let xt = Term::Sub(
        Box::new(add(v("x"), mul(v("v"), tau.clone()))),
        Box::new(mul(
            Term::Div(Box::new(b.clone()), Box::new(two.clone())),
            mul(tau.clone(), tau.clone()),
        )),
    );
    let post = cmp(
        CmpOp::Le,
        add(
            mul(mul(two.clone(), b.clone()), xt),
            mul(vt.clone(), vt.clone()),
        ),
        rhs_j,
    );
    let hyp = and(
        j,
        and(
            cmp(CmpOp::Gt, b.clone(), Term::int(0)),
            and(
                cmp(CmpOp::Ge, tau.clone(), Term::int(0)),
                cmp(CmpOp::Ge, vt, Term::int(0)),
            ),
        ),
    );
    let r = Z3Oracle::new()
        .valid(&imp(hyp, post), &QueryOptions::default())
        .unwrap();
    assert_eq!(r, Validity::Valid);
}

#[test]
fn invalid_goal_gives_a_counterexample_that_really_violates_it() {
    // x*y >= x is not valid; check the model falsifies it exactly.
    let f = cmp(CmpOp::Ge, mul(v("x"), v("y")), v("x"));
    let r = Z3Oracle::new().valid(&f, &QueryOptions::default()).unwrap();
    let Validity::Invalid(cex) = r else {
        panic!("expected a counterexample, got {r:?}")
    };
    let vals = cex.rational_valuation().expect("rational model");
    let (x, y) = (&vals["x"], &vals["y"]);
    assert!(x * y < x.clone(), "model {x} {y} does not falsify the goal");
}

#[test]
fn quantified_goals_use_the_quantifier_procedure() {
    // \forall x (x^2 >= 0) & \exists y (y > a)
    let f = and(
        Formula::Forall(
            vec!["x".into()],
            Box::new(cmp(
                CmpOp::Ge,
                Term::Pow(Box::new(v("x")), Box::new(Term::int(2))),
                Term::int(0),
            )),
        ),
        Formula::Exists(vec!["y".into()], Box::new(cmp(CmpOp::Gt, v("y"), v("a")))),
    );
    let r = Z3Oracle::new().valid(&f, &QueryOptions::default()).unwrap();
    assert_eq!(r, Validity::Valid);
}

#[test]
fn irrational_models_are_not_claimed_rational() {
    // x*x = 2 is satisfiable only by irrationals.
    let f = cmp(CmpOp::Eq, mul(v("x"), v("x")), Term::int(2));
    let o = Z3Oracle::new();
    let r = o
        .satisfiable(&f, &QueryOptions::default())
        .unwrap()
        .expect("satisfiable")
        .expect("model");
    assert!(
        matches!(r.values["x"], ModelValue::Algebraic { .. }),
        "{r:?}"
    );
    assert!(r.rational_valuation().is_none());
}

/// Every query runs in a fresh Z3 context: the work Z3 does on a goal does not depend on what was
/// asked before (with a shared context, variable ids and with them nlsat's heuristics did), and
/// the resource counter starts from zero each time.
#[test]
fn queries_are_independent_of_earlier_queries() {
    let z3 = Z3Oracle::new();
    let opts = QueryOptions::default();
    // ¬(x ≥ 0 ∧ y ≥ 0 → x·y + x ≥ 0), an unsat query with nonlinear work.
    let goal = Formula::Not(Box::new(imp(
        and(
            cmp(CmpOp::Ge, v("x"), Term::int(0)),
            cmp(CmpOp::Ge, v("y"), Term::int(0)),
        ),
        cmp(CmpOp::Ge, add(mul(v("x"), v("y")), v("x")), Term::int(0)),
    )));
    let (a1, c1) = z3.satisfiable_within(&goal, &opts, None).unwrap();
    for k in 0..5 {
        // Unrelated queries with other variables in between.
        let other = cmp(CmpOp::Gt, mul(v("z"), v("z")), Term::int(k));
        z3.satisfiable(&other, &opts).unwrap();
    }
    let (a2, c2) = z3.satisfiable_within(&goal, &opts, None).unwrap();
    assert!(a1.is_none() && a2.is_none(), "unsat both times");
    assert!(c1.rlimit > 0);
    assert_eq!(c1, c2, "same work both times");
}

/// A resource limit below what a query needs makes it undecided, the same way every time; one
/// above it does not change the answer.
#[test]
fn effort_limits_are_deterministic() {
    use smt::Effort;
    let z3 = Z3Oracle::new();
    let opts = QueryOptions::default();
    let goal = Formula::Not(Box::new(imp(
        and(
            cmp(CmpOp::Ge, v("x"), Term::int(0)),
            cmp(CmpOp::Ge, v("y"), Term::int(0)),
        ),
        cmp(CmpOp::Ge, add(mul(v("x"), v("y")), v("x")), Term::int(0)),
    )));
    let (_, full) = z3.satisfiable_within(&goal, &opts, None).unwrap();
    let enough = Effort(full.rlimit * 2 + 10);
    let (a, _) = z3.satisfiable_within(&goal, &opts, Some(enough)).unwrap();
    assert!(a.is_none(), "decided within twice its own work");
    let starved = Effort(1.max(full.rlimit / 4));
    for _ in 0..3 {
        let (a, _) = z3.satisfiable_within(&goal, &opts, Some(starved)).unwrap();
        assert!(
            matches!(a, Some(Err(_))),
            "undecided with a quarter of its work: {a:?}"
        );
    }
}
