//! Printer for the KeYmaera X concrete syntax. Its output parses back to the same tree:
//! operands are parenthesised by precedence and associativity, numbers print exactly
//! (`1/10` as `0.1`, `1/3` as `(1/3)`, negative literals as `(-5)`), and a `Neg` of a number
//! that needs parentheses prints as `(-(5))`, since `(-5)` would be the literal.
//!
//! Right-associative chains (`&`, `|`, `->`, sequencing, choice) are printed with loops, so very
//! long chains cost no stack.

use crate::archive::{Archive, DefBody, Definition, Entry, Param};
use crate::ast::{Annotation, Formula, OdeSystem, Program, Rational, Term};
use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, Zero};
use std::fmt::{self, Write};

pub fn print_term(t: &Term) -> String {
    let mut s = String::new();
    term(&mut s, t, TermCtx::Top);
    s
}

pub fn print_formula(f: &Formula) -> String {
    let mut s = String::new();
    formula(&mut s, f, FPrec::Equiv);
    s
}

pub fn print_program(p: &Program) -> String {
    let mut s = String::new();
    program(&mut s, p, PPrec::Choice);
    s
}

/// Prints a number exactly: integers and terminating decimals as decimals, negative values as
/// `(-5)`, other rationals as `(p/q)`.
pub fn print_number(r: &Rational) -> String {
    let neg = r.is_negative();
    let a = r.abs();
    let body = match decimal(&a) {
        Some(d) => d,
        None => format!("{}/{}", a.numer(), a.denom()),
    };
    if neg {
        format!("(-{body})")
    } else if body.contains('/') {
        format!("({body})")
    } else {
        body
    }
}

/// Decimal expansion of a non-negative rational whose denominator has only factors 2 and 5.
fn decimal(a: &Rational) -> Option<String> {
    let mut d = a.denom().clone();
    let two = BigInt::from(2);
    let five = BigInt::from(5);
    let (mut k2, mut k5) = (0usize, 0usize);
    while d.is_even() {
        d /= &two;
        k2 += 1;
    }
    while (&d % &five).is_zero() {
        d /= &five;
        k5 += 1;
    }
    if !d.is_one() {
        return None;
    }
    let k = k2.max(k5);
    if k == 0 {
        return Some(a.numer().to_string());
    }
    let scaled = a * Rational::from_integer(BigInt::from(10).pow(k as u32));
    let digits = scaled.to_integer().to_string();
    let digits = format!("{digits:0>width$}", width = k + 1);
    let (i, f) = digits.split_at(digits.len() - k);
    Some(format!("{i}.{f}"))
}

/// Where a term is printed, i.e. what the grammar allows there without parentheses.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum TermCtx {
    /// A whole term (start of a term or right of `+`/`-`): sums only on the left.
    Top,
    /// Right operand of `+`/`-`: `signed(summand)`.
    SumRight,
    /// Left operand of `*`/`/`: a summand.
    Summand,
    /// Right operand of `*`/`/` or `^`: `signed(factor)`.
    SignedFactor,
    /// Left operand of `^`: a base.
    Base,
}

