//! Malformed NCubeV inputs give located diagnostics (file, line, column), never panics.

use logic::ncubev::{parse_fixed, parse_formula, parse_mapping, Source, Spec};
use logic::Diagnostic;
use proptest::prelude::*;

fn formula_err(src: &str) -> Diagnostic {
    parse_formula("formula", src).expect_err("should be rejected")
}

fn spec(formula: &str, fixed: &str, mapping: &str) -> Result<Spec, Diagnostic> {
    Spec::load(
        Source {
            name: "formula",
            text: formula,
        },
        Source {
            name: "fixed",
            text: fixed,
        },
        Source {
            name: "mapping",
            text: mapping,
        },
    )
}

const MAPPING: &str = "\"x\" => (Input, 1),\n\"y\" => (Output, 1)\n";

#[test]
fn missing_parenthesis() {
    let d = formula_err("(x <= 1 &\n  y >= 2");
    assert_eq!(d.line_col(), (2, 9));
    assert!(d.message.contains("`)`"), "{}", d.message);
    assert!(d.render().contains("formula:2:9"), "{}", d.render());
}

#[test]
fn unexpected_character() {
    let d = formula_err("x <= 1 &\n y @ 2");
    assert_eq!(d.line_col(), (2, 4));
    assert!(d.message.contains('@'));
}

#[test]
fn chained_comparison() {
    let d = formula_err("0 <= x <= 1");
    assert_eq!(d.line_col(), (1, 8));
}

#[test]
fn dangling_operator_and_empty_file() {
    assert_eq!(formula_err("x <= 1 &").line_col(), (1, 9));
    assert!(formula_err("  \n").message.contains("empty"));
    assert_eq!(formula_err("x <= 1 y > 2").line_col(), (1, 8));
}

#[test]
fn unknown_function() {
    let d = formula_err("sin(x) <= 1");
    assert!(d.message.contains("sin"), "{}", d.message);
}

#[test]
fn is_max_first_argument_must_be_an_option() {
    let d = formula_err("x > 0 -> isMax(a, b, c)");
    assert_eq!(d.line_col(), (1, 10));
}

#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    let src = format!("{}x{} > 0", "(".repeat(100_000), ")".repeat(100_000));
    let d = formula_err(&src);
    assert!(d.message.contains("nesting"), "{}", d.message);
    let src = format!("{}x > 0", "!".repeat(100_000));
    assert!(formula_err(&src).message.contains("nesting"));
}

#[test]
fn long_chains_within_the_limit_load_and_beyond_it_are_errors() {
    let chain = |n: usize| vec!["x <= y"; n].join(" & ");
    let s = spec(&chain(1000), "", MAPPING).unwrap();
    assert_eq!(s.atom_count(), 1000);
    assert_eq!(s.max_degree().unwrap(), 1);
    let d = formula_err(&chain(1001));
    assert!(d.message.contains("chain"), "{}", d.message);
    let sum = |n: usize| vec!["x*x"; n].join(" + ");
    let s = spec(&format!("{} <= y", sum(200)), "", MAPPING).unwrap();
    assert_eq!(s.max_degree().unwrap(), 2);
    let normal = logic::poly::normalize_formula(&s.formula).unwrap();
    assert!(matches!(normal, logic::Formula::Cmp(..)));
    let d = formula_err(&format!("{} <= y", sum(50_000)));
    assert!(d.message.contains("terms"), "{}", d.message);
}

#[test]
fn deeply_chained_fixed_definitions_are_rejected() {
    let mut fixed = String::from("\"a0\" => \"x\"");
    for i in 1..5000 {
        fixed.push_str(&format!(",\n\"a{i}\" => \"a{}*2\"", i - 1));
    }
    let d = spec("a4999 <= y", &fixed, MAPPING).unwrap_err();
    assert!(d.message.contains("levels deep"), "{}", d.message);
    // Exponential growth (each entry doubles the previous one) is caught by the size limit.
    let mut fixed = String::from("\"b0\" => \"x\"");
    for i in 1..40 {
        fixed.push_str(&format!(",\n\"b{i}\" => \"b{0}+b{0}\"", i - 1));
    }
    let d = spec("b39 <= y", &fixed, MAPPING).unwrap_err();
    assert!(d.message.contains("nodes"), "{}", d.message);
}

