//! Whole archives in KeYmaera X style: structure, round trip, expansion, checks, errors.

use logic::archive::{DefBody, EntryKind, Sort};
use logic::ast::{Annotation, Formula, Program};
use logic::printer::{print_archive, print_formula};
use logic::{parse_archive, parse_formula, Archive};
use std::path::PathBuf;

fn data(name: &str) -> (String, String) {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    let src = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    (p.display().to_string(), src)
}

fn load(name: &str) -> Archive {
    let (file, src) = data(name);
    parse_archive(&file, &src).unwrap_or_else(|e| panic!("{}", e.render()))
}

const GOOD: &[&str] = &[
    "basic_tutorial.kyx",
    "acc_follower.kyx",
    "bouncing_ball.kyx",
    "shared_unicode.kyx",
    "library_features.kyx",
];

/// The project's highway model (written by the lead) is part of the repository.
fn model() -> Option<(String, String)> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/highway/abz25.kyx");
    std::fs::read_to_string(&p)
        .ok()
        .map(|s| (p.display().to_string(), s))
}

#[test]
fn basic_tutorial_structure() {
    let a = load("basic_tutorial.kyx");
    assert_eq!(a.entries.len(), 3);
    let e = &a.entries[0];
    assert_eq!(e.kind, EntryKind::ArchiveEntry);
    assert_eq!(e.name, "Basic Examples/00: Drive forward");
    assert_eq!(e.meta.len(), 3);
    assert_eq!(e.meta[1].key, "Title");
    assert_eq!(e.meta[1].value, "Forward driving car");
    let vars: Vec<&str> = e.program_vars.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(vars, ["x", "v", "a"]);
    assert_eq!(e.definitions.len(), 2);
    assert_eq!(e.tactics.len(), 2);
    assert_eq!(
        e.tactics[0].name.as_deref(),
        Some("Proof 00: Drive forward")
    );
    assert!(e.tactics[0]
        .text
        .starts_with("implyR(1) ; loop(\"v>=0\", 1)"));
    assert!(e.tactics[0].text.ends_with(')'));
    assert_eq!(e.tactics[1].text, "auto");
    // The loop keeps its invariant.
    let Formula::Imply(_, post) = &e.problem else {
        panic!("not an implication")
    };
    let Formula::Box(prog, _) = &**post else {
        panic!("not a box")
    };
    let Program::Loop(_, ann) = &**prog else {
        panic!("not a loop")
    };
    assert_eq!(
        ann,
        &vec![Annotation::Invariant(vec![parse_formula("v>=0").unwrap()])]
    );
    // Entry 01 has HP definitions; entry 02 has no declarations at all.
    let e1 = &a.entries[1];
    assert!(matches!(
        e1.definition("ctrl").unwrap().body,
        Some(DefBody::Program(_))
    ));
    assert_eq!(e1.program_vars.len(), 4);
    assert!(a.entries[2].program_vars.is_empty());
}

#[test]
fn labels_kinds_and_metadata() {
    let a = load("acc_follower.kyx");
    let e = &a.entries[0];
    assert_eq!(e.label.as_deref(), Some("acc"));
    assert_eq!(e.meta[0].key, "Author");
    assert!(e.tactics[0].text.contains("\"End.\""));
    let b = load("bouncing_ball.kyx");
    assert_eq!(b.entries[0].kind, EntryKind::Theorem);
    assert_eq!(b.entries[0].label.as_deref(), Some("ball"));
    let s = load("shared_unicode.kyx");
    assert_eq!(s.shared_definitions.len(), 8);
    assert_eq!(s.entries.len(), 3);
    assert_eq!(s.entries[0].kind, EntryKind::Lemma);
    assert_eq!(s.entries[2].kind, EntryKind::Exercise);
    let abs = s.entries[2].definition("abs").unwrap();
    assert!(abs.interpretation.is_some());
    assert_eq!(abs.arity(), 1);
    assert!(matches!(
        s.entries[2].definition("expo").unwrap().body,
        Some(DefBody::Implicit(_))
    ));
    assert_eq!(s.entries[0].definition("pos").unwrap().sort, Sort::Bool);
}

#[test]
fn ode_domain_and_invariant() {
    let a = load("bouncing_ball.kyx");
    let p = &a.entries[0].problem;
    let printed = print_formula(p);
    assert!(
        printed.contains("{x'=v, v'=-g & x >= 0}@invariant(2*g*x <= 2*g*H-v^2)"),
        "{printed}"
    );
}

