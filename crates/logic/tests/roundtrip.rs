//! Round trip: random trees -> print -> parse gives the same tree; and the parser never panics
//! on random bytes or random token soups.
//!
//! The generator produces the trees the parser can produce: numbers are non-negative decimals,
//! or negative ones (the `(-5)` literal); `1/3` never comes out of the parser as a literal.

use logic::ast::{Annotation, CmpOp, Formula, OdeSystem, Program, Rational, Term};
use logic::printer::{print_formula, print_program, print_term};
use logic::{parse_archive, parse_formula, parse_program, parse_term};
use num_bigint::BigInt;
use proptest::prelude::*;

const NAMES: &[&str] = &["x", "y", "v", "x_1", "x_", "ab2", "t__3", "A"];

fn name() -> impl Strategy<Value = String> {
    prop::sample::select(NAMES).prop_map(str::to_string)
}

fn number() -> impl Strategy<Value = Rational> {
    (-1000i64..1000, 0u32..4)
        .prop_map(|(n, k)| Rational::new(BigInt::from(n), BigInt::from(10).pow(k)))
}

fn term() -> impl Strategy<Value = Term> {
    let leaf = prop_oneof![
        number().prop_map(Term::Number),
        name().prop_map(Term::Var),
        name().prop_map(Term::DiffSymbol),
        name().prop_map(|f| Term::FuncApp(f, vec![])),
        prop_oneof![Just(None), (0u32..3).prop_map(Some)].prop_map(Term::Dot),
    ];
    leaf.prop_recursive(5, 40, 3, |inner| {
        let b = |t: Term| Box::new(t);
        prop_oneof![
            inner.clone().prop_map(move |t| Term::Neg(b(t))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Term::Add(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Term::Sub(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Term::Mul(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Term::Div(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Term::Pow(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Term::Pair(b(x), b(y))),
            inner.clone().prop_map(move |t| Term::Differential(b(t))),
            (name(), prop::collection::vec(inner, 1..3)).prop_map(|(f, a)| Term::FuncApp(f, a)),
        ]
    })
}

fn cmp_op() -> impl Strategy<Value = CmpOp> {
    prop::sample::select(vec![
        CmpOp::Eq,
        CmpOp::Ne,
        CmpOp::Lt,
        CmpOp::Le,
        CmpOp::Gt,
        CmpOp::Ge,
    ])
}

fn annotations(f: BoxedStrategy<Formula>) -> impl Strategy<Value = Vec<Annotation>> {
    prop::collection::vec(
        prop_oneof![
            prop::collection::vec(f.clone(), 1..3).prop_map(Annotation::Invariant),
            prop::collection::vec(f, 1..2).prop_map(Annotation::Variant),
        ],
        0..2,
    )
}

/// Formulas and programs are mutually recursive; both are built from a depth budget.
fn formula_at(depth: u32) -> BoxedStrategy<Formula> {
    let leaf = prop_oneof![
        Just(Formula::True),
        Just(Formula::False),
        (cmp_op(), term(), term()).prop_map(|(o, a, b)| Formula::Cmp(o, a, b)),
        (
            name(),
            prop::option::of(prop::collection::vec(term(), 0..3))
        )
            .prop_map(|(p, a)| Formula::Pred(p, a)),
    ]
    .boxed();
    if depth == 0 {
        return leaf;
    }
    let f = formula_at(depth - 1);
    let p = program_at(depth - 1);
    let b = |x: Formula| Box::new(x);
    prop_oneof![
        3 => leaf,
        1 => f.clone().prop_map(move |x| Formula::Not(b(x))),
        1 => (f.clone(), f.clone()).prop_map(move |(x, y)| Formula::And(b(x), b(y))),
        1 => (f.clone(), f.clone()).prop_map(move |(x, y)| Formula::Or(b(x), b(y))),
        1 => (f.clone(), f.clone()).prop_map(move |(x, y)| Formula::Imply(b(x), b(y))),
        1 => (f.clone(), f.clone()).prop_map(move |(x, y)| Formula::Equiv(b(x), b(y))),
        1 => (prop::collection::vec(name(), 1..3), f.clone())
            .prop_map(move |(v, x)| Formula::Forall(v, b(x))),
        1 => (prop::collection::vec(name(), 1..3), f.clone())
            .prop_map(move |(v, x)| Formula::Exists(v, b(x))),
        1 => (p.clone(), f.clone()).prop_map(move |(q, x)| Formula::Box(Box::new(q), b(x))),
        1 => (p.clone(), f.clone()).prop_map(move |(q, x)| Formula::Diamond(Box::new(q), b(x))),
        1 => (p.clone(), p.clone())
            .prop_map(|(q, r)| Formula::Refines(Box::new(q), Box::new(r))),
        1 => (p.clone(), p).prop_map(|(q, r)| Formula::ProgEq(Box::new(q), Box::new(r))),
        1 => f.prop_map(move |x| Formula::Differential(b(x))),
    ]
    .boxed()
}

fn program_at(depth: u32) -> BoxedStrategy<Program> {
    let f = if depth == 0 {
        formula_at(0)
    } else {
        formula_at(depth - 1)
    };
    let ode = (
        prop::collection::vec((name(), term()), 1..3),
        prop::option::of(f.clone()),
        annotations(f.clone()),
    )
        .prop_map(|(mut equations, domain, annotations)| {
            // One equation per variable (the parser rejects `{x'=1, x'=2}`).
            let mut seen = std::collections::BTreeSet::new();
            equations.retain(|(x, _)| seen.insert(x.clone()));
            Program::Ode(OdeSystem {
                equations,
                domain,
                annotations,
            })
        });
    let leaf = prop_oneof![
        (name(), term()).prop_map(|(x, e)| Program::Assign(x, e)),
        name().prop_map(Program::AssignAny),
        f.clone().prop_map(Program::Test),
        name().prop_map(Program::Const),
        ode,
    ]
    .boxed();
    if depth == 0 {
        return leaf;
    }
    let p = program_at(depth - 1);
    let b = |x: Program| Box::new(x);
    prop_oneof![
        2 => leaf,
        1 => (p.clone(), p.clone()).prop_map(move |(x, y)| Program::Choice(b(x), b(y))),
        1 => (p.clone(), p.clone()).prop_map(move |(x, y)| Program::Seq(b(x), b(y))),
        1 => (p.clone(), annotations(f.clone())).prop_map(move |(x, a)| Program::Loop(b(x), a)),
        1 => (f, p.clone(), prop::option::of(p))
            .prop_map(move |(q, x, y)| Program::If(q, b(x), y.map(b))),
    ]
    .boxed()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn term_roundtrip(t in term()) {
        let s = print_term(&t);
        let back = parse_term(&s).map_err(|e| TestCaseError::fail(format!("{s}\n{}", e.render())))?;
        prop_assert_eq!(back, t, "printed: {}", s);
    }

    #[test]
    fn formula_roundtrip(f in formula_at(3)) {
        let s = print_formula(&f);
        let back = parse_formula(&s).map_err(|e| TestCaseError::fail(format!("{s}\n{}", e.render())))?;
        prop_assert_eq!(back, f, "printed: {}", s);
    }

    #[test]
    fn program_roundtrip(p in program_at(3)) {
        let s = print_program(&p);
        let back = parse_program(&s).map_err(|e| TestCaseError::fail(format!("{s}\n{}", e.render())))?;
        prop_assert_eq!(back, p, "printed: {}", s);
    }

    #[test]
    fn json_roundtrip_is_exact_and_numbers_are_text(f in formula_at(3)) {
        // `parse --json` writes the AST with serde; numbers are exact text (`"1/3"`), never a
        // big integer's limb arrays, and read back to the same tree.
        let json = serde_json::to_value(&f).unwrap();
        let mut numbers = Vec::new();
        collect_numbers(&json, &mut numbers);
        for n in &numbers {
            let text = n.as_str();
            prop_assert!(text.is_some(), "number not a string: {}", n);
            prop_assert!(logic::decimal::parse_exact_text(text.unwrap()).is_ok(), "{}", n);
        }
        let back: Formula = serde_json::from_value(json).unwrap();
        prop_assert_eq!(back, f);
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let s = String::from_utf8_lossy(&bytes);
        let _ = parse_formula(&s);
        let _ = parse_archive("fuzz.kyx", &s);
        let _ = logic::archive::parse_archive_legacy("fuzz.kyx", &s);
    }

    #[test]
    fn token_soup_never_panics(toks in prop::collection::vec(prop::sample::select(SOUP), 0..60)) {
        let s = toks.join(" ");
        let _ = parse_formula(&s);
        let _ = parse_program(&s);
        let _ = parse_term(&s);
        // Errors must point inside the input.
        if let Err(e) = parse_archive("soup.kyx", &s) {
            prop_assert!(e.span.end <= s.len());
        }
        if let Err(e) = logic::archive::parse_archive_legacy("soup.kyx", &s) {
            prop_assert!(e.span.end <= s.len());
        }
    }
}

const SOUP: &[&str] = &[
    "x",
    "y",
    "f",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ";",
    ".",
    ":",
    "'",
    "?",
    "*",
    "/",
    "^",
    "+",
    "-",
    "++",
    ":=",
    "::=",
    "=",
    "==",
    "!=",
    "<",
    "<=",
    ">",
    ">=",
    "!",
    "&",
    "|",
    "->",
    "<-",
    "<->",
    "<<",
    ">>",
    "@invariant",
    "true",
    "false",
    "\\forall",
    "\\exists",
    "Real",
    "Bool",
    "HP",
    "End",
    "Problem",
    "Definitions",
    "ProgramVariables",
    "Tactic",
    "ArchiveEntry",
    "Lemma",
    "implicit",
    "if",
    "else",
    "0",
    "1.5",
    "\"s\"",
    "._0",
    "/* c */",
    "∧",
    "→",
];

/// Every value under a `"Number"` key of a serialised AST.
fn collect_numbers<'a>(v: &'a serde_json::Value, out: &mut Vec<&'a serde_json::Value>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                if k == "Number" {
                    out.push(x);
                } else {
                    collect_numbers(x, out);
                }
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| collect_numbers(x, out)),
        _ => {}
    }
}

#[test]
fn fixed_cases_that_need_care() {
    // Neg of a literal under parentheses must not print as the literal `(-5)`.
    let neg5 = Term::Neg(Box::new(Term::int(5)));
    for t in [
        Term::Mul(Box::new(neg5.clone()), Box::new(Term::var("x"))),
        Term::Differential(Box::new(neg5.clone())),
        Term::Pow(Box::new(neg5.clone()), Box::new(Term::int(2))),
        Term::Number(Rational::new(BigInt::from(-7), BigInt::from(4))),
    ] {
        let s = print_term(&t);
        assert_eq!(parse_term(&s).unwrap(), t, "{s}");
    }
    // `x < -y` must not print as `x<-y`.
    let f = Formula::Cmp(
        CmpOp::Lt,
        Term::var("x"),
        Term::Neg(Box::new(Term::var("y"))),
    );
    assert_eq!(parse_formula(&print_formula(&f)).unwrap(), f);
    assert_eq!(
        print_term(&Term::Number(Rational::new(1.into(), 10.into()))),
        "0.1"
    );
    assert_eq!(
        print_term(&Term::Number(Rational::new(1.into(), 3.into()))),
        "(1/3)"
    );
    assert_eq!(print_term(&Term::int(-5)), "(-5)");
}
