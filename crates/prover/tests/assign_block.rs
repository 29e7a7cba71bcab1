//! Long runs of assignments are proved in one kernel step ([`kernel::box_assign_block`]). These
//! tests check the rule against an independent method (running the straight-line program exactly
//! in rationals): a true final-value claim is proved, a claim off by one is refused with a
//! confirmed counterexample, and the rule itself refuses names that are not fresh, parts that are
//! not assignments and premises it did not build.

use logic::ast::{CmpOp, Formula, Program, Term};
use logic::{parse_formula, Rational};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use prover::entry::prove_problem;
use prover::kernel::{self, Sequent};
use prover::{FailReason, ProveOptions, Status};
use std::time::Duration;

fn opts() -> ProveOptions {
    ProveOptions {
        timeout: Duration::from_secs(10),
        ..ProveOptions::default()
    }
}

const VARS: [&str; 3] = ["x", "y", "z"];

/// One assignment `v := c0 + c1*a + c2*b` (or `v := *` when `havoc`).
#[derive(Clone, Debug)]
struct Step {
    target: usize,
    havoc: bool,
    c: [i64; 3],
    a: usize,
    b: usize,
}

fn step() -> impl Strategy<Value = Step> {
    (
        0..3usize,
        prop::bool::weighted(0.1),
        [-3i64..=3, -2i64..=2, -2i64..=2],
        0..3usize,
        0..3usize,
    )
        .prop_map(|(target, havoc, c, a, b)| Step {
            target,
            havoc,
            c,
            a,
            b,
        })
}

fn num(n: i64) -> Term {
    Term::Number(Rational::from_integer(n.into()))
}

fn var(i: usize) -> Term {
    Term::Var(VARS[i].to_string())
}

fn program(steps: &[Step]) -> Program {
    let parts: Vec<Program> = steps
        .iter()
        .map(|s| {
            let x = VARS[s.target].to_string();
            if s.havoc {
                return Program::AssignAny(x);
            }
            let e = Term::Add(
                Box::new(Term::Add(
                    Box::new(num(s.c[0])),
                    Box::new(Term::Mul(Box::new(num(s.c[1])), Box::new(var(s.a)))),
                )),
                Box::new(Term::Mul(Box::new(num(s.c[2])), Box::new(var(s.b)))),
            );
            Program::Assign(x, e)
        })
        .collect();
    parts
        .into_iter()
        .rev()
        .reduce(|acc, p| Program::Seq(Box::new(p), Box::new(acc)))
        .expect("non-empty")
}

/// The final state of the program from `init`, exactly; `None` for a variable whose value a
/// havoc made arbitrary (or that depends on such a value).
fn run(steps: &[Step], init: [i64; 3]) -> [Option<i64>; 3] {
    let mut s = init.map(Some);
    for st in steps {
        s[st.target] = if st.havoc {
            None
        } else {
            match (s[st.a], s[st.b]) {
                (Some(a), Some(b)) => Some(st.c[0] + st.c[1] * a + st.c[2] * b),
                _ if st.c[1] == 0 && st.c[2] == 0 => Some(st.c[0]),
                _ => None,
            }
        };
    }
    s
}

fn claim(steps: &[Step], init: [i64; 3], target: usize, value: i64) -> Formula {
    let pre = (0..3)
        .map(|i| Formula::Cmp(CmpOp::Eq, var(i), num(init[i])))
        .reduce(|a, b| Formula::And(Box::new(a), Box::new(b)))
        .unwrap();
    let post = Formula::Cmp(CmpOp::Eq, var(target), num(value));
    Formula::Imply(
        Box::new(pre),
        Box::new(Formula::Box(Box::new(program(steps)), Box::new(post))),
    )
}

/// Random straight-line programs of 8 to 14 assignments (long enough to form a block): the
/// exact final value is proved, the value plus one is refused with a confirmed counterexample.
/// Mutation-checked: with one equation's left side naming the variable's old value instead of
/// its new one, a false claim is proved and this test fails.
#[test]
fn blocks_agree_with_exact_execution() {
    let mut runner = TestRunner::new(Config {
        cases: 24,
        ..Config::default()
    });
    let strategy = (
        prop::collection::vec(step(), 8..15),
        [-3i64..=3, -3i64..=3, -3i64..=3],
    );
    runner
        .run(&strategy, |(steps, init)| {
            let last = run(&steps, init);
            for (target, value) in last.iter().enumerate() {
                let Some(v) = value else { continue };
                let truth = claim(&steps, init, target, *v);
                let r = prove_problem("t", &truth, &opts()).unwrap();
                prop_assert_eq!(r.status, Status::Proved, "{}", truth);
                let wrong = claim(&steps, init, target, v + 1);
                let r = prove_problem("t", &wrong, &opts()).unwrap();
                prop_assert_ne!(
                    r.status,
                    Status::Proved,
                    "a false claim was proved: {}",
                    wrong
                );
                match *r.failure.expect("a failure").reason {
                    FailReason::Counterexample { confirmed, .. } => {
                        prop_assert_eq!(confirmed, Some(true), "{}", wrong)
                    }
                    other => prop_assert!(false, "{wrong}: {other:?}"),
                }
            }
            Ok(())
        })
        .unwrap();
}