fn term(s: &mut String, t: &Term, ctx: TermCtx) {
    let needs_parens = match t {
        Term::Add(..) | Term::Sub(..) => ctx != TermCtx::Top,
        Term::Neg(_) => matches!(ctx, TermCtx::Summand | TermCtx::Base),
        Term::Mul(..) | Term::Div(..) => matches!(ctx, TermCtx::SignedFactor | TermCtx::Base),
        Term::Pow(..) => ctx == TermCtx::Base,
        _ => false,
    };
    if needs_parens {
        s.push('(');
        if let Term::Neg(inner) = t {
            if matches!(**inner, Term::Number(_)) {
                // `(-5)` would read as the literal -5; keep the Neg explicit.
                s.push_str("-(");
                term(s, inner, TermCtx::Top);
                s.push_str("))");
                return;
            }
        }
        term(s, t, TermCtx::Top);
        s.push(')');
        return;
    }
    match t {
        Term::Number(r) => s.push_str(&print_number(r)),
        Term::Var(x) => s.push_str(x),
        Term::DiffSymbol(x) => {
            s.push_str(x);
            s.push('\'');
        }
        Term::FuncApp(f, args) => {
            s.push_str(f);
            s.push('(');
            for (i, a) in args.iter().enumerate() {
                if i > 0 {
                    s.push_str(", ");
                }
                term(s, a, TermCtx::Top);
            }
            s.push(')');
        }
        Term::Dot(None) => s.push('.'),
        Term::Dot(Some(i)) => {
            let _ = write!(s, "._{i}");
        }
        Term::Neg(inner) => {
            s.push('-');
            // `-` is followed by `signed(summand)` in sums and by `signed(factor)` after `*`/`^`.
            let inner_ctx = match ctx {
                TermCtx::SignedFactor => TermCtx::SignedFactor,
                _ => TermCtx::SumRight,
            };
            term(s, inner, inner_ctx);
        }
        Term::Add(a, b) | Term::Sub(a, b) => {
            term(s, a, TermCtx::Top);
            s.push_str(if matches!(t, Term::Add(..)) { "+" } else { "-" });
            if matches!(**b, Term::Neg(_)) {
                // `a - -b` rather than `a--b` (KeYmaera X reads `--` as a game operator).
                s.push(' ');
            }
            term(s, b, TermCtx::SumRight);
        }
        Term::Mul(a, b) | Term::Div(a, b) => {
            term(s, a, TermCtx::Summand);
            s.push_str(if matches!(t, Term::Mul(..)) { "*" } else { "/" });
            term(s, b, TermCtx::SignedFactor);
        }
        Term::Pow(a, b) => {
            term(s, a, TermCtx::Base);
            s.push('^');
            term(s, b, TermCtx::SignedFactor);
        }
        Term::Differential(inner) => {
            s.push('(');
            if let Term::Neg(n) = &**inner {
                if matches!(**n, Term::Number(_)) {
                    // `(-5)'` would be the differential of the literal -5.
                    s.push_str("-(");
                    term(s, n, TermCtx::Top);
                    s.push_str("))'");
                    return;
                }
            }
            term(s, inner, TermCtx::Top);
            s.push_str(")'");
        }
        Term::Pair(a, b) => {
            s.push('(');
            term(s, a, TermCtx::Top);
            s.push_str(", ");
            // Right-nested pairs print flat: (a, b, c).
            let mut rest: &Term = b;
            while let Term::Pair(x, y) = rest {
                term(s, x, TermCtx::Top);
                s.push_str(", ");
                rest = y;
            }
            term(s, rest, TermCtx::Top);
            s.push(')');
        }
    }
}

/// Formula precedence levels, loosest first.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum FPrec {
    Equiv,
    Imply,
    Or,
    And,
    Unary,
}

fn fprec(f: &Formula) -> FPrec {
    match f {
        Formula::Equiv(..) => FPrec::Equiv,
        Formula::Imply(..) => FPrec::Imply,
        Formula::Or(..) => FPrec::Or,
        Formula::And(..) => FPrec::And,
        _ => FPrec::Unary,
    }
}

/// Prints `f` where the grammar expects a formula of level `min` (e.g. `Unary` for the body of
/// `!`, a quantifier or a modality).
fn formula(s: &mut String, f: &Formula, min: FPrec) {
    if fprec(f) < min {
        s.push('(');
        formula(s, f, FPrec::Equiv);
        s.push(')');
        return;
    }
    match f {
        Formula::True => s.push_str("true"),
        Formula::False => s.push_str("false"),
        Formula::Cmp(op, a, b) => {
            // Blanks keep `x < -y` from reading as `x <- y`.
            term(s, a, TermCtx::Top);
            s.push(' ');
            s.push_str(op.symbol());
            s.push(' ');
            term(s, b, TermCtx::Top);
        }
        Formula::Not(g) => {
            s.push('!');
            formula(s, g, FPrec::Unary);
        }
        Formula::And(..) | Formula::Or(..) | Formula::Imply(..) => {
            let (prec, op) = match f {
                Formula::And(..) => (FPrec::And, " & "),
                Formula::Or(..) => (FPrec::Or, " | "),
                _ => (FPrec::Imply, " -> "),
            };
            let mut cur = f;
            while let (Formula::And(l, r), FPrec::And)
            | (Formula::Or(l, r), FPrec::Or)
            | (Formula::Imply(l, r), FPrec::Imply) = (cur, prec)
            {
                // Left operands bind one level tighter (right associativity).
                formula(s, l, next_level(prec));
                s.push_str(op);
                cur = r;
            }
            formula(s, cur, prec);
        }
        Formula::Equiv(a, b) => {
            formula(s, a, FPrec::Imply);
            s.push_str(" <-> ");
            formula(s, b, FPrec::Imply);
        }
        Formula::Forall(vs, g) | Formula::Exists(vs, g) => {
            s.push_str(if matches!(f, Formula::Forall(..)) {
                "\\forall "
            } else {
                "\\exists "
            });
            s.push_str(&vs.join(", "));
            s.push(' ');
            quantified_body(s, g);
        }
        Formula::Box(p, g) => {
            s.push('[');
            program(s, p, PPrec::Choice);
            s.push(']');
            formula(s, g, FPrec::Unary);
        }
        Formula::Diamond(p, g) => {
            s.push('<');
            program(s, p, PPrec::Choice);
            s.push('>');
            formula(s, g, FPrec::Unary);
        }
        Formula::Pred(name, args) => {
            s.push_str(name);
            if let Some(args) = args {
                s.push('(');
                for (i, a) in args.iter().enumerate() {
                    if i > 0 {
                        s.push_str(", ");
                    }
                    term(s, a, TermCtx::Top);
                }
                s.push(')');
            }
        }
        Formula::Refines(a, b) | Formula::ProgEq(a, b) => {
            s.push('{');
            program(s, a, PPrec::Choice);
            s.push_str(if matches!(f, Formula::Refines(..)) {
                "} <= {"
            } else {
                "} == {"
            });
            program(s, b, PPrec::Choice);
            s.push('}');
        }
        Formula::Differential(g) => {
            s.push('(');
            formula(s, g, FPrec::Equiv);
            s.push_str(")'");
        }
    }
}

