//! Property test: small dL formulas whose names deliberately collide across symbol kinds (the
//! variable `x_0` next to the constant `x_0()`, the variable `f` next to the function `f(·)`,
//! names the tactics invent such as `tau_0`, `s_0`, `xat_0`, `xc_0`), proved by the prover and,
//! whenever it says "proved", evaluated at random states under random interpretations of the
//! uninterpreted symbols. A proved formula must never evaluate to false.
//!
//! The evaluator here is independent of the prover and of `logic::eval`: terms are evaluated in
//! exact rationals with each symbol kind looked up in its own table; programs are run (loop-free
//! discrete programs exactly, havocs, loops and ODE durations by sampling, ODEs `{v' = c}` by
//! their closed-form solution); program constants, predicationals, predicates and functions get
//! a random interpretation. It answers in Kleene logic where `False` is only produced from a
//! concrete falsifying run or instance, so a sampled (incomplete) answer can never raise a false
//! alarm: a `False` for a proved formula is a real counterexample.

use logic::ast::{Annotation, CmpOp, Formula, OdeSystem, Program, Rational, Term};
use num_traits::{One, Signed, Zero};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use prover::entry::prove_problem;
use prover::{ProveOptions, Status};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

/// Names shared by variables and constants on purpose, including names the tactics invent.
const NAMES: [&str; 8] = ["x", "y", "f", "x_0", "tau_0", "s_0", "xat_0", "xc_0"];
/// Variables programs write.
const WRITTEN: [&str; 4] = ["x", "y", "x_0", "f"];

fn q(n: i64) -> Rational {
    Rational::from_integer(n.into())
}

// ---------------------------------------------------------------- generators

fn name() -> impl Strategy<Value = String> {
    prop::sample::select(&NAMES[..]).prop_map(str::to_string)
}

fn written() -> impl Strategy<Value = String> {
    prop::sample::select(&WRITTEN[..]).prop_map(str::to_string)
}

fn leaf() -> BoxedStrategy<Term> {
    prop_oneof![
        (-2i64..=3).prop_map(Term::int),
        name().prop_map(Term::Var),
        name().prop_map(|n| Term::FuncApp(n, vec![])),
    ]
    .boxed()
}

fn term() -> BoxedStrategy<Term> {
    leaf()
        .prop_recursive(2, 6, 2, |inner| {
            prop_oneof![
                (inner.clone(), inner.clone()).prop_map(|(a, b)| Term::Add(a.into(), b.into())),
                (inner.clone(), inner.clone()).prop_map(|(a, b)| Term::Sub(a.into(), b.into())),
                (inner.clone(), inner.clone()).prop_map(|(a, b)| Term::Mul(a.into(), b.into())),
                inner.prop_map(|a| Term::FuncApp("f".into(), vec![a])),
            ]
        })
        .boxed()
}

fn cmp() -> impl Strategy<Value = CmpOp> {
    prop::sample::select(vec![
        CmpOp::Eq,
        CmpOp::Ne,
        CmpOp::Lt,
        CmpOp::Le,
        CmpOp::Gt,
        CmpOp::Ge,
    ])
}

/// Quantifier-free formulas (with rigid predicates and the state-dependent predicational `P`).
fn fo() -> BoxedStrategy<Formula> {
    let atom = prop_oneof![
        6 => (cmp(), term(), term()).prop_map(|(o, a, b)| Formula::Cmp(o, a, b)),
        1 => term().prop_map(|t| Formula::Pred("p".into(), Some(vec![t]))),
        1 => Just(Formula::Pred("p".into(), Some(vec![]))),
        1 => Just(Formula::Pred("P".into(), None)),
    ];
    atom.prop_recursive(2, 6, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Formula::And(a.into(), b.into())),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Formula::Or(a.into(), b.into())),
            inner.prop_map(|a| Formula::Not(a.into())),
        ]
    })
    .boxed()
}

