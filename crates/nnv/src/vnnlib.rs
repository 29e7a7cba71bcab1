//! VNN-LIB 1.0 reader: `(declare-const X_i Real)`, `(declare-const Y_j Real)` and `(assert F)`
//! where `F` is built from `and`, `or`, `not` and comparisons `<= >= < > =` of linear terms
//! (`+`, `-`, `*` by a constant, `/` by a constant, numbers, declared names). All assertions are
//! conjoined; the result is the unsafe set. Numbers are read exactly (decimals and exponents).

use crate::spec::{Atom, Formula, LinearAtom, LinearExpr, Rel, Spec, Var};
use crate::Rational;
use logic::Diagnostic;
use num_traits::{One, Zero};
use std::collections::HashMap;
use std::ops::Range;

#[derive(Debug)]
enum Sexp {
    Atom(String, Range<usize>),
    List(Vec<Sexp>, Range<usize>),
}

impl Sexp {
    fn span(&self) -> Range<usize> {
        match self {
            Sexp::Atom(_, s) | Sexp::List(_, s) => s.clone(),
        }
    }
}

struct Reader<'a> {
    file: &'a str,
    src: &'a str,
}

/// The deepest nesting of parentheses a VNN-LIB file may have.
pub const MAX_NESTING: usize = 1_000;

impl Reader<'_> {
    fn err(&self, span: Range<usize>, msg: impl Into<String>) -> Diagnostic {
        Diagnostic::new(self.file, self.src, span, msg)
    }

    fn tokens(&self) -> Result<Vec<Sexp>, Diagnostic> {
        let bytes = self.src.as_bytes();
        let mut stack: Vec<(Vec<Sexp>, usize)> = vec![(Vec::new(), 0)];
        let mut i = 0;
        while i < bytes.len() {
            let c = bytes[i];
            match c {
                b';' => {
                    while i < bytes.len() && bytes[i] != b'\n' {
                        i += 1;
                    }
                }
                b'(' => {
                    // The formula reader recurses over the nesting: bound it (VNN-COMP files
                    // nest a few levels; 10,000 nested `(and` used to overflow the stack).
                    if stack.len() > MAX_NESTING {
                        return Err(self.err(
                            i..i + 1,
                            format!("more than {MAX_NESTING} nested parentheses"),
                        ));
                    }
                    stack.push((Vec::new(), i));
                    i += 1;
                }
                b')' => {
                    if stack.len() == 1 {
                        return Err(self.err(i..i + 1, "unbalanced `)`"));
                    }
                    let (items, start) = stack.pop().expect("non-empty");
                    stack
                        .last_mut()
                        .expect("root")
                        .0
                        .push(Sexp::List(items, start..i + 1));
                    i += 1;
                }
                c if c.is_ascii_whitespace() => i += 1,
                _ => {
                    let start = i;
                    while i < bytes.len()
                        && !bytes[i].is_ascii_whitespace()
                        && !matches!(bytes[i], b'(' | b')' | b';')
                    {
                        i += 1;
                    }
                    stack
                        .last_mut()
                        .expect("root")
                        .0
                        .push(Sexp::Atom(self.src[start..i].to_string(), start..i));
                }
            }
        }
        if stack.len() > 1 {
            let start = stack.last().expect("open").1;
            return Err(self.err(start..start + 1, "unclosed `(`"));
        }
        Ok(stack.pop().expect("root").0)
    }
}

/// Parses an exact decimal number such as `-0.25`, `3`, `1.5e-3`, `+2E4`
/// ([`logic::decimal::parse_signed`]: at most `f64::MAX` in magnitude, so that no bound becomes
/// infinite on its way into a float).
pub fn parse_number(s: &str) -> Result<Rational, logic::decimal::DecimalError> {
    logic::decimal::parse_signed(s)
}

