//! The kernel's refinement rule `[]<=` (`Γ ⊢ [a]P` from `Γ1 ⊢ a <= b` and `Γ2 ⊢ [b]P`) and
//! weakening up to annotations: accepted exactly when the premises fit the conclusion.
use logic::ast::Formula;
use prover::kernel::{self, Provable, Sequent};

fn f(s: &str) -> Formula {
    logic::parse_formula(s).unwrap()
}

/// `{y := *; x := x + 1;}* <= y := *; {x := x + 1;}*` by the hoisting rule.
fn hoisted() -> Provable {
    kernel::refine_hoist(&Sequent::new(
        vec![],
        f("{y := *; x := x + 1;}* <= {y := *; {x := x + 1;}*}"),
    ))
    .unwrap()
}

/// An assumed safety fact `[b]P ⊢ [b]P` (closed by the axiom rule).
fn assumed(s: &str) -> Provable {
    kernel::close(&Sequent::new(vec![f(s)], f(s))).unwrap()
}

const SAFE_B: &str = "[y := *; {x := x + 1;}*]x > 0";

#[test]
fn refinement_transfers_safety() {
    let pr = hoisted();
    let pb = assumed(SAFE_B);
    // The left program with an annotation the lemma does not have, and more context.
    let goal = Sequent::new(
        vec![f(SAFE_B), f("x > 0")],
        f("[{y := *; x := x + 1;}*@invariant(x > 0)]x > 0"),
    );
    assert!(kernel::box_refine(&goal, &pr, &pb).is_ok());
}

#[test]
fn refinement_rule_refuses_mismatched_premises() {
    let pr = hoisted();
    let pb = assumed(SAFE_B);
    // Another program on the left (the loop body differs).
    let other = Sequent::new(vec![f(SAFE_B)], f("[{y := *; x := x - 1;}*]x > 0"));
    assert!(kernel::box_refine(&other, &pr, &pb).is_err());
    // Another postcondition.
    let post = Sequent::new(vec![f(SAFE_B)], f("[{y := *; x := x + 1;}*]x > 1"));
    assert!(kernel::box_refine(&post, &pr, &pb).is_err());
    // The safety premise is about another program than the refinement's right side.
    let pb_other = assumed("[{x := x + 1;}*]x > 0");
    let goal = Sequent::new(
        vec![f(SAFE_B), f("[{x := x + 1;}*]x > 0")],
        f("[{y := *; x := x + 1;}*]x > 0"),
    );
    assert!(kernel::box_refine(&goal, &pr, &pb_other).is_err());
    // The safety premise rests on an assumption the goal does not have.
    let bare = Sequent::new(vec![], f("[{y := *; x := x + 1;}*]x > 0"));
    assert!(kernel::box_refine(&bare, &pr, &pb).is_err());
    // The premises in the wrong roles.
    let goal = Sequent::new(vec![f(SAFE_B)], f("[{y := *; x := x + 1;}*]x > 0"));
    assert!(kernel::box_refine(&goal, &pb, &pr).is_err());
    assert!(kernel::box_refine(&goal, &pr, &pb).is_ok());
}

#[test]
fn weakening_ignores_annotations_only() {
    let p = assumed("[{x := x + 1;}*]x > 0");
    let ctx = vec![f("[{x := x + 1;}*]x > 0"), f("z = 1")];
    let annotated = Sequent::new(ctx.clone(), f("[{x := x + 1;}*@invariant(x > 0)]x > 0"));
    assert!(kernel::weaken(&annotated, &p).is_ok());
    let other_body = Sequent::new(ctx.clone(), f("[{x := x + 2;}*]x > 0"));
    assert!(kernel::weaken(&other_body, &p).is_err());
    let missing = Sequent::new(vec![f("z = 1")], f("[{x := x + 1;}*]x > 0"));
    assert!(kernel::weaken(&missing, &p).is_err());
}