#[test]
fn deep_substituted_atoms_load_up_to_the_limit() {
    // A fixed value 200 levels deep inside a 200-term sum: about 400 levels in all.
    let mut fixed = String::from("\"a0\" => \"x\"");
    for i in 1..199 {
        fixed.push_str(&format!(",\n\"a{i}\" => \"a{}*2\"", i - 1));
    }
    let sum = vec!["a198"; 200].join(" + ");
    let s = spec(&format!("{sum} <= y"), &fixed, MAPPING).unwrap();
    assert_eq!(s.max_degree().unwrap(), 1);
    logic::poly::normalize_formula(&s.formula).unwrap();
    // That is 398 levels; three more in the atom are refused, with the atom located.
    let d = spec(&format!("x <= y & -(-(-({sum}))) <= y"), &fixed, MAPPING).unwrap_err();
    assert!(d.message.contains("401 levels"), "{}", d.message);
    assert_eq!((d.file.as_str(), d.line_col()), ("formula", (1, 10)));
}

#[test]
fn fixed_file_errors() {
    let d = parse_fixed("fixed", "\"T\" => 1.0,\n\"L\" 5").unwrap_err();
    assert_eq!(d.line_col(), (2, 5));
    let d = parse_fixed("fixed", "\"T\" => \"1 +\"").unwrap_err();
    assert_eq!(d.line_col(), (1, 12));
    let d = parse_fixed("fixed", "\"T\" => \"1").unwrap_err();
    assert!(d.message.contains("unterminated"));
    let d = parse_fixed("fixed", "\"a b\" => 1").unwrap_err();
    assert_eq!(d.line_col(), (1, 1));
    let d = parse_fixed("fixed", "\"T\" => 1 \"L\" => 2").unwrap_err();
    assert_eq!(d.line_col(), (1, 10));
}

#[test]
fn mapping_file_errors() {
    let d = parse_mapping("mapping", "\"x\" => (Inputs, 1)").unwrap_err();
    assert_eq!(d.line_col(), (1, 9));
    let d = parse_mapping("mapping", "\"x\" => (Input, 1.5)").unwrap_err();
    assert_eq!(d.line_col(), (1, 16));
    let d = parse_mapping("mapping", "\"x\" => (Input 1)").unwrap_err();
    assert_eq!(d.line_col(), (1, 15));
}

#[test]
fn cyclic_fixed_definitions() {
    let fixed = "\"a\" => \"b + 1\",\n\"b\" => \"2*a\"";
    let d = spec("a + x <= y", fixed, MAPPING).unwrap_err();
    assert_eq!(d.file, "fixed");
    assert!(d.message.contains("cyclic"), "{}", d.message);
    assert!(
        d.message.contains("a -> b -> a") || d.message.contains("b -> a -> b"),
        "{}",
        d.message
    );
    let d = spec("a + x <= y", "\"a\" => \"a\"", MAPPING).unwrap_err();
    assert!(d.message.contains("a -> a"), "{}", d.message);
}

#[test]
fn duplicate_fixed_name() {
    let d = spec("x <= y", "\"a\" => 1,\n\"a\" => 2", MAPPING).unwrap_err();
    assert_eq!((d.file.as_str(), d.line_col()), ("fixed", (2, 1)));
}

#[test]
fn unmapped_variable_is_located_in_the_formula() {
    let d = spec("x <= y &\n  z > 0", "", MAPPING).unwrap_err();
    assert_eq!((d.file.as_str(), d.line_col()), ("formula", (2, 3)));
    assert!(d.message.contains("`z`"));
}

#[test]
fn unmapped_variable_introduced_by_fixed_is_located_in_fixed() {
    let d = spec("a <= y", "\"a\" => \"2*w\"", MAPPING).unwrap_err();
    assert_eq!((d.file.as_str(), d.line_col()), ("fixed", (1, 11)));
    assert!(d.message.contains("`w`"));
}

#[test]
fn mapping_gaps_and_duplicates() {
    let gap = "\"x\" => (Input, 1),\n\"w\" => (Input, 3),\n\"y\" => (Output, 1)";
    let d = spec("x + w <= y", "", gap).unwrap_err();
    assert_eq!((d.file.as_str(), d.line_col()), ("mapping", (2, 1)));
    assert!(d.message.contains("Input 2 is missing"), "{}", d.message);
    let dup = "\"x\" => (Input, 1),\n\"w\" => (Input, 1),\n\"y\" => (Output, 1)";
    let d = spec("x + w <= y", "", dup).unwrap_err();
    assert_eq!(d.line_col(), (2, 1));
    let twice = "\"x\" => (Input, 1),\n\"x\" => (Input, 2),\n\"y\" => (Output, 1)";
    assert!(spec("x <= y", "", twice)
        .unwrap_err()
        .message
        .contains("mapped twice"));
}

