//! One test per grammar quirk of KeYmaera X's DLParser, each against the expected tree.

use logic::ast::{Annotation, CmpOp, Formula as F, OdeSystem, Program as P, Rational, Term as T};
use logic::{parse_formula, parse_program, parse_term};
use num_bigint::BigInt;

fn v(x: &str) -> T {
    T::Var(x.into())
}
fn n(k: i64) -> T {
    T::int(k)
}
fn num(p: i64, q: i64) -> T {
    T::Number(Rational::new(BigInt::from(p), BigInt::from(q)))
}
fn b<X>(x: X) -> Box<X> {
    Box::new(x)
}
fn neg(t: T) -> T {
    T::Neg(b(t))
}
fn add(a: T, c: T) -> T {
    T::Add(b(a), b(c))
}
fn sub(a: T, c: T) -> T {
    T::Sub(b(a), b(c))
}
fn mul(a: T, c: T) -> T {
    T::Mul(b(a), b(c))
}
fn pow(a: T, c: T) -> T {
    T::Pow(b(a), b(c))
}
fn cmp(op: CmpOp, a: T, c: T) -> F {
    F::Cmp(op, a, c)
}
fn p(name: &str) -> F {
    F::Pred(name.into(), None)
}
fn and(a: F, c: F) -> F {
    F::And(b(a), b(c))
}
fn or(a: F, c: F) -> F {
    F::Or(b(a), b(c))
}
fn imp(a: F, c: F) -> F {
    F::Imply(b(a), b(c))
}
fn t(s: &str) -> T {
    parse_term(s).unwrap_or_else(|e| panic!("{s}: {}", e.render()))
}
fn f(s: &str) -> F {
    parse_formula(s).unwrap_or_else(|e| panic!("{s}: {}", e.render()))
}
fn prog(s: &str) -> P {
    parse_program(s).unwrap_or_else(|e| panic!("{s}: {}", e.render()))
}
fn asg(x: &str, e: T) -> P {
    P::Assign(x.into(), e)
}
fn seq(a: P, c: P) -> P {
    P::Seq(b(a), b(c))
}

#[test]
fn unary_minus_binds_like_binary_minus() {
    assert_eq!(t("-x*y"), neg(mul(v("x"), v("y"))));
    assert_eq!(t("-2^4"), neg(pow(n(2), n(4))));
    assert_eq!(t("-x+y"), add(neg(v("x")), v("y")));
    assert_eq!(t("x*-y"), mul(v("x"), neg(v("y"))));
    assert_eq!(t("a - -b"), sub(v("a"), neg(v("b"))));
    assert_eq!(t("2^-x^2"), pow(n(2), neg(pow(v("x"), n(2)))));
}

#[test]
fn negative_literal_vs_negation() {
    assert_eq!(t("-5"), neg(n(5)));
    assert_eq!(t("(-5)"), n(-5));
    assert_eq!(t("(-0.5)"), num(-1, 2));
    assert_eq!(t("(-5+x)"), add(neg(n(5)), v("x")));
    assert_eq!(t("(-5)^2"), pow(n(-5), n(2)));
}

#[test]
fn arithmetic_associativity() {
    assert_eq!(t("a-b-c"), sub(sub(v("a"), v("b")), v("c")));
    assert_eq!(
        t("a/b/c"),
        T::Div(b(T::Div(b(v("a")), b(v("b")))), b(v("c")))
    );
    assert_eq!(t("a^b^c"), pow(v("a"), pow(v("b"), v("c"))));
    assert_eq!(t("a+b*c^2"), add(v("a"), mul(v("b"), pow(v("c"), n(2)))));
}

#[test]
fn decimals_are_exact() {
    assert_eq!(t("0.1"), num(1, 10));
    assert_eq!(t("12.250"), num(49, 4));
}

#[test]
fn identifiers_functions_differentials() {
    assert_eq!(t("x_1"), v("x_1"));
    assert_eq!(t("x_"), v("x_"));
    assert_eq!(t("A()"), T::FuncApp("A".into(), vec![]));
    assert_eq!(t("f(x,y)"), T::FuncApp("f".into(), vec![v("x"), v("y")]));
    assert_eq!(t("x'"), T::DiffSymbol("x".into()));
    assert_eq!(t("(x*y)'"), T::Differential(b(mul(v("x"), v("y")))));
    assert_eq!(t("(x,y)"), T::Pair(b(v("x")), b(v("y"))));
    assert!(parse_term("x_y").is_err());
    assert!(parse_term("ax__").is_err());
}

