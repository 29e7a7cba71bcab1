//! Closed-form solutions of the ODEs ModelPlex model monitors need, and the diamond of a solved ODE.
//!
//! Supported: systems in which every right-hand side is a linear combination of ODE variables
//! with coefficients constant during the flow, plus a constant, and the dependency graph is acyclic
//! (nilpotent systems such as `x'=v, v'=a, t'=1`). Then every solution is a polynomial in the flow
//! time `s`.

use crate::fol::{self, Fresh};
use crate::MonitorError;
use logic::ast::{CmpOp, Formula, OdeSystem, Term};
use logic::Rational;
use num_bigint::BigInt;
use std::collections::{BTreeMap, BTreeSet};

/// A polynomial in the flow time with term coefficients: `coeffs[k] * s^k`.
#[derive(Clone, Debug)]
struct SPoly {
    coeffs: Vec<Term>,
}

impl SPoly {
    fn to_term(&self, s: &Term) -> Term {
        let mut acc: Option<Term> = None;
        for (k, c) in self.coeffs.iter().enumerate() {
            let one = Term::int(1);
            let monomial = match k {
                0 => c.clone(),
                1 if *c == one => s.clone(),
                1 => Term::Mul(Box::new(c.clone()), Box::new(s.clone())),
                _ => Term::Mul(
                    Box::new(c.clone()),
                    Box::new(Term::Pow(
                        Box::new(s.clone()),
                        Box::new(Term::int(k as i64)),
                    )),
                ),
            };
            acc = Some(match acc {
                None => monomial,
                Some(a) => Term::Add(Box::new(a), Box::new(monomial)),
            });
        }
        acc.unwrap_or_else(|| Term::int(0))
    }
}

/// `rhs = sum_j k_j * y_j + c` over ODE variables `y_j`.
struct Linear {
    coeffs: Vec<(String, Term)>,
    constant: Option<Term>,
}

fn linear(t: &Term, odevars: &BTreeSet<String>) -> Option<Linear> {
    let mut vs = BTreeSet::new();
    fol::term_vars(t, &mut vs);
    if vs.is_disjoint(odevars) {
        return Some(Linear {
            coeffs: vec![],
            constant: Some(t.clone()),
        });
    }
    match t {
        Term::Var(v) if odevars.contains(v) => Some(Linear {
            coeffs: vec![(v.clone(), Term::int(1))],
            constant: None,
        }),
        Term::Add(a, b) | Term::Sub(a, b) => {
            let la = linear(a, odevars)?;
            let mut lb = linear(b, odevars)?;
            if matches!(t, Term::Sub(..)) {
                lb = negate(lb);
            }
            Some(Linear {
                coeffs: la.coeffs.into_iter().chain(lb.coeffs).collect(),
                constant: match (la.constant, lb.constant) {
                    (None, c) | (c, None) => c,
                    (Some(x), Some(y)) => Some(Term::Add(Box::new(x), Box::new(y))),
                },
            })
        }
        Term::Neg(a) => Some(negate(linear(a, odevars)?)),
        Term::Mul(a, b) => {
            let (k, v) = if is_const(a, odevars) {
                (a, b)
            } else if is_const(b, odevars) {
                (b, a)
            } else {
                return None;
            };
            let l = linear(v, odevars)?;
            Some(Linear {
                coeffs: l
                    .coeffs
                    .into_iter()
                    .map(|(x, c)| (x, Term::Mul(Box::new((**k).clone()), Box::new(c))))
                    .collect(),
                constant: l
                    .constant
                    .map(|c| Term::Mul(Box::new((**k).clone()), Box::new(c))),
            })
        }
        _ => None,
    }
}

fn is_const(t: &Term, odevars: &BTreeSet<String>) -> bool {
    let mut vs = BTreeSet::new();
    fol::term_vars(t, &mut vs);
    vs.is_disjoint(odevars)
}

fn negate(l: Linear) -> Linear {
    Linear {
        coeffs: l
            .coeffs
            .into_iter()
            .map(|(x, c)| (x, Term::Neg(Box::new(c))))
            .collect(),
        constant: l.constant.map(|c| Term::Neg(Box::new(c))),
    }
}

/// Solves the system: for each ODE variable, its value after flowing for time `s`, as a polynomial
/// in `s` whose coefficients mention only the initial state.
fn solve(sys: &OdeSystem) -> Result<BTreeMap<String, SPoly>, MonitorError> {
    let odevars: BTreeSet<String> = sys.equations.iter().map(|(x, _)| x.clone()).collect();
    let mut lin = BTreeMap::new();
    for (x, rhs) in &sys.equations {
        let l = linear(rhs, &odevars).ok_or_else(|| {
            MonitorError::UnsolvableOde(format!(
                "{x}' = {} is not linear with constant coefficients",
                logic::printer::print_term(rhs)
            ))
        })?;
        lin.insert(x.clone(), l);
    }
    let mut solved: BTreeMap<String, SPoly> = BTreeMap::new();
    while solved.len() < lin.len() {
        let before = solved.len();
        for (x, l) in &lin {
            if solved.contains_key(x) || !l.coeffs.iter().all(|(y, _)| solved.contains_key(y)) {
                continue;
            }
            // x(s) = x + integral_0^s rhs: integrate term by term.
            let mut integrand: Vec<Term> = vec![l.constant.clone().unwrap_or_else(|| Term::int(0))];
            for (y, k) in &l.coeffs {
                for (i, c) in solved[y].coeffs.iter().enumerate() {
                    let scaled = Term::Mul(Box::new(k.clone()), Box::new(c.clone()));
                    if i < integrand.len() {
                        let prev = std::mem::replace(&mut integrand[i], Term::int(0));
                        integrand[i] = Term::Add(Box::new(prev), Box::new(scaled));
                    } else {
                        integrand.push(scaled);
                    }
                }
            }
            let mut coeffs = vec![Term::Var(x.clone())];
            for (i, c) in integrand.into_iter().enumerate() {
                let denom = Rational::from_integer(BigInt::from(i as i64 + 1));
                coeffs.push(if i == 0 {
                    c
                } else {
                    Term::Div(Box::new(c), Box::new(Term::Number(denom)))
                });
            }
            solved.insert(x.clone(), SPoly { coeffs });
        }
        if solved.len() == before {
            return Err(MonitorError::UnsolvableOde(
                "cyclic dependencies between ODE variables (not nilpotent)".into(),
            ));
        }
    }
    Ok(solved)
}

