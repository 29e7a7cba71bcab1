//! The paper's Lemma "Simplified NN Verification": under the context assumptions, the simplified
//! NN property (invariant -> monitor, as verified by NCubeV) is equivalent to
//! `\forall af \forall al (loop invariant -> ModelPlex controller monitor of NNctrl)`,
//! with the monitor synthesised here from the model (not a hand-written copy).

use logic::ast::{Formula, Program, Term};
use modelplex::cases::CaseVerdict;
use modelplex::simplified::{EquivalenceVerdict, SimplifiedCheck};
use modelplex::{bound_vars, check_correctness, synthesize, MonitorKind};
use smt::{QueryOptions, Z3Oracle};
use std::collections::BTreeMap;
use std::time::Duration;

/// An archive of `models/highway/`.
fn archive(file: &str) -> logic::Archive {
    let path = format!("{}/../../models/highway/{file}", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).unwrap();
    logic::parse_archive(&path, &src).unwrap()
}

fn model() -> logic::Archive {
    archive("abz25.kyx")
}

/// The artifact's NN property, in its own archive beside the model.
fn property() -> logic::Archive {
    archive("abz25-nn-property.kyx")
}

fn entry(a: &logic::Archive, name: &str) -> logic::Entry {
    a.entries.iter().find(|e| e.name == name).unwrap().clone()
}

fn nn_monitor() -> (modelplex::Monitor, logic::Entry) {
    let a = model();
    let e = entry(&a, "ABZ/NN controller step");
    let prog = e.expand_program(&Program::Const("NNctrl".into())).unwrap();
    let vars: Vec<String> = bound_vars(&prog).into_iter().collect();
    assert_eq!(vars, ["af", "t0", "y1", "y2", "y3"]);
    (
        synthesize(&prog, &vars, MonitorKind::Controller).unwrap(),
        e,
    )
}

fn rename_outputs(f: &Formula) -> Formula {
    // The artifact calls the network outputs x1post..x3post; the model calls them y1..y3.
    let text = logic::printer::print_formula(f);
    let renamed = text
        .replace("y1post", "x1post")
        .replace("y2post", "x2post")
        .replace("y3post", "x3post");
    logic::parse_formula(&renamed).unwrap()
}

fn opts() -> QueryOptions {
    QueryOptions {
        timeout: Some(Duration::from_secs(20)),
    }
}

struct Parts {
    ctx: Formula,
    pre: Formula,
    post: Formula,
    inv: Formula,
    mon: Formula,
}

fn parts() -> Parts {
    let (m, e) = nn_monitor();
    let Formula::Imply(pre, post) = entry(&property(), "ABZ/Simplified NN property")
        .expanded_problem()
        .unwrap()
    else {
        panic!("the simplified property is pre -> post")
    };
    let ctx = rename_outputs(&e.expand_predicate("monitorContext", &[]).unwrap());
    let inv = e
        .expand_predicate(
            "invBack",
            &["xf", "vf", "af", "xl", "vl", "al", "t", "t0"].map(Term::var),
        )
        .unwrap();
    Parts {
        ctx,
        pre: *pre,
        post: *post,
        inv,
        mon: rename_outputs(&m.formula),
    }
}

#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn nn_monitor_is_correct() {
    let (m, e) = nn_monitor();
    let ctx = e.expand_predicate("ctxtConst", &[]).unwrap();
    let r = check_correctness(&m, &ctx, &Z3Oracle::shared_context(), &opts());
    assert!(matches!(r, CaseVerdict::Valid { .. }), "{r:?}");
}

#[test]
fn simplified_nn_property_is_equivalent_to_invariant_implies_monitor() {
    let p = parts();
    let q = ["af".to_string(), "al".to_string()];
    let check = SimplifiedCheck {
        ctx: &p.ctx,
        pre: &p.pre,
        post: &p.post,
        inv: &p.inv,
        mon: &p.mon,
        quantified: &q,
    };
    let r = check.run(&Z3Oracle::shared_context(), &opts());
    assert!(matches!(r, EquivalenceVerdict::Proved { .. }), "{r:?}");
}

#[test]
fn a_monitor_missing_the_idle_guard_is_not_equivalent() {
    // Mutant: drop the distance condition of the idle action. The check must refute it, with a
    // counterexample that really distinguishes the two sides.
    let p = parts();
    let weak = logic::parse_formula(
        "x1post >= x2post & x1post >= x3post | x2post > x1post & x2post >= x3post | x3post > x1post & x3post > x2post & xf + vf^2/(2*Bmin) + (Amax/Bmin + 1)*(Amax/2*T^2 + T*vf) + L < xl + vl^2/(2*Bmax)",
    )
    .unwrap();
    let q = ["af".to_string(), "al".to_string()];
    let check = SimplifiedCheck {
        ctx: &p.ctx,
        pre: &p.pre,
        post: &p.post,
        inv: &p.inv,
        mon: &weak,
        quantified: &q,
    };
    let r = check.run(&Z3Oracle::shared_context(), &opts());
    let EquivalenceVerdict::Refuted(cex) = r else {
        panic!("mutant should be refuted, got {r:?}")
    };
    let vals: BTreeMap<String, logic::Rational> = cex.rational_valuation().expect("rational model");
    // Re-check exactly: the context and pre hold, and the two monitors disagree.
    let ev = |f: &Formula| logic::eval::eval_formula_exact(f, &vals);
    assert_eq!(ev(&p.ctx), Ok(true));
    assert_eq!(ev(&p.pre), Ok(true));
    assert_ne!(ev(&weak), ev(&p.post));
}