#[test]
fn back_implication_vs_less_than_minus() {
    // `x<-1` is not `x < -1`: `<-` is the backward implication, and `1` is no formula.
    assert!(parse_formula("x<-1").is_err());
    assert_eq!(f("x < -1"), cmp(CmpOp::Lt, v("x"), neg(n(1))));
    assert_eq!(
        f("p() <- q()"),
        imp(
            F::Pred("q".into(), Some(vec![])),
            F::Pred("p".into(), Some(vec![]))
        )
    );
}

#[test]
fn implication_vs_minus() {
    assert_eq!(
        f("x>0->y>0"),
        imp(cmp(CmpOp::Gt, v("x"), n(0)), cmp(CmpOp::Gt, v("y"), n(0)))
    );
}

#[test]
fn connective_precedence_and_associativity() {
    assert_eq!(f("a & b | c"), or(and(p("a"), p("b")), p("c")));
    assert_eq!(f("a -> b -> c"), imp(p("a"), imp(p("b"), p("c"))));
    assert_eq!(f("a & b & c"), and(p("a"), and(p("b"), p("c"))));
    assert_eq!(f("a | b | c"), or(p("a"), or(p("b"), p("c"))));
    // `<-` is left-associative: (a <- b) <- c == c -> (b -> a).
    assert_eq!(f("a <- b <- c"), imp(p("c"), imp(p("b"), p("a"))));
    assert_eq!(
        f("a -> b <-> c | d"),
        F::Equiv(b(imp(p("a"), p("b"))), b(or(p("c"), p("d"))))
    );
    assert_eq!(f("!a & b"), and(F::Not(b(p("a"))), p("b")));
}

#[test]
fn equivalence_is_not_associative() {
    let e = parse_formula("a <-> b <-> c").unwrap_err();
    assert!(e.message.contains("not associative"), "{}", e.message);
    assert_eq!(e.span, 8..11);
    assert_eq!(
        f("(a <-> b) <-> c"),
        F::Equiv(b(F::Equiv(b(p("a")), b(p("b")))), b(p("c")))
    );
}

#[test]
fn comparison_tried_before_parenthesised_formula() {
    assert_eq!(
        f("(x+1)*2 > 0"),
        cmp(CmpOp::Gt, mul(add(v("x"), n(1)), n(2)), n(0))
    );
    assert_eq!(f("(x > 0)"), cmp(CmpOp::Gt, v("x"), n(0)));
    assert_eq!(
        f("(x>0 & y>0)"),
        and(cmp(CmpOp::Gt, v("x"), n(0)), cmp(CmpOp::Gt, v("y"), n(0)))
    );
    assert_eq!(f("((x)) >= ((y))"), cmp(CmpOp::Ge, v("x"), v("y")));
    assert_eq!(f("(p(x))"), F::Pred("p".into(), Some(vec![v("x")])));
    assert_eq!(
        f("(x>0)'"),
        F::Differential(b(cmp(CmpOp::Gt, v("x"), n(0))))
    );
}

#[test]
fn quantifier_and_modality_bodies_are_atoms() {
    let xg0 = cmp(CmpOp::Gt, v("x"), n(0));
    assert_eq!(
        f("\\forall x x>0 & y>0"),
        and(
            F::Forall(vec!["x".into()], b(xg0.clone())),
            cmp(CmpOp::Gt, v("y"), n(0))
        )
    );
    assert_eq!(
        f("\\exists x,y (x>0)"),
        F::Exists(vec!["x".into(), "y".into()], b(xg0.clone()))
    );
    assert_eq!(
        f("[x:=1;]x>0 & p"),
        and(F::Box(b(asg("x", n(1))), b(xg0.clone())), p("p"))
    );
    assert_eq!(f("<x:=1;>x>0"), F::Diamond(b(asg("x", n(1))), b(xg0)));
    assert_eq!(
        f("∀x (x ≥ 0 → x ≠ 1)"),
        F::Forall(
            vec!["x".into()],
            b(imp(
                cmp(CmpOp::Ge, v("x"), n(0)),
                cmp(CmpOp::Ne, v("x"), n(1))
            ))
        )
    );
}

