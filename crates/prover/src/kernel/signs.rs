//! Deciding the Boolean-linear abstraction without an oracle.
//!
//! In the [`super::abstraction`] of a sequent every atom is `z ~ 0` for a variable `z` (one per
//! canonical polynomial), so the truth of each atom depends only on the sign class of its `z`
//! (negative, zero, positive), and the variables are independent: every assignment of sign
//! classes is realized by some real values. Hence the abstraction is valid over the reals iff it
//! is true under every assignment of sign classes to its variables. [`decide`] searches for a
//! falsifying assignment (all antecedents true, the succedent false) by backtracking with
//! three-valued evaluation of partial assignments.

use super::Sequent;
use logic::ast::{CmpOp, Formula, Term};
use num_traits::Zero;
use std::cmp::Ordering;
use std::collections::BTreeMap;

/// The verdict of [`decide`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignVerdict {
    /// True under every assignment of sign classes.
    Valid,
    /// Some assignment falsifies it.
    Invalid,
    /// Not of the abstraction's shape, or the search exceeded its node limit.
    Undecided,
}

/// Node limit of the search (each node evaluates the sequent once).
const NODE_LIMIT: usize = 2_000;

/// Limit on the atoms evaluated in all (nodes times atoms): a sequent with thousands of atoms
/// gets fewer nodes, so that the attempt costs about as much as on the model's goals (up to a
/// few hundred atoms), and the oracle decides the rest.
const WORK_LIMIT: usize = 400_000;

/// Decides a sequent whose atoms are all `z ~ 0` with `z` a variable (the shape
/// [`super::abstraction`] produces); anything else is [`SignVerdict::Undecided`].
pub fn decide(c: &Sequent) -> SignVerdict {
    let mut vars = Vars::default();
    for f in c.ante.iter().chain(std::iter::once(&c.succ)) {
        if !collect(f, &mut vars) {
            return SignVerdict::Undecided;
        }
    }
    let mut env = BTreeMap::new();
    let mut nodes = 0;
    let limit = NODE_LIMIT.min(WORK_LIMIT / vars.atoms.max(1));
    match search(c, &vars.order, &mut env, &mut nodes, limit) {
        Some(true) => SignVerdict::Invalid,
        Some(false) => SignVerdict::Valid,
        None => SignVerdict::Undecided,
    }
}

/// The variables of the sign atoms in order of first occurrence, and the number of atoms.
#[derive(Default)]
struct Vars {
    order: Vec<String>,
    seen: std::collections::HashSet<String>,
    atoms: usize,
}

/// Records the variables of sign atoms; false on any other shape.
fn collect(f: &Formula, vars: &mut Vars) -> bool {
    match f {
        Formula::True | Formula::False => true,
        Formula::Cmp(_, Term::Var(z), Term::Number(n)) if n.is_zero() => {
            vars.atoms += 1;
            if vars.seen.insert(z.clone()) {
                vars.order.push(z.clone());
            }
            true
        }
        Formula::Not(a) => collect(a, vars),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            collect(a, vars) && collect(b, vars)
        }
        _ => false,
    }
}

/// Is there a falsifying completion of `env`? `None` when the node limit is reached.
fn search(
    c: &Sequent,
    vars: &[String],
    env: &mut BTreeMap<String, Ordering>,
    nodes: &mut usize,
    limit: usize,
) -> Option<bool> {
    *nodes += 1;
    if *nodes > limit {
        return None;
    }
    let mut all_true = true;
    for a in &c.ante {
        match eval(a, env) {
            Some(false) => return Some(false),
            Some(true) => {}
            None => all_true = false,
        }
    }
    match eval(&c.succ, env) {
        Some(true) => return Some(false),
        Some(false) if all_true => return Some(true),
        _ => {}
    }
    let Some(z) = vars.iter().find(|z| !env.contains_key(*z)) else {
        // Every variable assigned: evaluation is total and was decided above; never claim
        // validity on an impossible path.
        return None;
    };
    for sign in [Ordering::Less, Ordering::Equal, Ordering::Greater] {
        env.insert(z.clone(), sign);
        let r = search(c, vars, env, nodes, limit);
        env.remove(z);
        match r {
            Some(false) => {}
            other => return other,
        }
    }
    Some(false)
}

/// Kleene evaluation under a partial assignment of sign classes (`None`: not yet determined).
fn eval(f: &Formula, env: &BTreeMap<String, Ordering>) -> Option<bool> {
    match f {
        Formula::True => Some(true),
        Formula::False => Some(false),
        Formula::Cmp(op, Term::Var(z), _) => {
            let s = *env.get(z)?;
            Some(match op {
                CmpOp::Eq => s == Ordering::Equal,
                CmpOp::Ne => s != Ordering::Equal,
                CmpOp::Lt => s == Ordering::Less,
                CmpOp::Le => s != Ordering::Greater,
                CmpOp::Gt => s == Ordering::Greater,
                CmpOp::Ge => s != Ordering::Less,
            })
        }
        Formula::Not(a) => eval(a, env).map(|b| !b),
        Formula::And(a, b) => match (eval(a, env), eval(b, env)) {
            (Some(false), _) | (_, Some(false)) => Some(false),
            (Some(true), Some(true)) => Some(true),
            _ => None,
        },
        Formula::Or(a, b) => match (eval(a, env), eval(b, env)) {
            (Some(true), _) | (_, Some(true)) => Some(true),
            (Some(false), Some(false)) => Some(false),
            _ => None,
        },
        Formula::Imply(a, b) => match (eval(a, env), eval(b, env)) {
            (Some(false), _) | (_, Some(true)) => Some(true),
            (Some(true), Some(false)) => Some(false),
            _ => None,
        },
        Formula::Equiv(a, b) => Some(eval(a, env)? == eval(b, env)?),
        // `collect` admits nothing else.
        _ => None,
    }
}