#[test]
fn round_trip_all_archives() {
    let mut files: Vec<(String, String)> = GOOD.iter().map(|n| data(n)).collect();
    files.extend(model());
    for (file, src) in files {
        let a = parse_archive(&file, &src).unwrap_or_else(|e| panic!("{}", e.render()));
        let printed = print_archive(&a);
        let b = parse_archive("printed.kyx", &printed)
            .unwrap_or_else(|e| panic!("{file}: reprint does not parse\n{}", e.render()));
        assert_eq!(a, b, "{file}: reprint differs");
        // Printing is a fixpoint after one round.
        assert_eq!(print_archive(&b), printed, "{file}");
    }
}

#[test]
fn all_archives_check_and_expand() {
    let mut files: Vec<(String, String)> = GOOD.iter().map(|n| data(n)).collect();
    files.extend(model());
    for (file, src) in files {
        let a = parse_archive(&file, &src).unwrap();
        for e in &a.entries {
            e.check()
                .unwrap_or_else(|d| panic!("{file}/{}: {}", e.name, d.render()));
            let x = e
                .expanded_problem()
                .unwrap_or_else(|d| panic!("{file}/{}: {}", e.name, d.render()));
            // No defined predicate or program survives expansion.
            let s = print_formula(&x);
            for d in e.all_definitions() {
                if matches!(d.body, Some(DefBody::Formula(_) | DefBody::Program(_))) {
                    let used = s
                        .split(|c: char| !c.is_ascii_alphanumeric() && c != '_')
                        .any(|w| w == d.name);
                    assert!(!used, "{file}/{}: `{}` left in {s}", e.name, d.name);
                }
            }
        }
    }
}

#[test]
fn expansion_substitutes_arguments() {
    let a = load("shared_unicode.kyx");
    let e = &a.entries[2];
    let x = e.expanded_problem().unwrap();
    let s = print_formula(&x);
    // cube(x) = x * sq(x) = x * (x*x); bothPos(x, K) = x > 0 & 2.5 > 0.
    assert!(s.contains("x*(x*x) > x*x"), "{s}");
    assert!(s.contains("x > 0 & 2.5 > 0"), "{s}");
    // Interpreted and implicit functions stay symbols.
    assert!(s.contains("abs(x) = x") && s.contains("expo(x) > 0"), "{s}");
    let pred = e.expand_predicate("bothPos", &[logic::Term::var("y"), logic::Term::int(1)]);
    assert_eq!(pred.unwrap(), parse_formula("y > 0 & 1 > 0").unwrap());
}

fn entry_err(src: &str) -> logic::Diagnostic {
    let a = parse_archive("e.kyx", src).unwrap_or_else(|e| panic!("{}", e.render()));
    a.entries[0].expanded_problem().unwrap_err()
}

#[test]
fn capture_avoiding_expansion() {
    let src = r"ArchiveEntry 't'
Definitions Bool p(Real x) <-> \exists y (y > x); End.
ProgramVariables Real y; End.
Problem p(y+1) End.
End.";
    let src = src.replace('\'', "\"");
    let a = parse_archive("c.kyx", &src).unwrap();
    let x = a.entries[0].expanded_problem().unwrap();
    assert_eq!(x, parse_formula("\\exists y_0 (y_0 > y+1)").unwrap());
    // Capture by a program cannot be renamed away: a located error instead.
    let src = "ArchiveEntry \"t\"\nDefinitions Bool q(Real z) <-> [y:=0;] z > y; End.\nProgramVariables Real y; End.\nProblem q(y) End.\nEnd.";
    let d = entry_err(src);
    assert!(d.message.contains("captured"), "{}", d.message);
    assert_eq!(d.line_col().0, 2);
}

#[test]
fn cyclic_definitions_are_reported() {
    let src = "ArchiveEntry \"t\"\nDefinitions\n  Bool p() <-> q();\n  Bool q() <-> p();\nEnd.\nProblem p() End.\nEnd.";
    let d = entry_err(src);
    assert!(d.message.contains("cyclic definition"), "{}", d.message);
    assert!(d.message.contains("p -> q -> p"), "{}", d.message);
}

