//! Translation of first-order real arithmetic (the `logic` AST) to SMT-LIB2.
//!
//! Names: every arithmetic symbol becomes the SMT-LIB constant named by its
//! [`logic::symbols::Symbol::key`], quoted: the variable `x` is `|x|` and the nullary function
//! symbol `x()` is `|x()|`. They are different symbols in dL, so they must be different here: a
//! quantifier over `x` binds `|x|` only and can never capture the constant `x()`.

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
    #[error("not supported: `{0}` uses an interpreted function without a decision procedure here (dlguard decides kyx.math's abs, min and max; exp, sin, cos, sqrt and other interpretations are refused)")]
    Unsupported(String),
}

/// An SMT-LIB2 script that declares every free arithmetic symbol of `formula` as a real constant
/// and asserts `formula` (the caller passes the *negation* of a validity goal). Returns the script
/// and the declared symbols' keys (`x`, `A()`; see the module comment).
///
/// Division is passed through as SMT-LIB `/`. In SMT-LIB, `x/0` is an unspecified (but fixed) total
/// function; a formula found *valid* is therefore valid for every interpretation of division by zero,
/// so passing division through never makes a validity verdict unsound.
pub fn to_smtlib_assertion(formula: &Formula) -> Result<(String, Vec<String>), SmtLibError> {
    // The body first: it rejects anything that is not real arithmetic.
    let mut body = String::new();
    formula_to(&mut body, formula)?;
    // Free variables and every nullary constant (constants are never bound), by key.
    let mut free: BTreeSet<String> = logic::symbols::free_vars(formula).names;
    let mut syms = BTreeSet::new();
    logic::symbols::formula_symbols(formula, &mut syms);
    free.extend(syms.iter().filter_map(|s| match s {
        logic::symbols::Symbol::Func(_, 0) => s.key(),
        _ => None,
    }));
    let mut out = String::new();
    for v in &free {
        let _ = writeln!(out, "(declare-const {} Real)", symbol(v));
    }
    let _ = writeln!(out, "(assert {body})");
    Ok((out, free.into_iter().collect()))
}

/// Quotes every symbol key, so that dL names never clash with SMT-LIB keywords (a key has no `|`
/// or `\\`: identifiers are letters, digits and `_`, and a nullary key adds `()`).
fn symbol(key: &str) -> String {
    format!("|{key}|")
}

/// The key of a term that is a single arithmetic symbol.
fn key_of(t: &Term) -> Option<String> {
    logic::symbols::arith_symbol(t).and_then(|s| s.key())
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
        other => {
            return Err(SmtLibError::NotArithmetic(logic::printer::print_formula(
                other,
            )))
        }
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
        Term::Var(_) | Term::FuncApp(..) if key_of(t).is_some() => {
            out.push_str(&symbol(&key_of(t).expect("checked")))
        }
        // The library's `abs`, `min` and `max` by their case definitions (the `kyx.math`
        // interpretations `x < 0 ? -x : x`, `x < y ? x : y`, `x < y ? y : x`); any other
        // interpreted symbol is refused, never sent as an uninterpreted one.
        Term::FuncApp(f, args) if logic::symbols::interpreted(f).is_some() => {
            let Some((a, b, x, y)) = logic::symbols::interpreted_case(f, args) else {
                return Err(SmtLibError::Unsupported(logic::printer::print_term(t)));
            };
            out.push_str("(ite (< ");
            term_to(out, &a)?;
            out.push(' ');
            term_to(out, &b)?;
            out.push_str(") ");
            term_to(out, &x)?;
            out.push(' ');
            term_to(out, &y)?;
            out.push(')');
        }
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
            let n = integer_exponent(exp)
                .ok_or_else(|| SmtLibError::Exponent(logic::printer::print_term(t)))?;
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
        other => {
            return Err(SmtLibError::NotArithmetic(logic::printer::print_term(
                other,
            )))
        }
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
    fn constants_and_variables_of_one_name_are_different_smt_symbols() {
        // `\forall x (x() = x)` must not read as `\forall x (x = x)`.
        let f = Formula::Forall(
            vec!["x".into()],
            Box::new(Formula::Cmp(
                CmpOp::Eq,
                Term::FuncApp("x".into(), vec![]),
                Term::var("x"),
            )),
        );
        let (script, free) = to_smtlib_assertion(&f).unwrap();
        assert_eq!(free, vec!["x()".to_string()]);
        assert!(script.contains("(declare-const |x()| Real)"), "{script}");
        assert!(script.contains("(= |x()| |x|)"), "{script}");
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