#[test]
fn unused_mapping_and_fixed_entries_are_warnings() {
    let mapping = "\"x\" => (Input, 1),\n\"w\" => (Input, 2),\n\"y\" => (Output, 1)";
    let s = spec("x <= y", "\"c\" => 3", mapping).unwrap();
    assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings);
    assert!(s
        .warnings
        .iter()
        .any(|w| w.file == "mapping" && w.line == 2));
    assert!(s
        .warnings
        .iter()
        .any(|w| w.file == "fixed" && w.message.contains("`c`")));
}

#[test]
fn constant_with_division_by_zero() {
    let d = spec("c*x <= y", "\"c\" => \"1/(2-2)\"", MAPPING).unwrap_err();
    assert_eq!(d.file, "fixed");
    assert!(d.message.contains("division by zero"), "{}", d.message);
}

#[test]
fn substitution_is_transitive_and_exact() {
    let fixed = "\"a\" => \"b/10\",\n\"b\" => 0.3,\n\"k\" => \"a*x\"";
    let s = spec("k <= y", fixed, MAPPING).unwrap();
    let constants: Vec<_> = s
        .constants
        .iter()
        .map(|(n, v)| (n.as_str(), v.to_string()))
        .collect();
    assert_eq!(
        constants,
        [("a", "3/100".to_string()), ("b", "3/10".to_string())]
    );
    assert_eq!(s.definitions.len(), 1);
    assert_eq!(s.inputs, ["x"]);
    assert_eq!(s.outputs, ["y"]);
}

/// Multi-byte characters next to the two-byte operators' first bytes, and 3-4 byte characters
/// anywhere, used to slice inside a character (a panic).
#[test]
fn non_ascii_characters_are_located_errors() {
    for src in [
        "(é",
        "\"é",
        "x <= €",
        "𝔸 > 1",
        "x <= 1 & (\u{1F600})",
        "\"x\" => (é",
        "é",
    ] {
        for r in [
            parse_formula("f", src).err(),
            parse_fixed("f", src).err(),
            parse_mapping("f", src).err(),
        ]
        .into_iter()
        .flatten()
        {
            let _ = r.render();
        }
    }
    let d = parse_formula("f", "x <= 1 & (€ > 2)").unwrap_err();
    assert!(d.message.contains('€'), "{}", d.message);
}

proptest! {
    #[test]
    fn unicode_input_never_panics(parts in prop::collection::vec(
        prop_oneof![Just("(".to_string()), Just("\"".to_string()), Just("=".to_string()), "\\PC"],
        0..40,
    )) {
        let src: String = parts.concat();
        for r in [
            parse_formula("f", &src).err(),
            parse_fixed("f", &src).err(),
            parse_mapping("f", &src).err(),
        ].into_iter().flatten() {
            let _ = r.render();
        }
    }

    #[test]
    fn arbitrary_input_never_panics(src in "[ -~\\n]{0,200}") {
        let _ = parse_formula("f", &src);
        let _ = parse_fixed("f", &src);
        let _ = parse_mapping("f", &src);
    }

    #[test]
    fn formula_like_input_never_panics(src in "[xy01.()!&|<=>+*/^ -]{0,80}") {
        if let Err(d) = parse_formula("f", &src) {
            let _ = d.render();
        }
    }
}

/// Fixing a network variable would replace what the network computes by a constant (the
/// review turned the first network's `unsafe` into `safe` that way): refused, located.
#[test]
fn a_network_variable_cannot_be_fixed() {
    for (fixed, role) in [
        ("\"y\" => 10000\n", "output"),
        ("\"c\" => 2,\n\"x\" => 1\n", "input"),
    ] {
        let d = spec("x <= 1 -> y >= 0", fixed, MAPPING).unwrap_err();
        assert!(d.message.contains("cannot be fixed"), "{}", d.message);
        assert!(
            d.message.contains(&format!("network {role}")),
            "{}",
            d.message
        );
        assert!(d.message.contains("line"), "{}", d.message);
        assert_eq!(d.file, "fixed");
    }
}