/// Each check error names the problem and points at the offending name.
#[test]
fn sort_errors_are_located() {
    let cases: &[(&str, &str, &str)] = &[
        ("Problem x > 0 & y > 0 End.", "undeclared variable `y`", "y"),
        ("Problem f(x) > 0 End.", "unknown function symbol `f`", "f"),
        ("Problem g(x, x) > 0 End.", "wrong number of arguments", "g"),
        ("Problem x > 0 & A End.", "term used as formula", "A"),
        ("Problem x > 0 & x End.", "term used as formula", "x"),
        ("Problem [A := 1;] x > 0 End.", "cannot assign to `A`", "A"),
        ("Problem [{A' = 1}] x > 0 End.", "cannot assign to `A`", "A"),
        (
            "Problem p(x) + 1 > 0 End.",
            "predicate `p` used as a term",
            "p",
        ),
        ("Problem [a;] x > 0 End.", "unknown program `a`", "a"),
        ("Problem p(x, x) End.", "wrong number of arguments", "p"),
        ("Problem \\forall A (A > 0) End.", "cannot quantify", "A"),
    ];
    for (problem, msg, name) in cases {
        let src = format!(
            "ArchiveEntry \"t\"\nDefinitions\n  Real A;\n  Real g(Real u);\n  Bool p(Real u) <-> u > 0;\nEnd.\nProgramVariables Real x; End.\n{problem}\nEnd."
        );
        let a = parse_archive("s.kyx", &src).unwrap();
        let d = a.entries[0].check().unwrap_err();
        assert!(d.message.contains(msg), "{problem}: {}", d.message);
        assert_eq!(&src[d.span.clone()], *name, "{problem}: {}", d.message);
        assert_eq!(d.line_col().0, 8, "{problem}");
        assert!(d.render().contains("s.kyx:8:"), "{}", d.render());
    }
}

#[test]
fn parse_errors_are_located() {
    let cases: &[(&str, (usize, usize), &str)] = &[
        (
            "ArchiveEntry \"t\"\nProblem x > End.\nEnd.",
            (2, 13),
            "expected",
        ),
        ("ArchiveEntry \"t\"\nProblem x > 0\nEnd", (3, 4), "`.`"),
        (
            "ArchiveEntry \"t\"\nProblem x>0 End.\nTactic \"open\" implyR(1)\n",
            (3, 1),
            "unterminated Tactic",
        ),
        (
            "ArchiveEntry a: \"t\"\nProblem x>0 End.\nEnd b.",
            (3, 5),
            "entry label `a`",
        ),
        (
            "ArchiveEntry \"t\"\nProgramVariables Real x; Real x; End.\nProblem x>0 End.\nEnd.",
            (2, 31),
            "declared more than once",
        ),
        (
            "ArchiveEntry \"t\"\nProblem x_y > 0 End.\nEnd.",
            (2, 9),
            "disallowed identifier",
        ),
        (
            "ArchiveEntry \"t\"\nProblem x > 0 End.\nEnd.\nArchiveEntry \"u\" Problem true",
            (4, 30),
            "expected",
        ),
    ];
    for (src, lc, msg) in cases {
        let e = parse_archive("p.kyx", src).unwrap_err();
        assert!(e.message.contains(msg), "{src}: {}", e.message);
        assert_eq!(e.line_col(), *lc, "{src}: {}", e.message);
    }
}

#[test]
fn metadata_between_blocks_and_tactics() {
    let src = "SharedDefinitions Real A; End.\nTheorem \"m\"\nTitle \"t\".\nProgramVariables Real x; End.\nDescription \"d\".\nProblem x > A End.\nTactic \"a\" auto End.\nSee \"s\".\nTactic \"b\" QE End.\nCitation \"c\".\nEnd.";
    let a = parse_archive("m.kyx", src).unwrap();
    let e = &a.entries[0];
    let keys: Vec<&str> = e.meta.iter().map(|m| m.key.as_str()).collect();
    assert_eq!(keys, ["Title", "Description", "See", "Citation"]);
    assert_eq!(e.tactics.len(), 2);
    assert_eq!(a.shared_definitions.len(), 1);
    e.check().unwrap();
}

#[test]
fn old_is_allowed_in_annotations_only() {
    let ok = "ArchiveEntry \"o\"\nProgramVariables Real x; End.\nProblem [{x'=1}@invariant(x >= old(x))] x >= 0 End.\nEnd.";
    parse_archive("o.kyx", ok).unwrap().entries[0]
        .check()
        .unwrap();
    let bad = "ArchiveEntry \"o\"\nProgramVariables Real x; End.\nProblem old(x) >= 0 End.\nEnd.";
    let d = parse_archive("o.kyx", bad).unwrap().entries[0]
        .check()
        .unwrap_err();
    assert!(
        d.message.contains("unknown function symbol `old`"),
        "{}",
        d.message
    );
}