/// Degree of `t` in the variable `s`, or `None` when it is not a polynomial in `s`.
fn degree_in(t: &Term, s: &str) -> Option<u32> {
    Some(match t {
        Term::Var(v) => u32::from(v == s),
        Term::Number(_) | Term::Dot(_) | Term::DiffSymbol(_) => 0,
        Term::FuncApp(_, args) => {
            if args.iter().all(|a| degree_in(a, s) == Some(0)) {
                0
            } else {
                return None;
            }
        }
        Term::Neg(a) => degree_in(a, s)?,
        Term::Add(a, b) | Term::Sub(a, b) => degree_in(a, s)?.max(degree_in(b, s)?),
        Term::Mul(a, b) => degree_in(a, s)? + degree_in(b, s)?,
        Term::Div(a, b) => {
            if degree_in(b, s)? != 0 {
                return None;
            }
            degree_in(a, s)?
        }
        Term::Pow(a, n) => match &**n {
            Term::Number(r) if r.is_integer() && r >= &Rational::from_integer(BigInt::from(0)) => {
                let n: u32 = r.to_integer().try_into().ok()?;
                degree_in(a, s)?.checked_mul(n)?
            }
            _ if degree_in(a, s)? == 0 && degree_in(n, s)? == 0 => 0,
            _ => return None,
        },
        Term::Differential(_) | Term::Pair(..) => return None,
    })
}

fn conjuncts(f: &Formula, out: &mut Vec<Formula>) {
    match f {
        Formula::And(a, b) => {
            conjuncts(a, out);
            conjuncts(b, out);
        }
        other => out.push(other.clone()),
    }
}

/// `<{x'=f & Q}>P` for a solvable system:
/// `\exists t_ (t_ >= 0 & \forall s_ (0 <= s_ & s_ <= t_ -> Q(sol(s_))) & P(sol(t_)))`.
///
/// When `Q` is a conjunction of comparisons that are affine in the flow time, the inner universal is
/// replaced by `Q(sol(0)) & Q(sol(t_))`. That is an equivalence: the set of times at which an affine
/// comparison holds is an interval (convex), so it holds on all of `[0, t_]` iff it holds at both
/// endpoints, and a conjunction of such conditions holds on the segment iff each conjunct does.
pub fn solved_diamond(
    sys: &OdeSystem,
    post: Formula,
    fresh: &mut Fresh,
) -> Result<Formula, MonitorError> {
    let sol = solve(sys)?;
    let t_ = fresh.name("t_");
    let s_ = fresh.name("s_");
    let at = |time: &Term, f: &Formula, fresh: &mut Fresh| {
        let map: BTreeMap<String, Term> = sol
            .iter()
            .map(|(x, p)| (x.clone(), p.to_term(time)))
            .collect();
        fol::subst_formula(f, &map, fresh)
    };
    let tv = Term::Var(t_.clone());
    let sv = Term::Var(s_.clone());
    let post_at = at(&tv, &post, fresh);
    let nonneg = Formula::Cmp(CmpOp::Ge, tv.clone(), Term::int(0));
    let body = match &sys.domain {
        None => Formula::And(Box::new(nonneg), Box::new(post_at)),
        Some(q) => {
            let q_s = at(&sv, q, fresh);
            let mut parts = Vec::new();
            conjuncts(&q_s, &mut parts);
            let affine = parts.iter().all(|p| match p {
                Formula::Cmp(_, a, b) => {
                    matches!(degree_in(a, &s_), Some(0 | 1))
                        && matches!(degree_in(b, &s_), Some(0 | 1))
                }
                Formula::True => true,
                _ => false,
            });
            let domain = if affine {
                let zero = Term::int(0);
                Formula::And(Box::new(at(&zero, q, fresh)), Box::new(at(&tv, q, fresh)))
            } else {
                let range = Formula::And(
                    Box::new(Formula::Cmp(CmpOp::Le, Term::int(0), sv.clone())),
                    Box::new(Formula::Cmp(CmpOp::Le, sv, tv.clone())),
                );
                Formula::Forall(
                    vec![s_],
                    Box::new(Formula::Imply(Box::new(range), Box::new(q_s))),
                )
            };
            Formula::And(
                Box::new(nonneg),
                Box::new(Formula::And(Box::new(domain), Box::new(post_at))),
            )
        }
    };
    Ok(Formula::Exists(vec![t_], Box::new(body)))
}