/// Parses a VNN-LIB file's text. `n_inputs`/`n_outputs`, when given, must match the declared
/// variables (the network's dimensions).
pub fn parse(file: &str, src: &str) -> Result<Spec, Diagnostic> {
    let rd = Reader { file, src };
    let top = rd.tokens()?;
    let mut vars: HashMap<String, Var> = HashMap::new();
    let mut n_in = 0usize;
    let mut n_out = 0usize;
    let mut asserts = Vec::new();
    for s in &top {
        let Sexp::List(items, span) = s else {
            return Err(rd.err(s.span(), "expected a command `( ... )`"));
        };
        let head = match items.first() {
            Some(Sexp::Atom(h, _)) => h.as_str(),
            _ => return Err(rd.err(span.clone(), "expected a command name")),
        };
        match head {
            "declare-const" => {
                let (name, nspan) = match items.get(1) {
                    Some(Sexp::Atom(n, sp)) => (n.clone(), sp.clone()),
                    _ => return Err(rd.err(span.clone(), "expected a variable name")),
                };
                match items.get(2) {
                    Some(Sexp::Atom(t, _)) if t == "Real" => {}
                    _ => return Err(rd.err(span.clone(), "only `Real` constants are supported")),
                }
                if items.len() != 3 {
                    return Err(rd.err(span.clone(), "`declare-const` takes a name and a sort"));
                }
                let var = name
                    .strip_prefix("X_")
                    .and_then(|i| i.parse().ok())
                    .map(Var::Input)
                    .or_else(|| {
                        name.strip_prefix("Y_")
                            .and_then(|j| j.parse().ok())
                            .map(Var::Output)
                    })
                    .ok_or_else(|| {
                        rd.err(
                            nspan.clone(),
                            format!("variable `{name}` is not of the form X_i or Y_j"),
                        )
                    })?;
                if vars.insert(name.clone(), var).is_some() {
                    return Err(rd.err(nspan, format!("`{name}` is declared twice")));
                }
                match var {
                    Var::Input(i) => n_in = n_in.max(i + 1),
                    Var::Output(j) => n_out = n_out.max(j + 1),
                }
            }
            "assert" => {
                if items.len() != 2 {
                    return Err(rd.err(span.clone(), "`assert` takes one formula"));
                }
                asserts.push(formula(&rd, &vars, &items[1])?);
            }
            "vnnlib-version" | "set-info" | "set-logic" => {}
            other => {
                return Err(rd.err(
                    items[0].span(),
                    format!("unsupported command `{other}` (VNN-LIB 1.0: declare-const, assert)"),
                ))
            }
        }
    }
    // Every index below the maximum must be declared (VNN-LIB numbers them densely).
    for i in 0..n_in {
        if !vars.values().any(|v| *v == Var::Input(i)) {
            return Err(rd.err(
                0..0,
                format!("X_{i} is not declared although X_{} is", n_in - 1),
            ));
        }
    }
    for j in 0..n_out {
        if !vars.values().any(|v| *v == Var::Output(j)) {
            return Err(rd.err(
                0..0,
                format!("Y_{j} is not declared although Y_{} is", n_out - 1),
            ));
        }
    }
    Ok(Spec {
        n_inputs: n_in,
        n_outputs: n_out,
        unsafe_set: Formula::And(asserts),
    })
}