#[test]
fn unicode_operators() {
    assert_eq!(f("a ∧ b ∨ ¬c"), f("a & b | !c"));
    assert_eq!(f("a ↔ b ← c"), f("a <-> b <- c"));
    assert_eq!(f("x ≤ 1"), f("x <= 1"));
    assert_eq!(prog("x:=1; ∪ x:=2;"), prog("x:=1; ++ x:=2;"));
    assert_eq!(f("∃y y=1"), f("\\exists y y=1"));
}

#[test]
fn programs_sequence_choice_loop() {
    assert_eq!(
        prog("x:=1; ++ x:=2;"),
        P::Choice(b(asg("x", n(1))), b(asg("x", n(2))))
    );
    assert_eq!(
        prog("x:=1; y:=2; z:=3;"),
        seq(asg("x", n(1)), seq(asg("y", n(2)), asg("z", n(3))))
    );
    assert_eq!(
        prog("a; b; ++ c;"),
        P::Choice(
            b(seq(P::Const("a".into()), P::Const("b".into()))),
            b(P::Const("c".into()))
        )
    );
    assert_eq!(prog("{x:=1;};"), asg("x", n(1)));
    assert_eq!(prog("x:=*;"), P::AssignAny("x".into()));
    assert_eq!(prog("?x>0;"), P::Test(cmp(CmpOp::Gt, v("x"), n(0))));
    let inv = cmp(CmpOp::Ge, v("v"), n(0));
    assert_eq!(
        prog("{x:=x+1;}*@invariant(v>=0)"),
        P::Loop(
            b(asg("x", add(v("x"), n(1)))),
            vec![Annotation::Invariant(vec![inv])]
        )
    );
}

#[test]
fn ode_with_domain_and_annotation() {
    let ode = prog("{x'=v, v'=-b & v>=0}@invariant(v>=0, x>=0)");
    assert_eq!(
        ode,
        P::Ode(OdeSystem {
            equations: vec![("x".into(), v("v")), ("v".into(), neg(v("b")))],
            domain: Some(cmp(CmpOp::Ge, v("v"), n(0))),
            annotations: vec![Annotation::Invariant(vec![
                cmp(CmpOp::Ge, v("v"), n(0)),
                cmp(CmpOp::Ge, v("x"), n(0))
            ])],
        })
    );
    let plain = prog("{t'=1}");
    assert!(matches!(plain, P::Ode(OdeSystem { domain: None, .. })));
}

#[test]
fn if_then_else() {
    assert_eq!(
        prog("if (x>0) {y:=1;} else {y:=2;}"),
        P::If(
            cmp(CmpOp::Gt, v("x"), n(0)),
            b(asg("y", n(1))),
            Some(b(asg("y", n(2))))
        )
    );
    assert_eq!(
        prog("if (p) {y:=1;}"),
        P::If(p("p"), b(asg("y", n(1))), None)
    );
}

#[test]
fn refinement_and_program_equivalence() {
    assert_eq!(
        f("a; <= b;"),
        F::Refines(b(P::Const("a".into())), b(P::Const("b".into())))
    );
    assert_eq!(
        f("{x:=1;} <= {x:=*;}"),
        F::Refines(b(asg("x", n(1))), b(P::AssignAny("x".into())))
    );
    assert_eq!(
        f("x:=1; ++ x:=2; == x:=2; ++ x:=1;"),
        F::ProgEq(
            b(P::Choice(b(asg("x", n(1))), b(asg("x", n(2))))),
            b(P::Choice(b(asg("x", n(2))), b(asg("x", n(1)))))
        )
    );
    // Without `;` these are plain comparisons of variables.
    assert_eq!(f("a <= b"), cmp(CmpOp::Le, v("a"), v("b")));
    // A refinement is an atom: it binds tighter than `&`.
    let xg = |k| cmp(CmpOp::Gt, v("x"), n(k));
    assert_eq!(
        f("?x>1; <= ?x>0; & r"),
        and(F::Refines(b(P::Test(xg(1))), b(P::Test(xg(0)))), p("r"))
    );
    // PEG consequence (as in KeYmaera X): inside a test, a bare `p;` followed by `<=` starts a
    // refinement, so `?p; <= ?q;` fails; parenthesise the test formula.
    assert!(parse_formula("?p; <= ?q;").is_err());
    assert_eq!(
        f("?(p); <= ?(q);"),
        F::Refines(b(P::Test(p("p"))), b(P::Test(p("q"))))
    );
}

