//! Translation of first-order real arithmetic (the `logic` AST) to SMT-LIB2.

use logic::ast::{CmpOp, Formula, Term};
use num_traits::{Signed, ToPrimitive};
use std::collections::BTreeSet;
use std::fmt::Write;

/// Constructs that cannot be sent to a real-arithmetic solver.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SmtLibError {
    #[error(
        "not first-order real arithmetic: {0} (expand definitions and eliminate modalities first)"
    )]
    NotArithmetic(String),
    #[error("unsupported exponent in `{0}`: only integer literal exponents are supported")]
    Exponent(String),
}

/// An SMT-LIB2 script that declares every free variable of `formula` as a real constant and asserts
/// `formula` (the caller passes the *negation* of a validity goal). Returns the script and the names.
///
/// Division is passed through as SMT-LIB `/`. In SMT-LIB, `x/0` is an unspecified (but fixed) total
/// function; a formula found *valid* is therefore valid for every interpretation of division by zero,
/// so passing division through never makes a validity verdict unsound.
pub fn to_smtlib_assertion(formula: &Formula) -> Result<(String, Vec<String>), SmtLibError> {
    let mut free = BTreeSet::new();
    collect_free(formula, &mut Vec::new(), &mut free)?;
    let mut out = String::new();
    for v in &free {
        let _ = writeln!(out, "(declare-const {} Real)", symbol(v));
    }
    let mut body = String::new();
    formula_to(&mut body, formula)?;
    let _ = writeln!(out, "(assert {body})");
    Ok((out, free.into_iter().collect()))
}

/// Quotes every symbol, so that dL names never clash with SMT-LIB keywords.
fn symbol(name: &str) -> String {
    format!("|{name}|")
}

fn collect_free(
    f: &Formula,
    bound: &mut Vec<String>,
    out: &mut BTreeSet<String>,
) -> Result<(), SmtLibError> {
    match f {
        Formula::True | Formula::False => Ok(()),
        Formula::Cmp(_, a, b) => {
            term_free(a, bound, out)?;
            term_free(b, bound, out)
        }
        Formula::Not(a) => collect_free(a, bound, out),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            collect_free(a, bound, out)?;
            collect_free(b, bound, out)
        }
        Formula::Forall(vs, body) | Formula::Exists(vs, body) => {
            let n = bound.len();
            bound.extend(vs.iter().cloned());
            let r = collect_free(body, bound, out);
            bound.truncate(n);
            r
        }
        other => Err(SmtLibError::NotArithmetic(format!("{other:?}"))),
    }
}

fn term_free(t: &Term, bound: &[String], out: &mut BTreeSet<String>) -> Result<(), SmtLibError> {
    match t {
        Term::Number(_) => Ok(()),
        Term::Var(v) => {
            if !bound.contains(v) {
                out.insert(v.clone());
            }
            Ok(())
        }
        // A constant symbol `A()` is an arithmetic constant like `A`.
        Term::FuncApp(name, args) if args.is_empty() => {
            if !bound.contains(name) {
                out.insert(name.clone());
            }
            Ok(())
        }
        Term::Neg(a) => term_free(a, bound, out),
        Term::Add(a, b) | Term::Sub(a, b) | Term::Mul(a, b) | Term::Div(a, b) | Term::Pow(a, b) => {
            term_free(a, bound, out)?;
            term_free(b, bound, out)
        }
        other => Err(SmtLibError::NotArithmetic(format!("{other:?}"))),
    }
}

fn formula_to(out: &mut String, f: &Formula) -> Result<(), SmtLibError> {
    match f {
        Formula::True => out.push_str("true"),
        Formula::False => out.push_str("false"),
        Formula::Cmp(op, a, b) => {
            let (neg, sym) = match op {
                CmpOp::Eq => (false, "="),
                CmpOp::Ne => (true, "="),
                CmpOp::Lt => (false, "<"),
                CmpOp::Le => (false, "<="),
                CmpOp::Gt => (false, ">"),
                CmpOp::Ge => (false, ">="),
            };
            if neg {
                out.push_str("(not ");
            }
            let _ = write!(out, "({sym} ");
            term_to(out, a)?;
            out.push(' ');
            term_to(out, b)?;
            out.push(')');
            if neg {
                out.push(')');
            }
        }
        Formula::Not(a) => {
            out.push_str("(not ");
            formula_to(out, a)?;
            out.push(')');
        }
        Formula::And(a, b) => binary(out, "and", a, b)?,
        Formula::Or(a, b) => binary(out, "or", a, b)?,
        Formula::Imply(a, b) => binary(out, "=>", a, b)?,
        Formula::Equiv(a, b) => binary(out, "=", a, b)?,
        Formula::Forall(vs, body) | Formula::Exists(vs, body) => {
            let q = if matches!(f, Formula::Forall(..)) {
                "forall"
            } else {
                "exists"
            };
            let _ = write!(out, "({q} (");
            for v in vs {
                let _ = write!(out, "({} Real)", symbol(v));
            }
            out.push_str(") ");
            formula_to(out, body)?;
            out.push(')');
        }
        other => return Err(SmtLibError::NotArithmetic(format!("{other:?}"))),
    }
    Ok(())
}