fn formula(rd: &Reader, vars: &HashMap<String, Var>, s: &Sexp) -> Result<Formula, Diagnostic> {
    let Sexp::List(items, span) = s else {
        return match s {
            Sexp::Atom(a, _) if a == "true" => Ok(Formula::True),
            Sexp::Atom(a, _) if a == "false" => Ok(Formula::False),
            _ => Err(rd.err(s.span(), "expected a formula")),
        };
    };
    let head = match items.first() {
        Some(Sexp::Atom(h, _)) => h.as_str(),
        _ => return Err(rd.err(span.clone(), "expected an operator")),
    };
    let args = &items[1..];
    let sub = |v: &[Sexp]| -> Result<Vec<Formula>, Diagnostic> {
        v.iter().map(|a| formula(rd, vars, a)).collect()
    };
    match head {
        "and" => Ok(Formula::And(sub(args)?)),
        "or" => Ok(Formula::Or(sub(args)?)),
        "not" if args.len() == 1 => Ok(Formula::Not(Box::new(formula(rd, vars, &args[0])?))),
        "<=" | ">=" | "<" | ">" | "=" => {
            if args.len() < 2 {
                return Err(rd.err(
                    span.clone(),
                    format!("`{head}` needs at least two arguments"),
                ));
            }
            let terms: Vec<LinearExpr> = args
                .iter()
                .map(|a| term(rd, vars, a))
                .collect::<Result<_, _>>()?;
            // Chains `(<= a b c)` mean a <= b and b <= c.
            let mut atoms = Vec::new();
            for pair in terms.windows(2) {
                let (a, b) = (&pair[0], &pair[1]);
                let a_minus_b = a.clone().plus(&b.clone().negated());
                let b_minus_a = a_minus_b.clone().negated();
                let mk = |expr, rel| Formula::Atom(Atom::Linear(LinearAtom { expr, rel }));
                match head {
                    "<=" => atoms.push(mk(a_minus_b, Rel::Le)),
                    "<" => atoms.push(mk(a_minus_b, Rel::Lt)),
                    ">=" => atoms.push(mk(b_minus_a, Rel::Le)),
                    ">" => atoms.push(mk(b_minus_a, Rel::Lt)),
                    _ => {
                        atoms.push(mk(a_minus_b, Rel::Le));
                        atoms.push(mk(b_minus_a, Rel::Le));
                    }
                }
            }
            Ok(if atoms.len() == 1 {
                atoms.pop().expect("one")
            } else {
                Formula::And(atoms)
            })
        }
        _ => Err(rd.err(
            items[0].span(),
            format!("unsupported formula operator `{head}`"),
        )),
    }
}

