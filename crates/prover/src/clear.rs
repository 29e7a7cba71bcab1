//! Clearing denominators with certified signs (trusted: used by the kernel rule `clear_div`).
//!
//! A term is brought into the form `num / (f1 * ... * fk)` where `num` and the `fi` are
//! polynomials, keeping every divisor `fi` as a separate factor. In a state where each `fi` is
//! non-zero, the term's value equals that quotient exactly. An atom `l ~ r` is rewritten to
//! `num ~' 0` (for `l - r = num / D`) only when the sign of every factor of `D` is certified in the
//! current context; `~'` is `~` flipped when the product of the signs is negative. Atoms with an
//! uncertified factor stay unchanged, so nothing is ever assumed about a sign.

use logic::ast::{CmpOp, Formula, Term};
use logic::poly::Poly;
use num_traits::{Signed, ToPrimitive, Zero};

/// A certified sign of a polynomial: `Positive` means `p > 0` holds in the context.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Sign {
    Positive,
    Negative,
}

/// `num / product(factors)`.
struct Quotient {
    num: Poly,
    factors: Vec<Poly>,
    /// Every divisor met inside the term: all must be certified non-zero for the quotient form to
    /// equal the term under every interpretation of division by zero.
    required: Vec<Poly>,
}

fn product(fs: &[Poly]) -> Poly {
    fs.iter().fold(Poly::one(), |acc, f| &acc * f)
}

fn same_factors(a: &[Poly], b: &[Poly]) -> bool {
    a == b
}

fn quotient(t: &Term) -> Option<Quotient> {
    Some(match t {
        Term::Number(_) | Term::Var(_) | Term::FuncApp(..) => Quotient {
            num: Poly::from_term(t).ok()?,
            factors: Vec::new(),
            required: Vec::new(),
        },
        Term::Neg(a) => {
            let q = quotient(a)?;
            Quotient { num: -q.num, ..q }
        }
        Term::Add(a, b) | Term::Sub(a, b) => {
            let qa = quotient(a)?;
            let mut qb = quotient(b)?;
            if matches!(t, Term::Sub(..)) {
                qb.num = -qb.num;
            }
            let mut required = qa.required.clone();
            required.extend(qb.required.iter().cloned());
            if same_factors(&qa.factors, &qb.factors) {
                Quotient {
                    num: qa.num + qb.num,
                    factors: qa.factors,
                    required,
                }
            } else {
                let num = &qa.num * &product(&qb.factors) + &qb.num * &product(&qa.factors);
                let mut factors = qa.factors;
                factors.extend(qb.factors);
                Quotient {
                    num,
                    factors,
                    required,
                }
            }
        }
        Term::Mul(a, b) => {
            let qa = quotient(a)?;
            let qb = quotient(b)?;
            let mut factors = qa.factors;
            factors.extend(qb.factors);
            let mut required = qa.required;
            required.extend(qb.required);
            Quotient {
                num: &qa.num * &qb.num,
                factors,
                required,
            }
        }
        Term::Div(a, b) => {
            // a/b = (na/Da) / (nb/Db) = (na*Db) / (Da*nb), defined iff Da, Db, nb are non-zero.
            let qa = quotient(a)?;
            let qb = quotient(b)?;
            let mut required = qa.required;
            required.extend(qb.required);
            required.extend(qb.factors.iter().cloned());
            if let Some(c) = qb.num.as_constant() {
                if c.is_zero() {
                    return None;
                }
                // Division by a non-zero constant (over certified factors) adds no factor.
                let num = (&qa.num * &product(&qb.factors)).scale(&c.recip());
                return Some(Quotient {
                    num,
                    factors: qa.factors,
                    required,
                });
            }
            let num = &qa.num * &product(&qb.factors);
            let mut factors = qa.factors;
            factors.push(qb.num.clone());
            required.push(qb.num);
            Quotient {
                num,
                factors,
                required,
            }
        }
        Term::Pow(a, e) => {
            let n = Poly::from_term(e).ok()?.as_constant()?;
            if !n.is_integer() || n.is_negative() {
                return None;
            }
            let n = n.to_integer().to_u32()?;
            if n > 64 {
                return None;
            }
            let qa = quotient(a)?;
            let mut factors = Vec::new();
            for _ in 0..n {
                factors.extend(qa.factors.iter().cloned());
            }
            Quotient {
                num: qa.num.pow(n),
                factors,
                required: qa.required,
            }
        }
        _ => return None,
    })
}

