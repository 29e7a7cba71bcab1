//! A compact infix rendering of terms for error messages (not the archive printer: it does not
//! promise that the output parses back to the same tree, only that it reads correctly).

use crate::ast::{Rational, Term};
use num_traits::Signed;

/// Renders a term with the usual precedences, parenthesising only where needed.
pub fn show_term(t: &Term) -> String {
    let mut s = String::new();
    write_term(t, 0, &mut s);
    s
}

/// Renders an exact rational: an integer, a finite decimal, or `(p/q)`.
pub fn show_rational(r: &Rational) -> String {
    let t = crate::decimal::exact_text(r);
    if t.contains('/') {
        format!("({t})")
    } else {
        t
    }
}

fn prec(t: &Term) -> u8 {
    match t {
        Term::Add(..) | Term::Sub(..) => 1,
        Term::Mul(..) | Term::Div(..) => 2,
        Term::Neg(_) => 3,
        Term::Pow(..) => 4,
        Term::Number(r) if r.is_negative() => 3,
        _ => 5,
    }
}

fn write_term(t: &Term, min: u8, out: &mut String) {
    let p = prec(t);
    let paren = p < min;
    if paren {
        out.push('(');
    }
    match t {
        Term::Number(r) => out.push_str(&show_rational(r)),
        Term::Var(x) => out.push_str(x),
        Term::DiffSymbol(x) => {
            out.push_str(x);
            out.push('\'');
        }
        Term::FuncApp(f, args) => {
            out.push_str(f);
            out.push('(');
            for (i, a) in args.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                write_term(a, 0, out);
            }
            out.push(')');
        }
        Term::Dot(None) => out.push('.'),
        Term::Dot(Some(n)) => out.push_str(&format!("._{n}")),
        Term::Neg(a) => {
            out.push('-');
            write_term(a, 3, out);
        }
        Term::Add(a, b) => binary(a, " + ", b, 1, out),
        Term::Sub(a, b) => binary(a, " - ", b, 1, out),
        Term::Mul(a, b) => binary(a, "*", b, 2, out),
        Term::Div(a, b) => binary(a, "/", b, 2, out),
        Term::Pow(a, b) => {
            write_term(a, 5, out);
            out.push('^');
            write_term(b, 4, out);
        }
        Term::Differential(a) => {
            out.push('(');
            write_term(a, 0, out);
            out.push_str(")'");
        }
        Term::Pair(a, b) => {
            out.push('(');
            write_term(a, 0, out);
            out.push_str(", ");
            write_term(b, 0, out);
            out.push(')');
        }
    }
    if paren {
        out.push(')');
    }
}

/// Left-associative binary operator: the right operand needs strictly higher precedence.
fn binary(a: &Term, op: &str, b: &Term, p: u8, out: &mut String) {
    write_term(a, p, out);
    out.push_str(op);
    write_term(b, p + 1, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: &str) -> Box<Term> {
        Box::new(Term::var(x))
    }

    #[test]
    fn parenthesises_by_precedence() {
        let t = Term::Mul(Box::new(Term::Add(v("a"), v("b"))), v("c"));
        assert_eq!(show_term(&t), "(a + b)*c");
        let t = Term::Sub(v("a"), Box::new(Term::Sub(v("b"), v("c"))));
        assert_eq!(show_term(&t), "a - (b - c)");
        let t = Term::Pow(v("x"), Box::new(Term::Pow(v("y"), Box::new(Term::int(2)))));
        assert_eq!(show_term(&t), "x^y^2");
    }

    #[test]
    fn rationals() {
        let r = |n: i64, d: i64| Rational::new(n.into(), d.into());
        assert_eq!(show_rational(&r(1, 10)), "0.1");
        assert_eq!(show_rational(&r(-5, 4)), "-1.25");
        assert_eq!(show_rational(&r(1, 3)), "(1/3)");
        assert_eq!(show_rational(&r(7, 1)), "7");
    }
}
