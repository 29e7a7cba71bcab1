//! Syntactic simplification (KeYmaera X's `mxSimplify`: drop `true`, reflexive comparisons and
//! ground arithmetic), and simplification under assumptions decided by the arithmetic oracle.

use logic::ast::{CmpOp, Formula, Term};
use logic::Rational;
use num_traits::{Signed, Zero};
use smt::{ArithOracle, QueryOptions, Validity};

pub fn simplify(f: Formula) -> Formula {
    match f {
        Formula::And(a, b) => match (simplify(*a), simplify(*b)) {
            (Formula::False, _) | (_, Formula::False) => Formula::False,
            (Formula::True, x) | (x, Formula::True) => x,
            (x, y) => Formula::And(Box::new(x), Box::new(y)),
        },
        Formula::Or(a, b) => match (simplify(*a), simplify(*b)) {
            (Formula::True, _) | (_, Formula::True) => Formula::True,
            (Formula::False, x) | (x, Formula::False) => x,
            (x, y) => Formula::Or(Box::new(x), Box::new(y)),
        },
        Formula::Not(a) => match simplify(*a) {
            Formula::True => Formula::False,
            Formula::False => Formula::True,
            Formula::Not(x) => *x,
            x => Formula::Not(Box::new(x)),
        },
        Formula::Imply(a, b) => match (simplify(*a), simplify(*b)) {
            (Formula::False, _) | (_, Formula::True) => Formula::True,
            (Formula::True, x) => x,
            (x, Formula::False) => Formula::Not(Box::new(x)),
            (x, y) => Formula::Imply(Box::new(x), Box::new(y)),
        },
        Formula::Exists(vs, b) => match simplify(*b) {
            c @ (Formula::True | Formula::False) => c,
            x => Formula::Exists(vs, Box::new(x)),
        },
        Formula::Forall(vs, b) => match simplify(*b) {
            c @ (Formula::True | Formula::False) => c,
            x => Formula::Forall(vs, Box::new(x)),
        },
        Formula::Cmp(op, a, b) => cmp(op, a, b),
        other => other,
    }
}

fn cmp(op: CmpOp, a: Term, b: Term) -> Formula {
    // An atom that divides by a (ground) zero is undefined; it is read as false, the reading
    // `logic::poly::normalize_formula` gives atoms whose divisor vanishes. The chase produces such
    // atoms when it substitutes a constant action into a condition guarded against it (e.g. the
    // soft-braking case of safeBackT with af = 0, guarded by vf + 0*T < 0).
    if divides_by_zero(&a) || divides_by_zero(&b) {
        return Formula::False;
    }
    if a == b {
        return match op {
            CmpOp::Eq | CmpOp::Le | CmpOp::Ge => Formula::True,
            CmpOp::Ne | CmpOp::Lt | CmpOp::Gt => Formula::False,
        };
    }
    if let (Some(x), Some(y)) = (ground(&a), ground(&b)) {
        let holds = match op {
            CmpOp::Eq => x == y,
            CmpOp::Ne => x != y,
            CmpOp::Lt => x < y,
            CmpOp::Le => x <= y,
            CmpOp::Gt => x > y,
            CmpOp::Ge => x >= y,
        };
        return if holds { Formula::True } else { Formula::False };
    }
    Formula::Cmp(op, a, b)
}

/// The exact value of a variable-free term (`None` on variables or division by zero).
fn ground(t: &Term) -> Option<Rational> {
    Some(match t {
        Term::Number(r) => r.clone(),
        Term::Neg(a) => -ground(a)?,
        Term::Add(a, b) => ground(a)? + ground(b)?,
        Term::Sub(a, b) => ground(a)? - ground(b)?,
        Term::Mul(a, b) => ground(a)? * ground(b)?,
        Term::Div(a, b) => {
            let d = ground(b)?;
            if d.is_zero() {
                return None;
            }
            ground(a)? / d
        }
        Term::Pow(a, n) => {
            let n = ground(n)?;
            if !n.is_integer() || n.abs() > Rational::from_integer(64.into()) {
                return None;
            }
            let base = ground(a)?;
            let k: i32 = n.to_integer().try_into().ok()?;
            if k < 0 && base.is_zero() {
                return None;
            }
            num_traits::pow::Pow::pow(base, k)
        }
        _ => return None,
    })
}