fn binary(out: &mut String, op: &str, a: &Formula, b: &Formula) -> Result<(), SmtLibError> {
    let _ = write!(out, "({op} ");
    formula_to(out, a)?;
    out.push(' ');
    formula_to(out, b)?;
    out.push(')');
    Ok(())
}

fn term_to(out: &mut String, t: &Term) -> Result<(), SmtLibError> {
    match t {
        Term::Number(r) => {
            // Exact: integers as `n.0`, fractions as `(/ n.0 d.0)`, negatives wrapped in `(- ..)`.
            let neg = r.is_negative();
            let a = r.abs();
            if neg {
                out.push_str("(- ");
            }
            if a.denom() == &num_bigint::BigInt::from(1) {
                let _ = write!(out, "{}.0", a.numer());
            } else {
                let _ = write!(out, "(/ {}.0 {}.0)", a.numer(), a.denom());
            }
            if neg {
                out.push(')');
            }
        }
        Term::Var(v) => out.push_str(&symbol(v)),
        Term::FuncApp(name, args) if args.is_empty() => out.push_str(&symbol(name)),
        Term::Neg(a) => {
            out.push_str("(- ");
            term_to(out, a)?;
            out.push(')');
        }
        Term::Add(a, b) => tbinary(out, "+", a, b)?,
        Term::Sub(a, b) => tbinary(out, "-", a, b)?,
        Term::Mul(a, b) => tbinary(out, "*", a, b)?,
        Term::Div(a, b) => tbinary(out, "/", a, b)?,
        Term::Pow(base, exp) => {
            let n = integer_exponent(exp).ok_or_else(|| SmtLibError::Exponent(format!("{t:?}")))?;
            if n == 0 {
                out.push_str("1.0");
            } else if n > 0 {
                power(out, base, n)?;
            } else {
                out.push_str("(/ 1.0 ");
                power(out, base, -n)?;
                out.push(')');
            }
        }
        other => return Err(SmtLibError::NotArithmetic(format!("{other:?}"))),
    }
    Ok(())
}

/// `b^n` as an explicit product, which every nonlinear arithmetic procedure understands.
fn power(out: &mut String, base: &Term, n: i64) -> Result<(), SmtLibError> {
    if n == 1 {
        return term_to(out, base);
    }
    out.push_str("(*");
    for _ in 0..n {
        out.push(' ');
        term_to(out, base)?;
    }
    out.push(')');
    Ok(())
}

/// The exponent as an integer, when it is an integer literal (possibly negated); bounded to keep
/// the expansion small.
fn integer_exponent(e: &Term) -> Option<i64> {
    let v = match e {
        Term::Number(r) if r.is_integer() => r.to_integer().to_i64()?,
        Term::Neg(inner) => -integer_exponent(inner)?,
        _ => return None,
    };
    (v.abs() <= 64).then_some(v)
}

fn tbinary(out: &mut String, op: &str, a: &Term, b: &Term) -> Result<(), SmtLibError> {
    let _ = write!(out, "({op} ");
    term_to(out, a)?;
    out.push(' ');
    term_to(out, b)?;
    out.push(')');
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use logic::Rational;
    use num_bigint::BigInt;

    fn num(n: i64, d: i64) -> Term {
        Term::Number(Rational::new(BigInt::from(n), BigInt::from(d)))
    }

    #[test]
    fn numbers_are_exact() {
        let mut s = String::new();
        term_to(&mut s, &num(-1, 10)).unwrap();
        assert_eq!(s, "(- (/ 1.0 10.0))");
    }

    #[test]
    fn bound_variables_are_not_declared() {
        let f = Formula::Forall(
            vec!["x".into()],
            Box::new(Formula::Cmp(CmpOp::Ge, Term::var("x"), Term::var("y"))),
        );
        let (script, free) = to_smtlib_assertion(&f).unwrap();
        assert_eq!(free, vec!["y".to_string()]);
        assert!(script.contains("(forall ((|x| Real))"), "{script}");
    }

    #[test]
    fn modalities_are_rejected() {
        let f = Formula::Box(
            Box::new(logic::Program::AssignAny("x".into())),
            Box::new(Formula::True),
        );
        assert!(to_smtlib_assertion(&f).is_err());
    }
}