#[test]
fn bare_formula_and_lone_problem_are_one_entry() {
    let a = parse_archive("f.kyx", "x > 0 -> [x:=x+1;] x > 0").unwrap();
    assert_eq!(a.entries.len(), 1);
    let b = parse_archive("g.kyx", "ProgramVariables Real x; End.\nProblem x > 0 End.").unwrap();
    assert_eq!(b.entries[0].program_vars.len(), 1);
    b.entries[0].check().unwrap();
}

#[test]
fn free_and_bound_variables() {
    use logic::symbols::{bound_vars, free_vars, must_bound_vars, program_free_vars, VarSet};
    let f = parse_formula("\\forall y (y > x) & [x:=z; {v'=a & v>=0}] x > v + w").unwrap();
    assert_eq!(free_vars(&f), VarSet::from_names(["x", "z", "v", "a", "w"]));
    let p = logic::parse_program("{x'=v, v'=a & v>=0}").unwrap();
    assert_eq!(bound_vars(&p), VarSet::from_names(["x", "x'", "v", "v'"]));
    assert_eq!(program_free_vars(&p), VarSet::from_names(["x", "v", "a"]));
    let c = logic::parse_program("x:=1; ++ y:=2; x:=3;").unwrap();
    assert_eq!(must_bound_vars(&c), VarSet::from_names(["x"]));
    assert_eq!(bound_vars(&c), VarSet::from_names(["x", "y"]));
    let l = logic::parse_program("{x:=x+y;}*").unwrap();
    assert!(must_bound_vars(&l).is_empty());
    let s = logic::parse_program("x:=1; y:=x+z;").unwrap();
    assert_eq!(program_free_vars(&s), VarSet::from_names(["z"]));
    assert!(bound_vars(&logic::parse_program("a;").unwrap()).top);
    let d = parse_formula("(x*y)' = 0").unwrap();
    assert_eq!(free_vars(&d), VarSet::from_names(["x", "y", "x'", "y'"]));
}

#[test]
fn legacy_syntax_mode() {
    let (file, src) = data("legacy_stopsign.kyx");
    // The current-syntax parser rejects it with a located error...
    let e = logic::archive::parse_archive_current(&file, &src).unwrap_err();
    assert_eq!(e.line_col(), (2, 10), "{}", e.message);
    assert!(e.message.contains("legacy"), "{}", e.message);
    // ...the legacy mode reads it, and so does the default reader, which detects the syntax.
    let a = logic::archive::parse_archive_legacy(&file, &src)
        .unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(parse_archive(&file, &src).unwrap(), a);
    let e = &a.entries[0];
    assert_eq!(e.program_vars.len(), 4);
    assert_eq!(e.definitions.len(), 5);
    assert_eq!(e.definition("safe").unwrap().arity(), 2);
    assert_eq!(e.definition("safe").unwrap().sort, Sort::Bool);
    e.check().unwrap();
    assert_eq!(logic::expand::collect_invariants(&e.problem).len(), 1);
    // Printed in the current syntax, it parses with the normal parser to the same tree.
    let printed = print_archive(&a);
    assert_eq!(parse_archive("p.kyx", &printed).unwrap(), a);
    // Legacy entries with a dotted name and tactic header.
    let src = "Lemma \"l\".\nProgramVariables. R x. End.\nProblem. x>0 -> x>=0 End.\nTactic \"t\". implyR(1); QE End.\nEnd.";
    let l = logic::archive::parse_archive_legacy("l.kyx", src).unwrap();
    assert_eq!(l.entries[0].tactics[0].text, "implyR(1); QE");
    assert_eq!(l.entries[0].kind, EntryKind::Lemma);
}

/// Trees as deep as the parser accepts can be checked, expanded, printed and compared on an
/// ordinary (2 MiB) test thread.
#[test]
fn deepest_accepted_trees_are_processed() {
    let wrap = |kind: &str, n: usize| match kind {
        "!" => format!("{}(x > 0)", "!".repeat(n)),
        "-" => format!("{}x > 0", "-".repeat(n)),
        "(" => format!("{}x{} > 0", "(".repeat(n), ")".repeat(n)),
        _ => format!("{}x > 0", "[x:=1;]".repeat(n)),
    };
    for kind in ["!", "-", "(", "["] {
        // The deepest nesting of this kind that still parses.
        let n = (1..400)
            .take_while(|&n| logic::parse_formula(&wrap(kind, n)).is_ok())
            .last()
            .unwrap();
        assert!(n >= 50, "{kind}: only {n} levels accepted");
        let src = format!(
            "ArchiveEntry \"deep\"\nProgramVariables Real x; End.\nProblem {} End.\nEnd.",
            wrap(kind, n)
        );
        let a = parse_archive("deep.kyx", &src).unwrap_or_else(|e| panic!("{}", e.render()));
        let e = &a.entries[0];
        e.check().unwrap();
        let x = e.expanded_problem().unwrap();
        assert_eq!(x, e.problem);
        let printed = print_archive(&a);
        assert_eq!(parse_archive("p.kyx", &printed).unwrap(), a, "{kind}");
        let _ = logic::symbols::free_vars(&x);
    }
}

