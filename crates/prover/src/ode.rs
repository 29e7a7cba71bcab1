//! Polynomial solutions of nilpotent (triangular) ODE systems (trusted: used by the kernel).
//!
//! A system `x1'=e1, ..., xn'=en` whose right-hand sides are polynomials and can be ordered so that
//! each `ei` only mentions variables solved before it (and symbols the ODE does not change) has the
//! unique polynomial solution obtained by integrating in that order:
//! `xi(s) = xi + integral_0^s ei(x(r)) dr`. Uniqueness holds because polynomial right-hand sides are
//! locally Lipschitz (Picard-Lindelöf), so this is *the* solution, as the solution axiom requires.

use logic::ast::Term;
use logic::poly::{Monomial, Poly, Symbol};
use logic::Rational;
use num_bigint::BigInt;
use std::collections::BTreeMap;

/// The solution at time `s` (a variable name) for every ODE variable, or a reason why the system
/// is not in the supported class.
pub fn solve(equations: &[(String, Term)], s: &str) -> Result<BTreeMap<String, Poly>, String> {
    let ode_vars: Vec<&String> = equations.iter().map(|(x, _)| x).collect();
    if let Some(i) = (1..ode_vars.len()).find(|&i| ode_vars[..i].contains(&ode_vars[i])) {
        return Err(format!("the ODE writes {} twice", ode_vars[i]));
    }
    let mut rhs = Vec::new();
    for (x, e) in equations {
        let p = Poly::from_term(e)
            .map_err(|err| format!("right-hand side of {x}' is not a polynomial: {err}"))?;
        for sym in p.symbols() {
            if sym == Symbol::Var(s.to_string()) {
                return Err(format!("the time name {s} occurs in the ODE"));
            }
        }
        rhs.push((x.clone(), p));
    }
    let mut solved: BTreeMap<String, Poly> = BTreeMap::new();
    let time = Poly::var(s);
    while solved.len() < rhs.len() {
        let next = rhs.iter().find(|(x, p)| {
            !solved.contains_key(x)
                && p.symbols().iter().all(|sym| match sym {
                    Symbol::Var(v) => !ode_vars.contains(&v) || solved.contains_key(v),
                    Symbol::Const(_) => true,
                })
        });
        let Some((x, p)) = next else {
            return Err("the ODE is not nilpotent (its solution is not polynomial): give a differential invariant".into());
        };
        // e(x(r)) as a polynomial in r (named s here), then integrate from 0 to s.
        let along = substitute(p, &solved);
        let integral = integrate(&along, s);
        solved.insert(x.clone(), Poly::var(x) + integral);
    }
    let _ = time;
    Ok(solved)
}

/// Replaces variables by polynomials.
pub fn substitute(p: &Poly, map: &BTreeMap<String, Poly>) -> Poly {
    let mut acc = Poly::zero();
    for (m, c) in p.terms() {
        let mut term = Poly::constant(c.clone());
        for (sym, k) in m.factors() {
            let base = match sym {
                Symbol::Var(v) => map
                    .get(v)
                    .cloned()
                    .unwrap_or_else(|| Poly::symbol(sym.clone())),
                Symbol::Const(_) => Poly::symbol(sym.clone()),
            };
            term = &term * &base.pow(k);
        }
        acc = acc + term;
    }
    acc
}

/// The antiderivative in `s` that vanishes at `s = 0`.
pub fn integrate(p: &Poly, s: &str) -> Poly {
    let sym = Symbol::Var(s.to_string());
    let mut acc = Poly::zero();
    for (m, c) in p.terms() {
        let k = m.exponent(&sym);
        let rest = without(m, &sym);
        let coeff = c / Rational::from_integer(BigInt::from(k + 1));
        acc = acc + &(&Poly::constant(coeff) * &rest) * &Poly::symbol(sym.clone()).pow(k + 1);
    }
    acc
}

/// The partial derivative with respect to a variable.
pub fn derivative(p: &Poly, x: &Symbol) -> Poly {
    let mut acc = Poly::zero();
    for (m, c) in p.terms() {
        let k = m.exponent(x);
        if k == 0 {
            continue;
        }
        let rest = without(m, x);
        let coeff = c * Rational::from_integer(BigInt::from(k));
        acc = acc + &(&Poly::constant(coeff) * &rest) * &Poly::symbol(x.clone()).pow(k - 1);
    }
    acc
}

/// The monomial without the symbol `x`, as a polynomial.
fn without(m: &Monomial, x: &Symbol) -> Poly {
    let mut out = Poly::one();
    for (sym, k) in m.factors() {
        if sym != x {
            out = &out * &Poly::symbol(sym.clone()).pow(k);
        }
    }
    out
}

/// Degree of `p` in the variable `s`.
pub fn degree_in(p: &Poly, s: &str) -> u32 {
    let sym = Symbol::Var(s.to_string());
    p.terms().map(|(m, _)| m.exponent(&sym)).max().unwrap_or(0)
}