/// An ODE `{v' = c & v <= k}` whose right-hand side does not mention `v` (closed-form solution
/// `v + c t`) and whose domain is affine in time.
fn ode() -> BoxedStrategy<Program> {
    (
        written(),
        term(),
        prop::option::of((prop::bool::ANY, -2i64..=3)),
        prop::option::of(fo()),
    )
        .prop_filter_map("rhs mentions the ODE variable", |(v, c, dom, inv)| {
            if mentions_var(&c, &v) || has_function(&c) {
                return None;
            }
            let domain = dom.map(|(le, k)| {
                Formula::Cmp(
                    if le { CmpOp::Le } else { CmpOp::Ge },
                    Term::Var(v.clone()),
                    Term::int(k),
                )
            });
            Some(Program::Ode(OdeSystem {
                equations: vec![(v, c)],
                domain,
                annotations: inv
                    .map(|f| vec![Annotation::Invariant(vec![f])])
                    .unwrap_or_default(),
            }))
        })
        .boxed()
}

fn program() -> BoxedStrategy<Program> {
    let leaf = prop_oneof![
        4 => (written(), term()).prop_map(|(x, e)| Program::Assign(x, e)),
        2 => written().prop_map(Program::AssignAny),
        2 => fo().prop_map(Program::Test),
        1 => Just(Program::Const("a".into())),
        1 => ode(),
    ];
    leaf.prop_recursive(2, 6, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Program::Seq(a.into(), b.into())),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Program::Choice(a.into(), b.into())),
            (inner, fo())
                .prop_map(|(a, j)| Program::Loop(a.into(), vec![Annotation::Invariant(vec![j])])),
        ]
    })
    .boxed()
}

fn bx(a: Program, p: Formula) -> Formula {
    Formula::Box(Box::new(a), Box::new(p))
}

fn imp(a: Formula, b: Formula) -> Formula {
    Formula::Imply(Box::new(a), Box::new(b))
}

/// `t` with the variable `n` and the constant `n()` exchanged: the same text, other symbols.
fn swap_term(t: &Term, n: &str) -> Term {
    let r = |a: &Term| Box::new(swap_term(a, n));
    match t {
        Term::Var(x) if x == n => Term::FuncApp(x.clone(), vec![]),
        Term::FuncApp(x, args) if x == n && args.is_empty() => Term::Var(x.clone()),
        Term::FuncApp(g, args) => {
            Term::FuncApp(g.clone(), args.iter().map(|a| swap_term(a, n)).collect())
        }
        Term::Add(a, b) => Term::Add(r(a), r(b)),
        Term::Sub(a, b) => Term::Sub(r(a), r(b)),
        Term::Mul(a, b) => Term::Mul(r(a), r(b)),
        Term::Neg(a) => Term::Neg(r(a)),
        other => other.clone(),
    }
}

fn swap(f: &Formula, n: &str) -> Formula {
    let r = |a: &Formula| Box::new(swap(a, n));
    match f {
        Formula::Cmp(op, a, b) => Formula::Cmp(*op, swap_term(a, n), swap_term(b, n)),
        Formula::Pred(p, Some(args)) => Formula::Pred(
            p.clone(),
            Some(args.iter().map(|a| swap_term(a, n)).collect()),
        ),
        Formula::And(a, b) => Formula::And(r(a), r(b)),
        Formula::Or(a, b) => Formula::Or(r(a), r(b)),
        Formula::Not(a) => Formula::Not(r(a)),
        other => other.clone(),
    }
}

