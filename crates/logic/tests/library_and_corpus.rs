//! KeYmaera X's library (`import kyx.math...`), shared and entry definitions merged as KeYmaera X
//! merges them, syntax detection, and the KeYmaera X example corpus in `../shared/kyx-corpus`.

use logic::archive::{parse_archive_current, read_archive, Syntax};
use logic::printer::print_archive;
use logic::{parse_archive, Archive};
use std::path::PathBuf;

fn ok(src: &str) -> Archive {
    parse_archive("t.kyx", src).unwrap_or_else(|e| panic!("{}", e.render()))
}

fn err(src: &str) -> String {
    match parse_archive("t.kyx", src) {
        Ok(a) => match a.entries.iter().try_for_each(|e| e.check()) {
            Ok(()) => panic!("accepted:\n{src}"),
            Err(d) => d.message,
        },
        Err(d) => d.message,
    }
}

fn round_trip(a: &Archive) {
    let printed = print_archive(a);
    let again = parse_archive_current("printed.kyx", &printed).unwrap_or_else(|e| {
        panic!(
            "the printed archive does not parse: {}\n{printed}",
            e.render()
        )
    });
    assert_eq!(&again, a, "printed:\n{printed}");
}

#[test]
fn imports_bring_the_library_definitions() {
    let a = ok("ArchiveEntry \"a\"\nDefinitions\n  import kyx.math.{abs,min};\n  import kyx.math.max;\nEnd.\nProgramVariables Real x; End.\nProblem abs(x) >= 0 & min(x,1) <= max(x,1) End.\nEnd.");
    let e = &a.entries[0];
    let names: Vec<&str> = e.definitions.iter().map(|d| d.name.as_str()).collect();
    assert_eq!(names, ["abs", "min", "max"]);
    assert!(e.definitions.iter().all(|d| d.imported));
    assert!(e
        .definitions
        .iter()
        .all(logic::library::is_library_definition));
    e.check().unwrap();
    round_trip(&a);
    // `*` imports every symbol of the library; the printed archive imports them one by one.
    let all = ok(
        "ArchiveEntry \"a\"\nDefinitions import kyx.math.*; End.\nProblem abs(-1) = 1 End.\nEnd.",
    );
    assert_eq!(
        all.entries[0].definitions.len(),
        logic::library::kyx_math().len()
    );
    round_trip(&all);
    // The same name twice is the same definition once.
    let twice = ok("ArchiveEntry \"a\"\nDefinitions import kyx.math.abs; import kyx.math.{abs}; End.\nProblem abs(-1) = 1 End.\nEnd.");
    assert_eq!(twice.entries[0].definitions.len(), 1);
}

#[test]
fn bad_imports_are_errors() {
    let m = err(
        "ArchiveEntry \"a\"\nDefinitions import kyx.math.absolute; End.\nProblem true End.\nEnd.",
    );
    assert!(m.contains("has no `absolute`"), "{m}");
    let m =
        err("ArchiveEntry \"a\"\nDefinitions import kyx.maths.abs; End.\nProblem true End.\nEnd.");
    assert!(m.contains("unknown library `kyx.maths`"), "{m}");
    // A name imported and defined in the same block has two meanings there.
    let m = err("ArchiveEntry \"a\"\nDefinitions import kyx.math.abs; Real abs(Real x) = x; End.\nProblem true End.\nEnd.");
    assert!(m.contains("`abs`") && m.contains("more than once"), "{m}");
    let m = err("ArchiveEntry \"a\"\nDefinitions Real abs(Real x) = x; import kyx.math.abs; End.\nProblem true End.\nEnd.");
    assert!(m.contains("imported, but the block also defines it"), "{m}");
    // Without an import, `abs` is undeclared (current syntax).
    let m =
        err("ArchiveEntry \"a\"\nProgramVariables Real x; End.\nProblem abs(x) >= 0 End.\nEnd.");
    assert!(m.contains("abs"), "{m}");
}