fn next_level(p: FPrec) -> FPrec {
    match p {
        FPrec::Equiv => FPrec::Imply,
        FPrec::Imply => FPrec::Or,
        FPrec::Or => FPrec::And,
        FPrec::And | FPrec::Unary => FPrec::Unary,
    }
}

/// Quantifier bodies are atoms; comparisons get parentheses for readability (`\forall x (x>0)`),
/// which parse back to the same tree.
fn quantified_body(s: &mut String, g: &Formula) {
    match g {
        Formula::Cmp(..) => {
            s.push('(');
            formula(s, g, FPrec::Equiv);
            s.push(')');
        }
        _ => formula(s, g, FPrec::Unary),
    }
}

#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum PPrec {
    Choice,
    Seq,
    Atomic,
}

fn pprec(p: &Program) -> PPrec {
    match p {
        Program::Choice(..) => PPrec::Choice,
        Program::Seq(..) => PPrec::Seq,
        _ => PPrec::Atomic,
    }
}

fn program(s: &mut String, p: &Program, min: PPrec) {
    if pprec(p) < min {
        s.push('{');
        program(s, p, PPrec::Choice);
        s.push('}');
        return;
    }
    match p {
        Program::Assign(x, e) => {
            s.push_str(x);
            s.push_str(":=");
            term(s, e, TermCtx::Top);
            s.push(';');
        }
        Program::AssignAny(x) => {
            s.push_str(x);
            s.push_str(":=*;");
        }
        Program::Test(q) => {
            s.push('?');
            if ends_with_program(q) {
                // In `?{a} <= {b};` the `;` would be read as the optional `;` after `{b}`.
                s.push('(');
                formula(s, q, FPrec::Equiv);
                s.push(')');
            } else {
                formula(s, q, FPrec::Equiv);
            }
            s.push(';');
        }
        Program::Ode(ode) => print_ode(s, ode),
        Program::Choice(..) => {
            let mut cur = p;
            while let Program::Choice(a, b) = cur {
                program(s, a, PPrec::Seq);
                s.push_str(" ++ ");
                cur = b;
            }
            program(s, cur, PPrec::Seq);
        }
        Program::Seq(..) => {
            let mut cur = p;
            while let Program::Seq(a, b) = cur {
                program(s, a, PPrec::Atomic);
                s.push(' ');
                cur = b;
            }
            program(s, cur, PPrec::Atomic);
        }
        Program::Loop(body, ann) => {
            s.push('{');
            program(s, body, PPrec::Choice);
            s.push_str("}*");
            annotations(s, ann);
        }
        Program::If(q, a, b) => {
            s.push_str("if (");
            formula(s, q, FPrec::Equiv);
            s.push_str(") {");
            program(s, a, PPrec::Choice);
            s.push('}');
            if let Some(b) = b {
                s.push_str(" else {");
                program(s, b, PPrec::Choice);
                s.push('}');
            }
        }
        Program::Const(a) => {
            s.push_str(a);
            s.push(';');
        }
    }
}

/// Does the printed formula end with a program (the right operand of a program comparison)?
fn ends_with_program(f: &Formula) -> bool {
    let mut cur = f;
    loop {
        match cur {
            Formula::Refines(..) | Formula::ProgEq(..) => return true,
            Formula::And(_, g)
            | Formula::Or(_, g)
            | Formula::Imply(_, g)
            | Formula::Equiv(_, g)
            | Formula::Not(g)
            | Formula::Forall(_, g)
            | Formula::Exists(_, g)
            | Formula::Box(_, g)
            | Formula::Diamond(_, g) => cur = g,
            _ => return false,
        }
    }
}

fn print_ode(s: &mut String, ode: &OdeSystem) {
    s.push('{');
    for (i, (x, e)) in ode.equations.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        s.push_str(x);
        s.push_str("'=");
        term(s, e, TermCtx::Top);
    }
    if let Some(q) = &ode.domain {
        s.push_str(" & ");
        formula(s, q, FPrec::Equiv);
    }
    s.push('}');
    annotations(s, &ode.annotations);
}