#[test]
fn comments_are_whitespace() {
    assert_eq!(f("x /* c */ > /* d */ 0"), cmp(CmpOp::Gt, v("x"), n(0)));
}

#[test]
fn dot_terms() {
    assert_eq!(t("._0 + ."), add(T::Dot(Some(0)), T::Dot(None)));
}

#[test]
fn problem_block_accepted_by_parse_formula() {
    assert_eq!(f("Problem x>0 End."), cmp(CmpOp::Gt, v("x"), n(0)));
}

#[test]
fn errors_are_located() {
    let e = parse_formula("x > 0 & ").unwrap_err();
    assert_eq!(e.span.start, 8);
    assert!(e.message.contains("expected"), "{}", e.message);
    assert!(e.message.contains("end of input"), "{}", e.message);
    let e = parse_formula("[x:=1 y:=2;]x>0").unwrap_err();
    assert_eq!(e.span, 6..7, "{}", e.message);
    assert!(e.message.contains("`;`"), "{}", e.message);
    let e = parse_formula("x >= 0 /* open").unwrap_err();
    assert!(e.message.contains("unterminated comment"));
    assert_eq!(e.line_col(), (1, 8));
    let e = parse_formula("x + # 1 > 0").unwrap_err();
    assert_eq!(e.span, 4..5);
}

#[test]
fn long_conjunction_parses() {
    // The parser and printer iterate along chains; derived `PartialEq` recurses, so the
    // comparison runs on a thread with a roomy stack.
    std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(long_conjunction_body)
        .unwrap()
        .join()
        .unwrap();
}

fn long_conjunction_body() {
    let src = (0..5000)
        .map(|i| format!("x{i} >= {i}"))
        .collect::<Vec<_>>()
        .join(" & ");
    let g = f(&src);
    let mut depth = 0;
    let mut cur = &g;
    while let F::And(_, r) = cur {
        depth += 1;
        cur = r;
    }
    assert_eq!(depth, 4999);
    let printed = logic::printer::print_formula(&g);
    assert_eq!(f(&printed), g);
}

#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    for open in ["(", "!", "[x:=1;]", "-", "{"] {
        let close = match open {
            "(" => ")",
            "{" => "}",
            _ => "",
        };
        let k = 20_000;
        let src = format!("{}x>0{}", open.repeat(k), close.repeat(k));
        let e = parse_formula(&src).unwrap_err();
        assert!(
            e.message.contains("too deep")
                || e.message.contains("too many")
                || e.message.contains("expected"),
            "{open}: {}",
            e.message
        );
    }
    // Moderate nesting is fine.
    let src = format!("{}x>0{}", "(".repeat(50), ")".repeat(50));
    assert_eq!(f(&src), cmp(CmpOp::Gt, v("x"), n(0)));
}

#[test]
fn decimal_parsing_fast_and_slow_paths_agree() {
    use logic::parser::parse_decimal;
    for s in [
        "0",
        "0.0",
        "000.500",
        "123456789012345678",
        "1.25",
        "99.999999999999999",
    ] {
        let long = format!("{s}000000000000000000000000");
        let long = if s.contains('.') {
            long
        } else {
            format!("{s}.000000000000000000000")
        };
        assert_eq!(parse_decimal(s), parse_decimal(&long), "{s}");
    }
    assert_eq!(T::Number(parse_decimal("2.50")), num(5, 2));
    let big = BigInt::parse_bytes(b"12345678901234567890125", 10).unwrap();
    assert_eq!(
        parse_decimal("1234567890123456789012.5"),
        Rational::new(big, BigInt::from(10))
    );
}