#[test]
fn entry_definitions_take_precedence_over_shared_ones() {
    let src = "Definitions\n  Real c = 1;\n  Real d = 2;\nEnd.\n\
               ArchiveEntry \"uses shared\"\nProblem c = 1 & d = 2 End.\nEnd.\n\
               ArchiveEntry \"redefines c\"\nDefinitions Real c = 3; End.\nProblem c = 3 & d = 2 End.\nEnd.";
    let a = ok(src);
    for e in &a.entries {
        e.check().unwrap();
        assert_eq!(e.all_definitions().filter(|d| d.name == "c").count(), 1);
    }
    let expanded = a.entries[1].expanded_problem().unwrap();
    assert_eq!(logic::printer::print_formula(&expanded), "3 = 3 & 2 = 2");
    let first = a.entries[0].expanded_problem().unwrap();
    assert_eq!(logic::printer::print_formula(&first), "1 = 1 & 2 = 2");
    round_trip(&a);
    // Duplicates within one block stay errors, in the shared block and in an entry's.
    let m =
        err("Definitions Real c = 1; Real c = 2; End.\nArchiveEntry \"a\" Problem true End. End.");
    assert!(m.contains("`c`") && m.contains("more than once"), "{m}");
    let m = err(
        "ArchiveEntry \"a\"\nDefinitions Real c = 1; Real c = 2; End.\nProblem true End.\nEnd.",
    );
    assert!(m.contains("`c`") && m.contains("more than once"), "{m}");
    // A definition may not share its name with a program variable.
    let m = err("Definitions Real x = 1; End.\nArchiveEntry \"a\"\nProgramVariables Real x; End.\nProblem true End.\nEnd.");
    assert!(m.contains("`x`"), "{m}");
}

#[test]
fn legacy_archives_are_detected_and_get_their_builtins() {
    let src = "Functions.\n  R b.\nEnd.\nProgramVariables.\n  R x.\nEnd.\nProblem.\n  b > 0 -> abs(x) >= 0 & max(x, b) >= b\nEnd.";
    let a = parse_archive("old.kyx", src).unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(a, read_archive("old.kyx", src, Syntax::Legacy).unwrap());
    assert!(parse_archive_current("old.kyx", src).is_err());
    let e = &a.entries[0];
    let imported: Vec<&str> = e
        .definitions
        .iter()
        .filter(|d| d.imported)
        .map(|d| d.name.as_str())
        .collect();
    assert_eq!(imported, ["abs", "max"], "used builtins only");
    e.check().unwrap();
    // Printed in the current syntax it imports them and reads back the same.
    let printed = print_archive(&a);
    assert!(printed.contains("import kyx.math.abs;"), "{printed}");
    round_trip(&a);
    // A current-syntax file is not read as legacy just because a comment says `Problem.`.
    let cur = "/* Problem. */ ArchiveEntry \"a\" ProgramVariables Real x; End. Problem x>=0 -> x>=0 End. End.";
    assert_eq!(ok(cur), parse_archive_current("c.kyx", cur).unwrap());
}

#[test]
fn library_packages_and_ode_definitions_parse() {
    let lib = ok("package kyx.math\n\nDefinitions\n  Real abs<< (x < 0 & ._0 = -(x)) | (x >= 0 & ._0 = x) >>(Real x);\n  implicit Real exp(Real t) = {{exp:=1;}; {exp'=exp}};\nEnd.\n");
    assert_eq!(lib.package.as_deref(), Some("kyx.math"));
    assert!(lib.entries.is_empty());
    round_trip(&lib);
    // `HP a ::= { x'=v, v'=a };`: the definition's braces are the ODE's.
    let a = ok("ArchiveEntry \"a\"\nDefinitions HP motion ::= { x'=v, v'=-1 & v>=0 }; End.\nProgramVariables Real x, v; End.\nProblem [motion;] v>=0 End.\nEnd.");
    a.entries[0].check().unwrap();
    round_trip(&a);
    // Differential inequalities are not KeYmaera X syntax: a clear, located error.
    let e = parse_archive(
        "t.kyx",
        "ArchiveEntry \"a\" ProgramVariables Real x, v; End. Problem [{x'=v, v'<=2}]x>=0 End. End.",
    )
    .unwrap_err();
    assert!(
        e.message.contains("differential inequality `v' <=`"),
        "{}",
        e.message
    );
}

/// Archives of the corpus that are refused on purpose, with the reason the error must give.
const REFUSED: &[(&str, &str)] = &[(
    "examples__tutorials__sttt__example8.kyx",
    "differential inequality",
)];

#[test]
fn keymaerax_corpus_parses_checks_and_round_trips() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/kyx-corpus");
    let Ok(list) = std::fs::read_dir(&dir) else {
        eprintln!(
            "SKIP: {} is absent (the KeYmaera X corpus lives in ../shared)",
            dir.display()
        );
        return;
    };
    let mut files: Vec<PathBuf> = list
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "kyx"))
        .collect();
    files.sort();
    assert!(files.len() >= 34, "{} archives", files.len());
    let mut entries = 0;
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let src = std::fs::read_to_string(f).unwrap();
        let parsed = parse_archive(&name, &src);
        if let Some((_, why)) = REFUSED.iter().find(|(n, _)| *n == name) {
            let e = parsed.expect_err(&name);
            assert!(e.message.contains(why), "{name}: {}", e.message);
            continue;
        }
        let a = parsed.unwrap_or_else(|e| panic!("{name}: {}", e.render()));
        for e in &a.entries {
            e.check()
                .unwrap_or_else(|d| panic!("{name}: {}: {}", e.name, d.render()));
            e.expanded_problem()
                .unwrap_or_else(|d| panic!("{name}: {}: {}", e.name, d.render()));
            entries += 1;
        }
        round_trip(&a);
    }
    eprintln!(
        "{} archives, {} refused as KeYmaera X refuses them, {entries} entries checked",
        files.len(),
        REFUSED.len()
    );
}