fn annotations(s: &mut String, ann: &[Annotation]) {
    for a in ann {
        let (kw, fs) = match a {
            Annotation::Invariant(fs) => ("@invariant(", fs),
            Annotation::Variant(fs) => ("@variant(", fs),
        };
        s.push_str(kw);
        for (i, f) in fs.iter().enumerate() {
            if i > 0 {
                s.push_str(", ");
            }
            formula(s, f, FPrec::Equiv);
        }
        s.push(')');
    }
}

// ----- archives ------------------------------------------------------------------------------

fn params(s: &mut String, ps: &Option<Vec<Param>>) {
    if let Some(ps) = ps {
        s.push('(');
        for (i, p) in ps.iter().enumerate() {
            if i > 0 {
                s.push_str(", ");
            }
            s.push_str(p.sort.keyword());
            if let Some(n) = &p.name {
                s.push(' ');
                s.push_str(n);
            }
        }
        s.push(')');
    }
}

pub fn print_definition(d: &Definition) -> String {
    let mut s = String::new();
    if matches!(d.body, Some(DefBody::Implicit(_))) {
        s.push_str("implicit ");
    }
    s.push_str(d.sort.keyword());
    s.push(' ');
    s.push_str(&d.name);
    if let Some(i) = &d.interpretation {
        s.push_str("<<");
        formula(&mut s, i, FPrec::Equiv);
        s.push_str(">>");
    }
    params(&mut s, &d.params);
    match &d.body {
        None => {}
        Some(DefBody::Term(t)) => {
            s.push_str(" = ");
            term(&mut s, t, TermCtx::Top);
        }
        Some(DefBody::Formula(f)) => {
            s.push_str(" <-> ");
            formula(&mut s, f, FPrec::Equiv);
        }
        Some(DefBody::Program(p)) => {
            s.push_str(" ::= {");
            program(&mut s, p, PPrec::Choice);
            s.push('}');
        }
        Some(DefBody::Implicit(p)) => {
            s.push_str(" = {");
            program(&mut s, p, PPrec::Choice);
            s.push('}');
        }
    }
    s.push(';');
    s
}

fn definitions_block(s: &mut String, defs: &[Definition]) {
    if defs.is_empty() {
        return;
    }
    s.push_str("Definitions\n");
    for d in defs {
        s.push_str("  ");
        if d.imported {
            s.push_str(&format!(
                "import {}.{};",
                crate::archive::library::PACKAGE,
                d.name
            ));
        } else {
            s.push_str(&print_definition(d));
        }
        s.push('\n');
    }
    s.push_str("End.\n");
}

pub fn print_entry(e: &Entry) -> String {
    let mut s = String::new();
    s.push_str(e.kind.keyword());
    s.push(' ');
    if let Some(l) = &e.label {
        s.push_str(l);
        s.push_str(": ");
    }
    let _ = writeln!(s, "\"{}\"", e.name);
    for m in &e.meta {
        let _ = writeln!(s, "{} \"{}\".", m.key, m.value);
    }
    if !e.program_vars.is_empty() {
        s.push_str("ProgramVariables\n");
        for v in &e.program_vars {
            let _ = writeln!(s, "  {} {};", v.sort.keyword(), v.name);
        }
        s.push_str("End.\n");
    }
    definitions_block(&mut s, &e.definitions);
    s.push_str("Problem\n  ");
    match &e.exercise {
        Some(text) => s.push_str(text),
        None => s.push_str(&print_formula(&e.problem)),
    }
    s.push_str("\nEnd.\n");
    for t in &e.tactics {
        s.push_str("Tactic ");
        if let Some(n) = &t.name {
            let _ = write!(s, "\"{n}\"");
        }
        let _ = writeln!(s, "\n  {}\nEnd.", t.text);
    }
    s.push_str("End.\n");
    s
}

pub fn print_archive(a: &Archive) -> String {
    let mut s = String::new();
    if let Some(p) = &a.package {
        let _ = writeln!(s, "package {p}\n");
    }
    definitions_block(&mut s, &a.shared_definitions);
    for (i, e) in a.entries.iter().enumerate() {
        if i > 0 || !a.shared_definitions.is_empty() {
            s.push('\n');
        }
        s.push_str(&print_entry(e));
    }
    s
}

impl fmt::Display for Term {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&print_term(self))
    }
}
impl fmt::Display for Formula {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&print_formula(self))
    }
}
impl fmt::Display for Program {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&print_program(self))
    }
}
impl fmt::Display for Archive {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&print_archive(self))
    }
}