/// Shapes where a fact must (or must not) survive a program: the kernel's context rules, fresh
/// names and the SMT names all matter, and a good share of them is valid and provable. The
/// "swap" shapes state a fact about `n()` and conclude it about `n` (or the other way round):
/// valid only by accident, and provable by any prover that confuses the two.
fn problem() -> BoxedStrategy<Formula> {
    prop_oneof![
        3 => (fo(), name()).prop_map(|(f, n)| imp(f.clone(), swap(&f, &n))),
        3 => (fo(), name(), program()).prop_map(|(f, n, a)| imp(f.clone(), bx(a, swap(&f, &n)))),
        2 => (fo(), name(), written()).prop_map(|(f, n, v)| imp(
            f.clone(),
            Formula::Forall(vec![v], Box::new(swap(&f, &n)))
        )),
        2 => (fo(), program()).prop_map(|(f, a)| imp(f.clone(), bx(a, f))),
        1 => (fo(), fo(), program())
            .prop_map(|(f, g, a)| imp(f.clone(), bx(a, Formula::Or(f.into(), g.into())))),
        1 => (fo(), fo(), program()).prop_map(|(f, g, a)| imp(
            Formula::And(f.into(), g.clone().into()),
            bx(a, g)
        )),
        1 => (fo(), program(), program()).prop_map(|(f, a, b)| imp(f.clone(), bx(a, bx(b, f)))),
        2 => (fo(), program()).prop_map(|(f, a)| imp(
            f.clone(),
            bx(Program::Loop(a.into(), vec![Annotation::Invariant(vec![f.clone()])]), f)
        )),
        1 => (fo(), ode()).prop_map(|(f, o)| imp(f.clone(), bx(o, f))),
        // Loops through an uninterpreted program: only `true` is invariant for sure.
        4 => (fo(), program()).prop_map(|(f, a)| {
            let body = Program::Seq(a.into(), Box::new(Program::Const("a".into())));
            let inv = vec![Annotation::Invariant(vec![Formula::True])];
            imp(f.clone(), bx(Program::Loop(body.into(), inv), f))
        }),
        2 => (fo(), written()).prop_map(|(f, v)| imp(f.clone(), Formula::Forall(vec![v], f.into()))),
        1 => (fo(), fo(), program()).prop_map(|(f, g, a)| imp(f, bx(a, g))),
        3 => (fo(), program()).prop_map(|(f, a)| {
            let af = bx(Program::Const("a".into()), f);
            imp(af.clone(), bx(a, af))
        }),
        1 => (fo(), program()).prop_map(|(f, a)| imp(
            f,
            Formula::Refines(
                Box::new(a.clone()),
                Box::new(Program::Seq(a.into(), Box::new(Program::Test(Formula::True))))
            )
        )),
        1 => (fo(), program(), program()).prop_map(|(f, a, b)| imp(
            f,
            Formula::Refines(Box::new(a), Box::new(b))
        )),
    ]
    .boxed()
}

// ---------------------------------------------------------------- the independent semantics

/// Kleene truth where `False` is only produced from a concrete falsifying instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Tri {
    True,
    False,
    Unknown,
}

impl Tri {
    fn of(b: bool) -> Tri {
        if b {
            Tri::True
        } else {
            Tri::False
        }
    }
    fn not(self) -> Tri {
        match self {
            Tri::True => Tri::False,
            Tri::False => Tri::True,
            Tri::Unknown => Tri::Unknown,
        }
    }
    fn and(self, o: Tri) -> Tri {
        match (self, o) {
            (Tri::False, _) | (_, Tri::False) => Tri::False,
            (Tri::True, Tri::True) => Tri::True,
            _ => Tri::Unknown,
        }
    }
    fn or(self, o: Tri) -> Tri {
        self.not().and(o.not()).not()
    }
}

/// An interpretation of the uninterpreted symbols, each kind in its own table.
#[derive(Clone, Debug)]
struct Interp {
    /// Nullary function symbols `n()`, by name.
    constants: BTreeMap<String, Rational>,
    /// `f(v) = f1 * v + f0`.
    f: (Rational, Rational),
    /// `p(t)` iff `t > p_threshold`; `p()` is `p_nullary`.
    p_threshold: Rational,
    p_nullary: bool,
    /// `P` iff `x > big_p` (state-dependent).
    big_p: Rational,
    /// The program constant `a`.
    a: Program,
}

type State = BTreeMap<String, Rational>;