/// Replaces each comparison atom that the assumptions decide (`A -> atom` or `A -> !atom` valid)
/// by `true` or `false`, then simplifies. Sound for any use of the result under `A`: it is
/// equivalent to the input in every state satisfying `A`.
pub fn simplify_under(
    f: Formula,
    assumptions: &Formula,
    oracle: &dyn ArithOracle,
    opts: &QueryOptions,
) -> Formula {
    let decide = |atom: &Formula| -> Option<bool> {
        let imp = |g: Formula| Formula::Imply(Box::new(assumptions.clone()), Box::new(g));
        if matches!(oracle.valid(&imp(atom.clone()), opts), Ok(Validity::Valid)) {
            return Some(true);
        }
        if matches!(
            oracle.valid(&imp(Formula::Not(Box::new(atom.clone()))), opts),
            Ok(Validity::Valid)
        ) {
            return Some(false);
        }
        None
    };
    simplify(map_atoms(f, &decide))
}

pub(crate) fn map_atoms(f: Formula, decide: &dyn Fn(&Formula) -> Option<bool>) -> Formula {
    let rec = |g: Box<Formula>| Box::new(map_atoms(*g, decide));
    match f {
        Formula::Cmp(..) => match decide(&f) {
            Some(true) => Formula::True,
            Some(false) => Formula::False,
            None => f,
        },
        Formula::And(a, b) => Formula::And(rec(a), rec(b)),
        Formula::Or(a, b) => Formula::Or(rec(a), rec(b)),
        Formula::Not(a) => Formula::Not(rec(a)),
        Formula::Imply(a, b) => Formula::Imply(rec(a), rec(b)),
        Formula::Equiv(a, b) => Formula::Equiv(rec(a), rec(b)),
        // Atoms under binders may mention the bound variable; leave them alone.
        other => other,
    }
}

fn divides_by_zero(t: &Term) -> bool {
    match t {
        Term::Div(a, b) => {
            ground(b).is_some_and(|d| d.is_zero()) || divides_by_zero(a) || divides_by_zero(b)
        }
        Term::Neg(a) | Term::Differential(a) => divides_by_zero(a),
        Term::Add(a, b)
        | Term::Sub(a, b)
        | Term::Mul(a, b)
        | Term::Pow(a, b)
        | Term::Pair(a, b) => divides_by_zero(a) || divides_by_zero(b),
        Term::FuncApp(_, args) => args.iter().any(divides_by_zero),
        Term::Number(_) | Term::Var(_) | Term::DiffSymbol(_) | Term::Dot(_) => false,
    }
}

/// Replaces only the atoms that divide by a ground zero with `false` (see [`simplify`]), leaving
/// everything else as it is.
pub fn drop_undefined(f: Formula) -> Formula {
    let rec = |g: Box<Formula>| Box::new(drop_undefined(*g));
    match f {
        Formula::Cmp(_, ref a, ref b) if divides_by_zero(a) || divides_by_zero(b) => Formula::False,
        Formula::And(a, b) => Formula::And(rec(a), rec(b)),
        Formula::Or(a, b) => Formula::Or(rec(a), rec(b)),
        Formula::Not(a) => Formula::Not(rec(a)),
        Formula::Imply(a, b) => Formula::Imply(rec(a), rec(b)),
        Formula::Equiv(a, b) => Formula::Equiv(rec(a), rec(b)),
        Formula::Exists(v, a) => Formula::Exists(v, rec(a)),
        Formula::Forall(v, a) => Formula::Forall(v, rec(a)),
        other => other,
    }
}