/// `abs`, `min` and `max` after expansion: exact values by their case definitions, and interval
/// enclosures that contain the exact value (sampled over a grid of boxes).
#[test]
fn interpreted_abs_min_max_evaluate_exactly_and_enclose() {
    use logic::eval::{eval_term_exact, eval_term_interval};
    use logic::interval::Interval;
    use logic::Rational;
    use std::collections::BTreeMap;
    let a = ok("ArchiveEntry \"a\"\nDefinitions import kyx.math.{abs,min,max}; End.\nProgramVariables Real x, y; End.\nProblem abs(x-y) + min(x, y) + max(x, -y) >= 0 End.\nEnd.");
    let e = &a.entries[0];
    let t = logic::parse_term("abs(x-y) + min(x, y) + max(x, -y)").unwrap();
    let t = e.expand_term(&t).unwrap();
    assert!(logic::printer::print_term(&t).contains("kyx.math.abs"));
    let q = |n: i64| Rational::new(n.into(), 4.into());
    for xi in -8..=8 {
        for yi in -8..=8 {
            let (x, y) = (q(xi), q(yi));
            let env: BTreeMap<String, Rational> =
                [("x".to_string(), x.clone()), ("y".to_string(), y.clone())].into();
            let got = eval_term_exact(&t, &env).unwrap();
            let d = &x - &y;
            let abs = if d < Rational::from_integer(0.into()) {
                -d
            } else {
                d
            };
            let min = if x < y { x.clone() } else { y.clone() };
            let my = -y.clone();
            let max = if x < my { my } else { x.clone() };
            assert_eq!(got, abs + min + max, "x = {x}, y = {y}");
            // A box around the point encloses the exact value.
            let w = Rational::new(1.into(), 3.into());
            let ienv: BTreeMap<String, Interval> = [
                (
                    "x".to_string(),
                    Interval::from_rational_bounds(&(&x - &w), &(&x + &w)).unwrap(),
                ),
                (
                    "y".to_string(),
                    Interval::from_rational_bounds(&(&y - &w), &(&y + &w)).unwrap(),
                ),
            ]
            .into();
            let iv = eval_term_interval(&t, &ienv).unwrap();
            assert!(iv.contains(&got), "{iv:?} misses {got}");
        }
    }
    // Other interpreted symbols cannot be evaluated.
    let b = ok("ArchiveEntry \"b\"\nDefinitions import kyx.math.exp; End.\nProgramVariables Real x; End.\nProblem exp(x) > 0 End.\nEnd.");
    let t = b.entries[0]
        .expand_term(&logic::parse_term("exp(x)").unwrap())
        .unwrap();
    let env: BTreeMap<String, Rational> = [("x".to_string(), q(0))].into();
    assert!(eval_term_exact(&t, &env).is_err());
}

#[test]
fn exercises_with_placeholders_are_exercises_not_errors() {
    let src = "Exercise \"fill me\"\nProgramVariables Real x; End.\nProblem x >= 0 -> [{x := x + __________;}*@invariant(__________)] x >= 0 End.\nEnd.\n";
    let a = ok(src);
    let e = &a.entries[0];
    assert_eq!(e.kind, logic::EntryKind::Exercise);
    let text = e.exercise.as_deref().expect("kept as an exercise");
    assert!(text.contains("x + __________"), "{text}");
    e.check().unwrap();
    round_trip(&a);
    // Placeholders anywhere else are errors that say what they are.
    let m = err(
        "ArchiveEntry \"a\"\nProgramVariables Real x; End.\nProblem x >= __________ End.\nEnd.",
    );
    assert!(m.contains("exercise placeholder"), "{m}");
    // A filled-in exercise is an ordinary entry.
    let filled = ok(
        "Exercise \"done\"\nProgramVariables Real x; End.\nProblem x >= 0 -> x + 1 >= 0 End.\nEnd.",
    );
    assert!(filled.entries[0].exercise.is_none());
}