fn show(s: &State) -> String {
    s.iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Interp {
    fn show(&self) -> String {
        format!(
            "constants {}; f(v) = {}*v + {}; p(t) iff t > {}; p() = {}; P iff x > {}; a is {}",
            self.constants
                .iter()
                .map(|(k, v)| format!("{k}()={v}"))
                .collect::<Vec<_>>()
                .join(", "),
            self.f.0,
            self.f.1,
            self.p_threshold,
            self.p_nullary,
            self.big_p,
            logic::printer::print_program(&self.a)
        )
    }
}

/// Values tried for havocs, quantifiers and ODE durations.
fn samples() -> Vec<Rational> {
    let mut v: Vec<Rational> = (-2..=3).map(q).collect();
    v.push(Rational::new(1.into(), 2.into()));
    v.push(Rational::new((-7).into(), 3.into()));
    v
}

fn term_value(t: &Term, s: &State, i: &Interp) -> Rational {
    match t {
        Term::Number(r) => r.clone(),
        Term::Var(x) => s.get(x).cloned().unwrap_or_else(Rational::zero),
        Term::FuncApp(n, args) if args.is_empty() => {
            i.constants.get(n).cloned().unwrap_or_else(Rational::zero)
        }
        Term::FuncApp(_, args) => &i.f.0 * term_value(&args[0], s, i) + &i.f.1,
        Term::Neg(a) => -term_value(a, s, i),
        Term::Add(a, b) => term_value(a, s, i) + term_value(b, s, i),
        Term::Sub(a, b) => term_value(a, s, i) - term_value(b, s, i),
        Term::Mul(a, b) => term_value(a, s, i) * term_value(b, s, i),
        other => panic!("not generated: {other:?}"),
    }
}

fn fo_value(f: &Formula, s: &State, i: &Interp) -> bool {
    match f {
        Formula::True => true,
        Formula::False => false,
        Formula::Cmp(op, a, b) => {
            let d = term_value(a, s, i) - term_value(b, s, i);
            match op {
                CmpOp::Eq => d.is_zero(),
                CmpOp::Ne => !d.is_zero(),
                CmpOp::Lt => d.is_negative(),
                CmpOp::Le => !d.is_positive(),
                CmpOp::Gt => d.is_positive(),
                CmpOp::Ge => !d.is_negative(),
            }
        }
        Formula::Pred(_, None) => s.get("x").cloned().unwrap_or_else(Rational::zero) > i.big_p,
        Formula::Pred(_, Some(args)) if args.is_empty() => i.p_nullary,
        Formula::Pred(_, Some(args)) => term_value(&args[0], s, i) > i.p_threshold,
        Formula::Not(a) => !fo_value(a, s, i),
        Formula::And(a, b) => fo_value(a, s, i) && fo_value(b, s, i),
        Formula::Or(a, b) => fo_value(a, s, i) || fo_value(b, s, i),
        other => panic!("not first-order: {other:?}"),
    }
}

/// Final states of (some) runs of `a` from `s`, and whether they are all of them.
fn runs(a: &Program, s: &State, i: &Interp, depth: u32) -> (Vec<State>, bool) {
    match a {
        Program::Assign(x, e) => {
            let mut t = s.clone();
            t.insert(x.clone(), term_value(e, s, i));
            (vec![t], true)
        }
        Program::AssignAny(x) => {
            let mut out = Vec::new();
            let mut values = samples();
            values.extend(s.values().cloned());
            for v in values {
                let mut t = s.clone();
                t.insert(x.clone(), v);
                out.push(t);
            }
            (out, false)
        }
        Program::Test(q) => (
            if fo_value(q, s, i) {
                vec![s.clone()]
            } else {
                vec![]
            },
            true,
        ),
        Program::Choice(l, r) => {
            let (mut a1, e1) = runs(l, s, i, depth);
            let (a2, e2) = runs(r, s, i, depth);
            a1.extend(a2);
            (a1, e1 && e2)
        }
        Program::Seq(l, r) => {
            let (mid, e1) = runs(l, s, i, depth);
            let mut out = Vec::new();
            let mut exhaustive = e1;
            for m in mid.iter().take(12) {
                let (end, e2) = runs(r, m, i, depth);
                exhaustive &= e2;
                out.extend(end);
            }
            (out, exhaustive && mid.len() <= 12)
        }
        Program::Loop(body, _) => {
            // Zero to two iterations (of sampled runs): never all runs.
            let mut frontier = vec![s.clone()];
            let mut out = vec![s.clone()];
            for _ in 0..2.min(3 - depth.min(3)) {
                let mut next = Vec::new();
                for m in frontier.iter().take(6) {
                    next.extend(runs(body, m, i, depth + 1).0);
                }
                out.extend(next.iter().cloned());
                frontier = next;
            }
            (out, false)
        }
        Program::Const(_) => runs(&i.a.clone(), s, i, depth),
        Program::Ode(ode) => {
            // {v' = c & Q}: v(t) = v + c t with c constant along the flow; Q is affine in t, so
            // it holds on [0, t] iff it holds at both ends.
            let (v, c) = &ode.equations[0];
            let rate = term_value(c, s, i);
            let q = ode.domain.clone().unwrap_or(Formula::True);
            let mut out = Vec::new();
            for t in samples().into_iter().filter(|t| !t.is_negative()) {
                let mut end = s.clone();
                end.insert(
                    v.clone(),
                    s.get(v).cloned().unwrap_or_else(Rational::zero) + &rate * &t,
                );
                if fo_value(&q, s, i) && fo_value(&q, &end, i) {
                    out.push(end);
                }
            }
            (out, false)
        }
        Program::If(..) => panic!("not generated"),
    }
}

fn value(f: &Formula, s: &State, i: &Interp) -> Tri {
    match f {
        Formula::Imply(a, b) => value(a, s, i).not().or(value(b, s, i)),
        Formula::And(a, b) => value(a, s, i).and(value(b, s, i)),
        Formula::Or(a, b) => value(a, s, i).or(value(b, s, i)),
        Formula::Not(a) => value(a, s, i).not(),
        Formula::Forall(vs, body) => {
            let mut acc = Tri::Unknown;
            for v in samples() {
                let mut t = s.clone();
                t.insert(vs[0].clone(), v);
                if value(body, &t, i) == Tri::False {
                    acc = Tri::False;
                }
            }
            acc
        }
        Formula::Box(a, p) => {
            let (ends, exhaustive) = runs(a, s, i, 0);
            let mut acc = if exhaustive { Tri::True } else { Tri::Unknown };
            for e in &ends {
                acc = acc.and(value(p, e, i));
            }
            if acc == Tri::True || acc == Tri::False {
                acc
            } else {
                Tri::Unknown
            }
        }
        Formula::Refines(a, b) => {
            // False only when a sampled run of `a` is certainly not a run of `b` (`b`'s runs all
            // enumerated, compared on every variable either program or the state mentions).
            let (ra, ea) = runs(a, s, i, 0);
            let (rb, eb) = runs(b, s, i, 0);
            let same = |u: &State, w: &State| {
                let zero = Rational::zero();
                let keys: std::collections::BTreeSet<&String> = u.keys().chain(w.keys()).collect();
                keys.iter()
                    .all(|k| u.get(*k).unwrap_or(&zero) == w.get(*k).unwrap_or(&zero))
            };
            let all_in = ra.iter().all(|u| rb.iter().any(|w| same(u, w)));
            match (all_in, ea, eb) {
                (false, _, true) => Tri::False,
                (true, true, _) => Tri::True,
                _ => Tri::Unknown,
            }
        }
        _ => Tri::of(fo_value(f, s, i)),
    }
}

fn mentions_var(t: &Term, v: &str) -> bool {
    logic::symbols::term_vars(t).contains(v)
}

fn has_function(t: &Term) -> bool {
    let mut syms = std::collections::BTreeSet::new();
    logic::symbols::term_symbols(t, &mut syms);
    syms.iter()
        .any(|s| matches!(s, logic::symbols::Symbol::Func(_, n) if *n > 0))
}

fn small() -> impl Strategy<Value = Rational> {
    (-3i64..=3, 1i64..=2).prop_map(|(n, d)| Rational::new(n.into(), d.into()))
}

fn interp() -> impl Strategy<Value = Interp> {
    (
        prop::collection::vec(small(), NAMES.len()),
        (small(), small()),
        small(),
        prop::bool::ANY,
        small(),
        0usize..4,
    )
        .prop_map(|(cs, f, pt, pn, bp, ai)| Interp {
            constants: NAMES.iter().map(|n| n.to_string()).zip(cs).collect(),
            f,
            p_threshold: pt,
            p_nullary: pn,
            big_p: bp,
            a: [
                logic::parse_program("?x > 0;").unwrap(),
                logic::parse_program("x := x + 1;").unwrap(),
                logic::parse_program("y := 2 * x;").unwrap(),
                logic::parse_program("x_0 := *;").unwrap(),
            ][ai]
                .clone(),
        })
}

fn state() -> impl Strategy<Value = State> {
    prop::collection::vec(small(), NAMES.len())
        .prop_map(|vs| NAMES.iter().map(|n| n.to_string()).zip(vs).collect())
}

#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn proved_formulas_hold_under_every_reading_of_the_names() {
    let cases: u32 = std::env::var("SYMBOL_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000);
    let proved = AtomicUsize::new(0);
    let opts = ProveOptions {
        timeout: Duration::from_secs(2),
        ..ProveOptions::default()
    };
    let mut runner = TestRunner::new(Config {
        cases,
        max_shrink_iters: 2000,
        failure_persistence: None,
        ..Config::default()
    });
    let checks = prop::collection::vec((state(), interp()), 12);
    let result = runner.run(&(problem(), checks), |(f, checks)| {
        let r = prove_problem("p", &f, &opts).map_err(TestCaseError::fail)?;
        if r.status != Status::Proved {
            return Ok(());
        }
        proved.fetch_add(1, Ordering::Relaxed);
        for (s, i) in &checks {
            if value(&f, s, i) == Tri::False {
                return Err(TestCaseError::fail(format!(
                    "proved but false: {}\n  at the state {}\n  with {}",
                    logic::printer::print_formula(&f),
                    show(s),
                    i.show()
                )));
            }
        }
        Ok(())
    });
    if let Err(e) = result {
        // The minimal failing formula and its counterexample (without the whole input dump).
        match e {
            proptest::test_runner::TestError::Fail(reason, _) => panic!("{reason}"),
            other => panic!("{other:?}"),
        }
    }
    let n = proved.load(Ordering::Relaxed);
    eprintln!("{n} of {cases} generated formulas were proved (and held at every check)");
    // The test must be able to fail: enough formulas are proved for the check to mean something.
    assert!(
        n as u32 >= cases / 8,
        "only {n} of {cases} formulas proved: the generator has drifted"
    );
}

/// The evaluator itself finds the review's counterexamples (so a `False` really can appear).
#[test]
fn the_evaluator_refutes_the_known_false_formulas() {
    let i = Interp {
        constants: BTreeMap::from([("x".to_string(), q(1)), ("x_0".to_string(), q(0))]),
        f: (q(1), q(0)),
        p_threshold: q(0),
        p_nullary: true,
        big_p: q(0),
        a: logic::parse_program("?x > 0;").unwrap(),
    };
    let s: State = BTreeMap::from([("x".to_string(), q(0))]);
    for src in [
        "x() = x",
        "x() = 1 -> [x := *;] x = 1",
        "x >= 0 & x_0() <= 0 -> [x := *;] x >= 0",
        "[a;]false -> [x := *;][a;]false",
        "[a;]false -> [{x := x + 1;}*@invariant(true)][a;]false",
        "P -> [x := x + 1;] !P",
    ] {
        let f = logic::parse_formula(src).unwrap();
        let mut falsified = value(&f, &s, &i) == Tri::False;
        // Some need another starting point (e.g. x = 1 for the program constant).
        for x in [-1, 1, 2] {
            let t: State = BTreeMap::from([("x".to_string(), q(x))]);
            falsified |= value(&f, &t, &i) == Tri::False;
        }
        assert!(falsified, "{src}");
    }
    // And it never calls a valid formula false.
    for src in [
        "x() = 1 -> [x := *;] x() = 1",
        "p() -> [x := *;] p()",
        "x = x",
    ] {
        let f = logic::parse_formula(src).unwrap();
        assert_ne!(value(&f, &s, &i), Tri::False, "{src}");
    }
    let _ = Rational::one();
}