/// KeYmaera X rejects an ODE that writes a variable twice; the error points at the second `x'`.
#[test]
fn ode_writing_a_variable_twice_is_rejected() {
    for src in [
        "x = 0 -> [{x' = 1, x' = -1}] x = 0",
        "[{x' = v, v' = a, x' = 2 & v >= 0}] x >= 0",
    ] {
        let e = parse_formula(src).unwrap_err();
        assert!(
            e.message.contains("appears twice in one ODE"),
            "{}",
            e.message
        );
        let col = e.line_col().1;
        assert_eq!(&src[col - 1..col + 1], "x'", "{src}: {}", e.message);
    }
    let e = parse_archive(
        "d.kyx",
        "ArchiveEntry \"d\"\n ProgramVariables Real x; End.\n Problem [{x'=1, x'=2}]x>0 End.\nEnd.",
    )
    .unwrap_err();
    assert_eq!(e.line_col(), (3, 18), "{}", e.message);
    // Distinct variables are fine.
    parse_formula("[{x' = v, v' = a}] x >= 0").unwrap();
}

/// One name, one symbol: an entry may not use `x` both as a variable and as the constant `x()`
/// (nor as a function, predicate or program of another kind), as in KeYmaera X.
#[test]
fn one_name_is_one_symbol() {
    for (problem, at) in [
        ("x() = x", "x"),
        ("x() = 0 -> [x := *;] x = 0", "x"),
        ("\\forall x (x > 0) -> x() > 0", "x"),
        ("f(x) > 0 & f > 0", "f"),
        ("p() & p(x)", "p"),
        ("[a;]true & a > 0", "a"),
        ("P & P() ", "P"),
    ] {
        let src = format!("ArchiveEntry \"k\"\n Problem {problem} End.\nEnd.");
        let a = parse_archive("k.kyx", &src).unwrap_or_else(|e| panic!("{}", e.render()));
        let e = a.entries[0].check().unwrap_err();
        assert!(
            e.message.contains("is used both as"),
            "{problem}: {}",
            e.message
        );
        assert!(
            e.message.contains(&format!("`{at}`")),
            "{problem}: {}",
            e.message
        );
        assert_eq!(e.line_col().0, 2, "{problem}");
    }
    // With ProgramVariables, a variable applied as a function is an error too.
    let src = "ArchiveEntry \"k\"\n ProgramVariables Real x; End.\n Problem x() = x End.\nEnd.";
    let e = parse_archive("k.kyx", src).unwrap().entries[0]
        .check()
        .unwrap_err();
    assert!(
        e.message.contains("is a variable, not a function"),
        "{}",
        e.message
    );
    // Uses of one kind are fine.
    for ok in [
        "x() = 0 -> x() >= 0",
        "f(x) > f(y)",
        "x = 0 -> [x := *;] x = 0",
    ] {
        let src = format!("ArchiveEntry \"k\"\n Problem {ok} End.\nEnd.");
        parse_archive("k.kyx", &src).unwrap().entries[0]
            .check()
            .unwrap();
    }
}

/// A constant declared `Real A;` may be written `A` or `A()`: the same symbol, one spelling
/// after expansion (so the prover, the SMT translation and evaluation see one symbol).
#[test]
fn declared_constants_have_one_spelling_after_expansion() {
    let src = "ArchiveEntry \"c\"\n Definitions Real A; Real B(); Real f(Real x) = x + A(); End.\n \
               ProgramVariables Real x; End.\n Problem A() > 0 & B > 0 -> [x := f(x);] x > A End.\nEnd.";
    let a = parse_archive("c.kyx", src).unwrap_or_else(|e| panic!("{}", e.render()));
    let x = a.entries[0].expanded_problem().unwrap();
    assert_eq!(
        x,
        parse_formula("A > 0 & B > 0 -> [x := x + A;] x > A").unwrap()
    );
}
