//! The quantitative monitor (KeYmaera X's `ModelPlex.toMetric`): every atom becomes a term `m` with
//! `m <= 0` (or `m < 0` for strict atoms) exactly when the atom holds; `&` folds with `max`, `|` with
//! `min`. The robustness `-m` is larger the farther the state is from violating the monitor.
//!
//! Floats: the margin is a *ranking* signal (for logging and for choosing among actions that the
//! Boolean monitor already accepted). It never decides safety: the shield accepts an action only if
//! the Boolean monitor is definitely true in interval arithmetic.

use logic::ast::{CmpOp, Formula, Term};
use logic::eval::{eval_term_f64, EvalError, Valuation};

/// A margin term: `m <= 0` iff the monitor holds (`m < 0` on strict atoms).
#[derive(Clone, Debug, PartialEq)]
pub enum Margin {
    Atom { m: Term, strict: bool },
    Max(Vec<Margin>),
    Min(Vec<Margin>),
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MarginError {
    #[error(
        "quantifiers and modalities have no margin; synthesise a quantifier-free monitor first"
    )]
    NotQuantifierFree,
    #[error("predicate `{0}` must be expanded first")]
    Predicate(String),
}

fn sub(a: &Term, b: &Term) -> Term {
    Term::Sub(Box::new(a.clone()), Box::new(b.clone()))
}

/// Builds the margin of a quantifier-free formula; negations are pushed to the atoms.
pub fn margin(f: &Formula) -> Result<Margin, MarginError> {
    build(f, false)
}

fn build(f: &Formula, negated: bool) -> Result<Margin, MarginError> {
    Ok(match f {
        Formula::True | Formula::False => {
            let holds = matches!(f, Formula::True) != negated;
            Margin::Atom {
                m: Term::int(if holds { -1 } else { 1 }),
                strict: false,
            }
        }
        Formula::Cmp(op, a, b) => {
            let op = if negated { negate(*op) } else { *op };
            match op {
                CmpOp::Le => Margin::Atom {
                    m: sub(a, b),
                    strict: false,
                },
                CmpOp::Lt => Margin::Atom {
                    m: sub(a, b),
                    strict: true,
                },
                CmpOp::Ge => Margin::Atom {
                    m: sub(b, a),
                    strict: false,
                },
                CmpOp::Gt => Margin::Atom {
                    m: sub(b, a),
                    strict: true,
                },
                CmpOp::Eq => Margin::Max(vec![
                    Margin::Atom {
                        m: sub(a, b),
                        strict: false,
                    },
                    Margin::Atom {
                        m: sub(b, a),
                        strict: false,
                    },
                ]),
                CmpOp::Ne => Margin::Min(vec![
                    Margin::Atom {
                        m: sub(a, b),
                        strict: true,
                    },
                    Margin::Atom {
                        m: sub(b, a),
                        strict: true,
                    },
                ]),
            }
        }
        Formula::Not(a) => build(a, !negated)?,
        Formula::And(a, b) | Formula::Or(a, b) => {
            let conj = matches!(f, Formula::And(..)) != negated;
            let parts = vec![build(a, negated)?, build(b, negated)?];
            if conj {
                Margin::Max(parts)
            } else {
                Margin::Min(parts)
            }
        }
        Formula::Imply(a, b) => {
            // a -> b  ==  !a | b
            let or = Formula::Or(Box::new(Formula::Not(a.clone())), b.clone());
            build(&or, negated)?
        }
        Formula::Equiv(a, b) => {
            let both = Formula::And(
                Box::new(Formula::Imply(a.clone(), b.clone())),
                Box::new(Formula::Imply(b.clone(), a.clone())),
            );
            build(&both, negated)?
        }
        Formula::Pred(p, _) => return Err(MarginError::Predicate(p.clone())),
        _ => return Err(MarginError::NotQuantifierFree),
    })
}

fn negate(op: CmpOp) -> CmpOp {
    match op {
        CmpOp::Eq => CmpOp::Ne,
        CmpOp::Ne => CmpOp::Eq,
        CmpOp::Lt => CmpOp::Ge,
        CmpOp::Le => CmpOp::Gt,
        CmpOp::Gt => CmpOp::Le,
        CmpOp::Ge => CmpOp::Lt,
    }
}

impl Margin {
    /// The margin value in f64 (ranking only; see the module comment).
    pub fn eval_f64<V: Valuation<f64> + ?Sized>(&self, env: &V) -> Result<f64, EvalError> {
        Ok(match self {
            Margin::Atom { m, .. } => eval_term_f64(m, env)?,
            Margin::Max(ps) => ps
                .iter()
                .map(|p| p.eval_f64(env))
                .try_fold(f64::NEG_INFINITY, |acc, x| x.map(|x| acc.max(x)))?,
            Margin::Min(ps) => ps
                .iter()
                .map(|p| p.eval_f64(env))
                .try_fold(f64::INFINITY, |acc, x| x.map(|x| acc.min(x)))?,
        })
    }

    /// `-m`: positive when the monitor holds with room to spare.
    pub fn robustness_f64<V: Valuation<f64> + ?Sized>(&self, env: &V) -> Result<f64, EvalError> {
        Ok(-self.eval_f64(env)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn margin_sign_agrees_with_truth_off_the_boundary() {
        // x <= 3 & (y > 1 | !(x >= 0))
        let x = Term::var("x");
        let y = Term::var("y");
        let f = Formula::And(
            Box::new(Formula::Cmp(CmpOp::Le, x.clone(), Term::int(3))),
            Box::new(Formula::Or(
                Box::new(Formula::Cmp(CmpOp::Gt, y.clone(), Term::int(1))),
                Box::new(Formula::Not(Box::new(Formula::Cmp(
                    CmpOp::Ge,
                    x,
                    Term::int(0),
                )))),
            )),
        );
        let m = margin(&f).unwrap();
        for xi in -5..=5 {
            for yi in -3..=3 {
                let (xv, yv) = (xi as f64 + 0.5, yi as f64 + 0.5);
                let env: BTreeMap<String, f64> = [("x".to_string(), xv), ("y".to_string(), yv)]
                    .into_iter()
                    .collect();
                let truth = xv <= 3.0 && (yv > 1.0 || xv < 0.0);
                let r = m.robustness_f64(&env).unwrap();
                assert_eq!(r > 0.0, truth, "x={xv} y={yv} robustness={r}");
            }
        }
    }
}