fn flip(op: CmpOp) -> CmpOp {
    op.flipped()
}

/// The denominator factors of every atom in `f` that are not constants (for tactics that want to
/// certify their signs). Not trusted.
pub fn denominators(f: &Formula, out: &mut Vec<Poly>) {
    match f {
        Formula::Cmp(_, a, b) => {
            for t in [a, b] {
                if let Some(q) = quotient(t) {
                    for p in q.required {
                        if !out.contains(&p) {
                            out.push(p);
                        }
                    }
                }
            }
        }
        Formula::Not(a) => denominators(a, out),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            denominators(a, out);
            denominators(b, out);
        }
        Formula::Forall(_, a) | Formula::Exists(_, a) => denominators(a, out),
        _ => {}
    }
}

/// Rewrites every atom of a first-order formula whose denominators all have certified signs into
/// a polynomial atom (see the module comment); everything else is kept. Also normalises
/// division-free atoms to `p ~ 0` with `p` expanded (an equivalence).
pub fn clear_formula(f: &Formula, signs: &[(Poly, Sign)]) -> Formula {
    let r = |a: &Formula| Box::new(clear_formula(a, signs));
    match f {
        Formula::Cmp(op, a, b) => clear_atom(*op, a, b, signs).unwrap_or_else(|| f.clone()),
        Formula::Not(a) => Formula::Not(r(a)),
        Formula::And(a, b) => Formula::And(r(a), r(b)),
        Formula::Or(a, b) => Formula::Or(r(a), r(b)),
        Formula::Imply(a, b) => Formula::Imply(r(a), r(b)),
        Formula::Equiv(a, b) => Formula::Equiv(r(a), r(b)),
        // Under a quantifier the certified facts (about free variables of the context) still hold,
        // but a factor mentioning the bound variable is a different quantity: only rewrite when
        // no factor mentions a bound variable. `clear_atom` is only called for atoms whose
        // factors match certified polynomials exactly, so we exclude bound names here.
        Formula::Forall(vs, a) | Formula::Exists(vs, a) => {
            let kept: Vec<(Poly, Sign)> = signs
                .iter()
                .filter(|(p, _)| {
                    p.symbols().iter().all(|s| match s {
                        logic::poly::Symbol::Var(n) => !vs.contains(n),
                        // Constants are rigid: a quantifier never binds them.
                        logic::poly::Symbol::Const(_) => true,
                    })
                })
                .cloned()
                .collect();
            let body = Box::new(clear_formula(a, &kept));
            if matches!(f, Formula::Forall(..)) {
                Formula::Forall(vs.clone(), body)
            } else {
                Formula::Exists(vs.clone(), body)
            }
        }
        other => other.clone(),
    }
}

fn clear_atom(op: CmpOp, a: &Term, b: &Term, signs: &[(Poly, Sign)]) -> Option<Formula> {
    let d = quotient(&Term::Sub(Box::new(a.clone()), Box::new(b.clone())))?;
    for f in &d.required {
        signs.iter().find(|(p, _)| p == f)?;
    }
    let mut negative = false;
    for f in &d.factors {
        let (_, s) = signs.iter().find(|(p, _)| p == f)?;
        if *s == Sign::Negative {
            negative = !negative;
        }
    }
    // l - r = num / D with D != 0 and sign(D) known: (num/D ~ 0) <=> (num ~ 0) for D > 0 and
    // (num ~flipped 0) for D < 0.
    let op = if negative { flip(op) } else { op };
    if let Some(c) = d.num.as_constant() {
        return Some(if op.holds_against_zero(&c) {
            Formula::True
        } else {
            Formula::False
        });
    }
    Some(Formula::Cmp(op, d.num.to_term(), Term::int(0)))
}
