//! Values in Z3 models, parsed exactly.

use logic::Rational;
use num_bigint::BigInt;
use num_traits::{One, Zero};
use std::str::FromStr;

/// A model value: an exact rational, or an irrational algebraic number that Z3 printed as a
/// `root-obj` (kept as text with a decimal approximation; never used to claim a verdict).
#[derive(Clone, Debug, PartialEq)]
pub enum ModelValue {
    Rational(Rational),
    Algebraic { text: String, approx: f64 },
}

impl ModelValue {
    /// A floating-point view, for display only.
    pub fn approx_f64(&self) -> f64 {
        match self {
            ModelValue::Rational(r) => {
                use num_traits::ToPrimitive;
                r.to_f64().unwrap_or(f64::NAN)
            }
            ModelValue::Algebraic { approx, .. } => *approx,
        }
    }
}

impl std::fmt::Display for ModelValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ModelValue::Rational(r) => {
                if r.is_integer() {
                    write!(f, "{}", r.numer())
                } else {
                    write!(f, "{}/{}", r.numer(), r.denom())
                }
            }
            ModelValue::Algebraic { approx, .. } => write!(f, "~{approx}"),
        }
    }
}

enum Sexp {
    Atom(String),
    List(Vec<Sexp>),
}

fn parse_sexp(tokens: &[String], pos: &mut usize) -> Option<Sexp> {
    let tok = tokens.get(*pos)?;
    *pos += 1;
    if tok == "(" {
        let mut items = Vec::new();
        loop {
            if tokens.get(*pos)? == ")" {
                *pos += 1;
                return Some(Sexp::List(items));
            }
            items.push(parse_sexp(tokens, pos)?);
        }
    } else if tok == ")" {
        None
    } else {
        Some(Sexp::Atom(tok.clone()))
    }
}

fn tokenize(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for c in s.chars() {
        if c == '(' || c == ')' || c.is_whitespace() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            if !c.is_whitespace() {
                out.push(c.to_string());
            }
        } else {
            cur.push(c);
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// An SMT-LIB decimal (`12`, `12.0`, `0.125`) as an exact rational.
fn decimal(s: &str) -> Option<Rational> {
    let (int, frac) = s.split_once('.').unwrap_or((s, ""));
    if int.is_empty() || !int.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    if !frac.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let digits = format!("{int}{frac}");
    let num = BigInt::from_str(&digits).ok()?;
    let den = num_traits::pow(BigInt::from(10), frac.len());
    Some(Rational::new(num, den))
}

fn eval(e: &Sexp) -> Option<Rational> {
    match e {
        Sexp::Atom(a) => decimal(a),
        Sexp::List(items) => {
            let (head, args) = items.split_first()?;
            let Sexp::Atom(op) = head else { return None };
            let vals: Option<Vec<Rational>> = args.iter().map(eval).collect();
            let vals = vals?;
            match (op.as_str(), vals.as_slice()) {
                ("-", [a]) => Some(-a.clone()),
                ("-", [a, rest @ ..]) => Some(rest.iter().fold(a.clone(), |acc, x| acc - x)),
                ("+", _) => Some(vals.iter().fold(Rational::zero(), |acc, x| acc + x)),
                ("*", _) => Some(vals.iter().fold(Rational::one(), |acc, x| acc * x)),
                ("/", [a, b]) if !b.is_zero() => Some(a / b),
                _ => None,
            }
        }
    }
}

/// Parses a value as Z3 prints it (`5.0`, `(- 5.0)`, `(/ 1.0 3.0)`, `(root-obj ...)`).
/// `approx` is Z3's own decimal approximation, used only for algebraic numbers.
pub fn parse_z3_value(text: &str, approx: f64) -> Option<ModelValue> {
    let tokens = tokenize(text.trim());
    let mut pos = 0;
    let sexp = parse_sexp(&tokens, &mut pos)?;
    if pos != tokens.len() {
        return None;
    }
    if let Some(r) = eval(&sexp) {
        return Some(ModelValue::Rational(r));
    }
    if text.contains("root-obj") {
        return Some(ModelValue::Algebraic {
            text: text.trim().to_string(),
            approx,
        });
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rat(n: i64, d: i64) -> ModelValue {
        ModelValue::Rational(Rational::new(BigInt::from(n), BigInt::from(d)))
    }

    #[test]
    fn parses_z3_numerals() {
        assert_eq!(parse_z3_value("5.0", 0.0), Some(rat(5, 1)));
        assert_eq!(parse_z3_value("(- 5.0)", 0.0), Some(rat(-5, 1)));
        assert_eq!(parse_z3_value("(/ 1.0 3.0)", 0.0), Some(rat(1, 3)));
        assert_eq!(parse_z3_value("(- (/ 7.0 2.0))", 0.0), Some(rat(-7, 2)));
        assert_eq!(parse_z3_value("0.125", 0.0), Some(rat(1, 8)));
        assert!(matches!(
            parse_z3_value("(root-obj (+ (^ x 2) (- 2)) 2)", 1.41),
            Some(ModelValue::Algebraic { .. })
        ));
        assert_eq!(parse_z3_value("(/ 1.0 0.0)", 0.0), None);
        assert_eq!(parse_z3_value("abc", 0.0), None);
    }
}