fn term(rd: &Reader, vars: &HashMap<String, Var>, s: &Sexp) -> Result<LinearExpr, Diagnostic> {
    match s {
        Sexp::Atom(a, span) => {
            if let Some(v) = vars.get(a) {
                return Ok(LinearExpr::var(*v));
            }
            parse_number(a).map(LinearExpr::constant).map_err(|e| {
                let why = match e {
                    logic::decimal::DecimalError::Malformed => {
                        format!("unknown name or malformed number `{a}`")
                    }
                    out_of_range => format!("`{a}`: {out_of_range}"),
                };
                rd.err(span.clone(), why)
            })
        }
        Sexp::List(items, span) => {
            let head = match items.first() {
                Some(Sexp::Atom(h, _)) => h.as_str(),
                _ => return Err(rd.err(span.clone(), "expected an arithmetic operator")),
            };
            let args: Vec<LinearExpr> = items[1..]
                .iter()
                .map(|a| term(rd, vars, a))
                .collect::<Result<_, _>>()?;
            match head {
                "+" => Ok(args
                    .iter()
                    .fold(LinearExpr::default(), |acc, t| acc.plus(t))),
                "-" if args.len() == 1 => Ok(args[0].clone().negated()),
                "-" if !args.is_empty() => Ok(args[1..]
                    .iter()
                    .fold(args[0].clone(), |acc, t| acc.plus(&t.clone().negated()))),
                "*" => {
                    let mut acc = LinearExpr::constant(Rational::one());
                    for t in &args {
                        acc = if let Some(k) = t.as_constant() {
                            acc.scale(k)
                        } else if let Some(k) = acc.as_constant().cloned() {
                            t.clone().scale(&k)
                        } else {
                            return Err(
                                rd.err(span.clone(), "product of two variables is not linear")
                            );
                        };
                    }
                    Ok(acc)
                }
                "/" if args.len() == 2 => match args[1].as_constant() {
                    Some(k) if !k.is_zero() => Ok(args[0].clone().scale(&k.recip())),
                    Some(_) => Err(rd.err(span.clone(), "division by zero")),
                    None => Err(rd.err(span.clone(), "division by a variable is not linear")),
                },
                _ => Err(rd.err(
                    items[0].span(),
                    format!("unsupported term operator `{head}`"),
                )),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(s: &str) -> Rational {
        s.parse().unwrap()
    }

    #[test]
    fn numbers_are_exact() {
        assert_eq!(parse_number("-0.25"), Ok(q("-1/4")));
        assert_eq!(parse_number("1.5e-3"), Ok(q("3/2000")));
        assert_eq!(parse_number("+2E2"), Ok(q("200")));
        assert_eq!(parse_number("0.1"), Ok(q("1/10")));
        assert_eq!(parse_number(".5"), Ok(q("1/2")));
        assert!(parse_number("1e").is_err());
        assert!(parse_number("x1").is_err());
        assert!(parse_number("-").is_err());
    }

    #[test]
    fn parses_boxes_and_output_dnf() {
        let src = "; comment\n(declare-const X_0 Real)\n(declare-const X_1 Real)\n(declare-const Y_0 Real)\n\
                   (declare-const Y_1 Real)\n(assert (<= X_0 0.5))\n(assert (>= X_0 -0.5))\n\
                   (assert (<= X_1 1))(assert (>= X_1 0))\n\
                   (assert (or (and (<= Y_0 Y_1)) (and (>= (+ Y_0 (* 2 Y_1)) 3))))";
        let spec = parse("t.vnnlib", src).unwrap();
        assert_eq!((spec.n_inputs, spec.n_outputs), (2, 2));
        let d = spec.disjuncts(100).unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].input_atoms.len(), 4);
        assert_eq!(d[0].output_atoms.len(), 1);
        let x = [q("0"), q("1/2")];
        assert!(spec.unsafe_set.eval(&x, &[q("1"), q("2")]));
        assert!(spec.unsafe_set.eval(&x, &[q("1"), q("1")])); // 1 + 2 >= 3
        assert!(!spec.unsafe_set.eval(&x, &[q("2"), q("1/4")]));
        assert!(!spec.unsafe_set.eval(&[q("1"), q("0")], &[q("0"), q("1")])); // X_0 out of box
    }

    #[test]
    fn errors_are_located() {
        let e = parse(
            "p.vnnlib",
            "(declare-const X_0 Real)\n(assert (<= X_0 foo))",
        )
        .unwrap_err();
        assert_eq!(e.line_col(), (2, 17));
        assert!(e.message.contains("foo"), "{}", e.message);
        let e = parse("p.vnnlib", "(declare-const Z Real)").unwrap_err();
        assert!(e.message.contains("X_i or Y_j"));
        let e = parse("p.vnnlib", "(assert (<= 1 2)").unwrap_err();
        assert!(e.message.contains("unclosed"));
        let e = parse(
            "p.vnnlib",
            "(declare-const X_0 Real)(assert (<= (* X_0 X_0) 1))",
        )
        .unwrap_err();
        assert!(e.message.contains("not linear"));
        let e = parse("p.vnnlib", "(declare-const X_1 Real)").unwrap_err();
        assert!(e.message.contains("X_0 is not declared"));
    }

    #[test]
    fn negation_and_strictness() {
        let spec = parse(
            "n.vnnlib",
            "(declare-const X_0 Real)(declare-const Y_0 Real)(assert (not (< Y_0 1)))(assert (= X_0 0))",
        )
        .unwrap();
        assert!(spec.unsafe_set.eval(&[q("0")], &[q("1")]));
        assert!(!spec.unsafe_set.eval(&[q("0")], &[q("99/100")]));
        assert!(!spec.unsafe_set.eval(&[q("1/2")], &[q("2")]));
        let d = spec.disjuncts(10).unwrap();
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].input_atoms.len(), 2); // X_0 <= 0 and X_0 >= 0
    }
}
