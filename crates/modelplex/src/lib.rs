//! ModelPlex: runtime monitors synthesised from dL models (Mitsch & Platzer, FMSD 2016).
//!
//! Given a program `α` and the monitored variables `x1..xn`, the monitor conjecture is
//! `<α>(x1post = x1 & ... & xnpost = xn)`: "some run of α leads from the observed prior state to the
//! observed posterior state". [`synthesize`] chases the diamond into first-order arithmetic
//! ([`chase`]), eliminates existentials by the one-point rule ([`onepoint`]) and simplifies
//! ([`simplify`]). Every step yields a formula that implies the conjecture, so a monitor that
//! holds on an observed transition certifies it as a transition of the model;
//! [`check_correctness`] proves that implication with the arithmetic oracle.
//!
//! ```
//! use logic::ast::{CmpOp, Formula, Program, Term};
//! use modelplex::{synthesize, MonitorKind};
//! // {a := *; ?(a <= A);}: the controller may pick any acceleration up to A.
//! let ctrl = Program::Seq(
//!     Box::new(Program::AssignAny("a".into())),
//!     Box::new(Program::Test(Formula::Cmp(CmpOp::Le, Term::var("a"), Term::var("A")))),
//! );
//! let m = synthesize(&ctrl, &["a".to_string()], MonitorKind::Controller).unwrap();
//! assert_eq!(m.formula, Formula::Cmp(CmpOp::Le, Term::var("apost"), Term::var("A")));
//! ```

pub mod cases;
pub mod chase;
pub mod emit;
pub mod export_spec;
mod fol;
pub mod margin;
pub mod ode;
pub mod onepoint;
pub mod simplified;
pub mod simplify;

use fol::Fresh;
use logic::ast::{CmpOp, Formula, Program, Term};
use smt::{ArithOracle, QueryOptions};
use std::collections::BTreeSet;

pub use margin::Margin;

/// Controller monitors check the controller's decision only; model monitors check the whole loop
/// body including the (solved) plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum MonitorKind {
    Controller,
    Model,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MonitorError {
    #[error("program constant `{0}` is not expanded (expand definitions first)")]
    Unexpanded(String),
    #[error("ODE has no polynomial closed-form solution: {0}")]
    UnsolvableOde(String),
    #[error("monitored variable `{0}` does not occur in the program")]
    UnknownVariable(String),
    #[error("monitored variable `{0}`: its post-state name `{1}` is already used in the program")]
    PostNameTaken(String, String),
}

/// A synthesised monitor: a first-order formula over the prior state, the `xpost` variables and
/// the model's constants.
#[derive(Clone, Debug, PartialEq)]
pub struct Monitor {
    pub kind: MonitorKind,
    pub monitored: Vec<String>,
    /// The simplified monitor.
    pub formula: Formula,
    /// The chase result before one-point elimination and simplification; it implies the
    /// conjecture by the chase axioms alone, and the monitor is checked against it.
    pub raw: Formula,
}

/// KeYmaera X's `NAMED_POST_VAR` convention: `x` ↦ `xpost`, `x_` ↦ `xpost_`.
pub fn post_name(x: &str) -> String {
    match x.strip_suffix('_') {
        Some(stem) => format!("{stem}post_"),
        None => format!("{x}post"),
    }
}

/// Variables a program may write (assignments and ODE left-hand sides); the default monitored set.
pub fn bound_vars(p: &Program) -> BTreeSet<String> {
    logic::symbols::bound_vars(p)
        .names
        .into_iter()
        .filter(|n| !n.ends_with('\''))
        .collect()
}

/// The monitor conjecture `<α>(x1post = x1 & ...)`.
pub fn conjecture(program: &Program, monitored: &[String]) -> Formula {
    Formula::Diamond(
        Box::new(program.clone()),
        Box::new(post_equations(monitored)),
    )
}

fn post_equations(monitored: &[String]) -> Formula {
    let eqs: Vec<Formula> = monitored
        .iter()
        .map(|x| Formula::Cmp(CmpOp::Eq, Term::Var(post_name(x)), Term::Var(x.clone())))
        .collect();
    onepoint::rebuild_and(eqs)
}

/// Synthesises a monitor for `program` (definitions already expanded).
pub fn synthesize(
    program: &Program,
    monitored: &[String],
    kind: MonitorKind,
) -> Result<Monitor, MonitorError> {
    // Every name of every kind in the program (logic::symbols): fresh names avoid them all.
    let mut names = logic::symbols::names_in_program(program);
    let mut symbols = BTreeSet::new();
    logic::symbols::program_symbols(program, &mut symbols);
    for x in monitored {
        if !symbols.contains(&logic::symbols::Symbol::Var(x.clone())) {
            return Err(MonitorError::UnknownVariable(x.clone()));
        }
        let post = post_name(x);
        if !names.insert(post.clone()) {
            return Err(MonitorError::PostNameTaken(x.clone(), post));
        }
    }
    let mut fresh = Fresh::avoiding(names);
    let plant = match kind {
        MonitorKind::Controller => chase::Plant::Skip,
        MonitorKind::Model => chase::Plant::Solve,
    };
    let raw = chase::diamond(program, post_equations(monitored), plant, &mut fresh)?;
    let formula = simplify::simplify(onepoint::eliminate(raw.clone(), &mut fresh));
    Ok(Monitor {
        kind,
        monitored: monitored.to_vec(),
        formula,
        raw,
    })
}

/// Proves `A & monitor -> raw chase result` with the oracle. Together with the soundness of the
/// chase axioms (`raw -> <α>(xpost = x)`), this certifies `A & monitor -> <α>(xpost = x)`, the
/// monitor correctness conjecture of ModelPlex.
///
/// The raw chase result has existentials (from `x:=*`) in positive positions; they are
/// instantiated with the witnesses their defining equations give (sound by `\exists`-introduction)
/// so that the goal is quantifier-free, and it is proved by case splitting ([`cases`]).
pub fn check_correctness(
    monitor: &Monitor,
    assumptions: &Formula,
    oracle: &dyn ArithOracle,
    opts: &QueryOptions,
) -> cases::CaseVerdict {
    let mut names = fol::all_names(&monitor.raw);
    names.extend(fol::all_names(&monitor.formula));
    names.extend(fol::all_names(assumptions));
    let mut fresh = Fresh::avoiding(names);
    let target = simplify::drop_undefined(onepoint::instantiate_positive(
        monitor.raw.clone(),
        &mut fresh,
    ));
    let mut prover = cases::CaseProver::new(oracle, opts.clone());
    prover.prove(vec![assumptions.clone(), monitor.formula.clone()], target)
}

/// The comparison with its sides swapped: `a op b` iff `b flip(op) a`.
pub(crate) fn flip(op: CmpOp) -> CmpOp {
    op.flipped()
}

/// Free variables of a first-order formula (for callers building equivalence checks).
pub fn free_vars(f: &Formula) -> BTreeSet<String> {
    fol::free_vars(f)
}