/// A havoc in the block forgets the old value: a claim that the value survives is refused.
#[test]
fn a_havoc_in_a_block_forgets() {
    let src = "x = 0 -> [x := *; y := 1; y := y + 1; y := y + 1; y := y + 1; y := y + 1; \
               y := y + 1; y := y + 1; y := y + 1;] x = 0";
    let r = prove_problem("t", &parse_formula(src).unwrap(), &opts()).unwrap();
    assert_ne!(r.status, Status::Proved, "{src}");
    let src = "x = 0 -> [y := 1; y := y + 1; y := y + 1; y := y + 1; y := y + 1; \
               y := y + 1; y := y + 1; y := y + 1;] (x = 0 & y = 8)";
    let r = prove_problem("t", &parse_formula(src).unwrap(), &opts()).unwrap();
    assert_eq!(r.status, Status::Proved, "{src}");
}

/// A declared constant named like the names the tactic invents (`x_0()`) is not captured: the
/// claim that it changes with `x` is refused.
#[test]
fn invented_names_do_not_capture_constants() {
    let incs = "x := x + 1; ".repeat(10);
    let src = format!("x = x_0() -> [{incs}] x = x_0()");
    let r = prove_problem("t", &parse_formula(&src).unwrap(), &opts()).unwrap();
    assert_ne!(r.status, Status::Proved, "{src}");
    let src = format!("x = x_0() -> [{incs}] x = x_0() + 10");
    let r = prove_problem("t", &parse_formula(&src).unwrap(), &opts()).unwrap();
    assert_eq!(r.status, Status::Proved, "{src}");
}

fn block_goal() -> Sequent {
    Sequent::new(
        vec![parse_formula("x = 1").unwrap()],
        parse_formula("[x := x + 1; y := x; ?y > 0;] y = 2").unwrap(),
    )
}

/// The rule's own checks: fresh and distinct names, assignments only, its own premise only.
#[test]
fn the_rule_refuses_what_it_did_not_build() {
    let goal = block_goal();
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    // Names that occur in the goal, or twice.
    for bad in [&["y", "y0"][..], &["x0", "x0"], &["x0"; 3]] {
        assert!(
            kernel::assign_block_premise(&goal, &names(bad)).is_err(),
            "{bad:?}"
        );
    }
    // The test is not an assignment.
    assert!(kernel::assign_block_premise(&goal, &names(&["a", "b", "c"])).is_err());
    let premise = kernel::assign_block_premise(&goal, &names(&["a", "b"])).unwrap();
    // x's old value is `a`; y's old value `b` is unconstrained.
    let expected = Sequent::new(
        vec![
            parse_formula("a = 1").unwrap(),
            parse_formula("x = a + 1").unwrap(),
            parse_formula("y = x").unwrap(),
        ],
        parse_formula("[?y > 0;] y = 2").unwrap(),
    );
    assert_eq!(premise, expected);
    // A differential right-hand side is refused (the renaming lemma is for arithmetic terms).
    let diff = Sequent::new(
        vec![],
        Formula::Box(
            Box::new(Program::Assign(
                "y".into(),
                Term::Differential(Box::new(Term::Var("x".into()))),
            )),
            Box::new(Formula::True),
        ),
    );
    assert!(kernel::assign_block_premise(&diff, &names(&["b"])).is_err());
    // The rule accepts a proof of its premise up to weakening, and nothing with an extra fact:
    // `⊢ [x := x + 1; y := x;] z > 0` from `z > 0`, not from `z > 0, a = 2`.
    let kept = Sequent::new(
        vec![parse_formula("z > 0").unwrap()],
        parse_formula("[x := x + 1; y := x;] z > 0").unwrap(),
    );
    let z = parse_formula("z > 0").unwrap();
    let good = kernel::close(&Sequent::new(vec![z.clone()], z.clone())).unwrap();
    assert!(kernel::box_assign_block(&kept, &names(&["a", "b"]), &good).is_ok());
    let extra = kernel::close(&Sequent::new(
        vec![z.clone(), parse_formula("a = 2").unwrap()],
        z.clone(),
    ))
    .unwrap();
    assert!(kernel::box_assign_block(&kept, &names(&["a", "b"]), &extra).is_err());
    // Only the first k parts form the block: with one name, the premise still has `[y := x;]`.
    let one = kernel::assign_block_premise(&kept, &names(&["a"])).unwrap();
    assert_eq!(one.succ, parse_formula("[y := x;] z > 0").unwrap());
}
