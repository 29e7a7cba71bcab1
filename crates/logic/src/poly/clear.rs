//! Comparison atoms in normal form `p ~ 0`, with denominators cleared by explicit sign cases.

use super::{Poly, PolyError, RatFn};
use crate::ast::{CmpOp, Formula, Term};

/// A polynomial constraint `poly op 0`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Constraint {
    pub poly: Poly,
    pub op: CmpOp,
}

impl Constraint {
    /// `lhs op rhs` as `lhs - rhs op 0`; fails on non-constant divisors (use [`clear_atom`]).
    pub fn from_atom(op: CmpOp, lhs: &Term, rhs: &Term) -> Result<Constraint, PolyError> {
        Ok(Constraint {
            poly: Poly::from_term(lhs)? - Poly::from_term(rhs)?,
            op,
        })
    }

    /// The truth value when the polynomial is constant.
    pub fn decide(&self) -> Option<bool> {
        let c = self.poly.as_constant()?;
        Some(holds(self.op, &c))
    }

    pub fn to_formula(&self) -> Formula {
        Formula::Cmp(self.op, self.poly.to_term(), Term::int(0))
    }
}

fn holds(op: CmpOp, c: &crate::ast::Rational) -> bool {
    op.holds_against_zero(c)
}

/// The comparison that holds of `-a ~ -b` when `a op b` holds (multiplying by a negative).
pub fn flip(op: CmpOp) -> CmpOp {
    op.flipped()
}

fn atom(op: CmpOp, p: &Poly) -> Formula {
    let c = Constraint {
        poly: p.clone(),
        op,
    };
    match c.decide() {
        Some(true) => Formula::True,
        Some(false) => Formula::False,
        None => c.to_formula(),
    }
}

fn and(a: Formula, b: Formula) -> Formula {
    match (a, b) {
        (Formula::True, f) | (f, Formula::True) => f,
        (Formula::False, _) | (_, Formula::False) => Formula::False,
        (a, b) => Formula::And(Box::new(a), Box::new(b)),
    }
}

fn or(a: Formula, b: Formula) -> Formula {
    match (a, b) {
        (Formula::False, f) | (f, Formula::False) => f,
        (Formula::True, _) | (_, Formula::True) => Formula::True,
        (a, b) => Formula::Or(Box::new(a), Box::new(b)),
    }
}

/// The atom `lhs op rhs` with every term moved to the left and denominators cleared.
///
/// With `lhs - rhs = N/D` (where `D` is a product of the divisors), the result is
/// `d1 != 0 & ... & (D > 0 & N op 0 | D < 0 & N flip(op) 0)`, or `... & N op 0` for `=`/`!=`
/// (where the sign of `D` does not matter). It is equivalent to the atom at every point where
/// all divisors are non-zero, and false where one vanishes (where the atom is undefined).
/// Constant atoms are decided to `true`/`false`.
pub fn clear_atom(op: CmpOp, lhs: &Term, rhs: &Term) -> Result<Formula, PolyError> {
    let r = RatFn::from_term(lhs)? - RatFn::from_term(rhs)?;
    let mut guard = Formula::True;
    for d in &r.nonzero {
        if *d != r.den {
            guard = and(guard, atom(CmpOp::Ne, d));
        }
    }
    let body = if r.den.as_constant().is_some() {
        // `normalised` folded any constant factor, so the denominator is 1.
        atom(op, &r.num)
    } else if matches!(op, CmpOp::Eq | CmpOp::Ne) {
        and(atom(CmpOp::Ne, &r.den), atom(op, &r.num))
    } else {
        or(
            and(atom(CmpOp::Gt, &r.den), atom(op, &r.num)),
            and(atom(CmpOp::Lt, &r.den), atom(flip(op), &r.num)),
        )
    };
    Ok(and(guard, body))
}

/// Rewrites every comparison atom with [`clear_atom`], keeping the propositional structure and
/// quantifiers. Modalities, predicates and program comparisons are rejected: expand and
/// eliminate them first.
pub fn normalize_formula(f: &Formula) -> Result<Formula, PolyError> {
    let b = |g: &Formula| normalize_formula(g).map(Box::new);
    Ok(match f {
        Formula::True => Formula::True,
        Formula::False => Formula::False,
        Formula::Cmp(op, l, r) => clear_atom(*op, l, r)?,
        Formula::Not(a) => Formula::Not(b(a)?),
        Formula::And(x, y) => Formula::And(b(x)?, b(y)?),
        Formula::Or(x, y) => Formula::Or(b(x)?, b(y)?),
        Formula::Imply(x, y) => Formula::Imply(b(x)?, b(y)?),
        Formula::Equiv(x, y) => Formula::Equiv(b(x)?, b(y)?),
        Formula::Forall(v, a) => Formula::Forall(v.clone(), b(a)?),
        Formula::Exists(v, a) => Formula::Exists(v.clone(), b(a)?),
        Formula::Box(..) | Formula::Diamond(..) => {
            return Err(PolyError::NotArithmetic("a modality".into()))
        }
        Formula::Pred(name, _) => {
            return Err(PolyError::NotArithmetic(format!(
                "the predicate `{name}` (expand definitions first)"
            )))
        }
        Formula::Refines(..) | Formula::ProgEq(..) => {
            return Err(PolyError::NotArithmetic("a program comparison".into()))
        }
        Formula::Differential(_) => {
            return Err(PolyError::NotArithmetic("a differential formula".into()))
        }
    })
}
