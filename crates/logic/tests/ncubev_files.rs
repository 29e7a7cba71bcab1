//! The NCubeV specification files of the ABZ'25 artifact (`../shared/abz25/spec/`): parse,
//! substitute `fixed`, check `mapping`, and confirm the polynomial content that ncubev.md §7.3
//! describes (after substitution the only nonlinear monomials are vfNet², vlNet², vfNet·vlNet).

use logic::ast::{Formula, Rational};
use logic::ncubev::{parse_formula, Source, Spec};
use logic::poly::{Monomial, Symbol};
use num_bigint::BigInt;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn spec_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/abz25/spec");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIP: {} is absent", dir.display());
        None
    }
}

fn read(dir: &Path, name: &str) -> Option<String> {
    match std::fs::read_to_string(dir.join(name)) {
        Ok(s) => Some(s),
        Err(_) => {
            eprintln!("SKIP: {name} is absent");
            None
        }
    }
}

fn q(n: i64, d: i64) -> Rational {
    Rational::new(BigInt::from(n), BigInt::from(d))
}

fn load(dir: &Path, formula: &str, fixed: &str) -> Option<Spec> {
    let f = read(dir, formula)?;
    let x = read(dir, fixed)?;
    let m = read(dir, "mapping")?;
    let spec = Spec::load(
        Source {
            name: formula,
            text: &f,
        },
        Source {
            name: fixed,
            text: &x,
        },
        Source {
            name: "mapping",
            text: &m,
        },
    )
    .unwrap_or_else(|d| panic!("{}", d.render()));
    Some(spec)
}

const FORMULAS: [&str; 3] = [
    "formula-var-cars-2cars",
    "formula-var-cars-2cars-simple",
    "formula-var-cars-arbitrary-cars",
];

fn sym(name: &str) -> Symbol {
    Symbol::Var(name.to_string())
}

fn mono(factors: &[(&str, u32)]) -> Monomial {
    Monomial::from_factors(factors.iter().map(|(s, e)| (sym(s), *e)))
}

#[test]
fn artifact_specs_load_with_both_fixed_files() {
    let Some(dir) = spec_dir() else { return };
    for formula in FORMULAS {
        for (fixed, bmin) in [("fixed", q(3, 1)), ("fixed-bmin", q(5, 1))] {
            let Some(spec) = load(&dir, formula, fixed) else {
                continue;
            };
            assert_eq!(spec.inputs.len(), 25, "{formula}");
            assert_eq!(spec.inputs[0], "presencefNet");
            assert_eq!(spec.inputs[3], "vfNet");
            assert_eq!(spec.inputs[24], "vy5carNet");
            assert_eq!(spec.outputs, ["x1post", "x2post", "x3post"]);
            let constants: Vec<(&str, &Rational)> = spec
                .constants
                .iter()
                .map(|(n, v)| (n.as_str(), v))
                .collect();
            assert!(constants.contains(&("Bmin", &bmin)), "{constants:?}");
            assert!(constants.contains(&("T", &q(1, 1))));
            assert!(constants.contains(&("V", &q(40, 1))));
            assert_eq!(spec.constants.len(), 7);
            assert_eq!(spec.definitions.len(), 10);
            assert!(spec.warnings.is_empty(), "{:?}", spec.warnings);
            assert!(matches!(spec.formula, Formula::Imply(..)));
            assert_eq!(spec.max_degree().unwrap(), 2);
            assert!(spec.atom_count() > 80, "{}", spec.atom_count());
        }
    }
}

#[test]
fn substituted_polynomials_are_quadratic_in_vfnet_and_vlnet_only() {
    let Some(dir) = spec_dir() else { return };
    let allowed: BTreeSet<Monomial> = [
        mono(&[("vfNet", 2)]),
        mono(&[("vlNet", 2)]),
        mono(&[("vfNet", 1), ("vlNet", 1)]),
    ]
    .into_iter()
    .collect();
    for formula in FORMULAS {
        let Some(spec) = load(&dir, formula, "fixed") else {
            continue;
        };
        let mut nonlinear = BTreeSet::new();
        let mut coefficients_of_vl2 = BTreeSet::new();
        for (_, f) in spec.atom_polynomials().unwrap() {
            // After substitution every divisor is a constant.
            assert!(
                f.as_poly().is_some(),
                "non-constant denominator {:?}",
                f.den
            );
            for (m, c) in f.num.terms() {
                if m.degree() >= 2 {
                    nonlinear.insert(m.clone());
                }
                if *m == mono(&[("vlNet", 2)]) {
                    coefficients_of_vl2.insert(c.clone());
                }
            }
        }
        assert_eq!(nonlinear, allowed, "{formula}");
        // vl^2/(2*Bmax) with vl = 80*(vlNet+vfNet), Bmax = 5: 6400/10 = 640.
        assert!(
            coefficients_of_vl2.contains(&q(-640, 1)) || coefficients_of_vl2.contains(&q(640, 1)),
            "{coefficients_of_vl2:?}"
        );
    }
}

#[test]
fn versaille_property_parses_as_a_plain_formula() {
    let Some(dir) = spec_dir() else { return };
    let Some(src) = read(&dir, "versaille-property.txt") else {
        return;
    };
    let parsed =
        parse_formula("versaille-property.txt", &src).unwrap_or_else(|d| panic!("{}", d.render()));
    let names: BTreeSet<&str> = parsed.occurrences.iter().map(|(n, _)| n.as_str()).collect();
    let expected: BTreeSet<&str> = [
        "Amax", "Amin", "Bmax", "Bmin", "T", "L", "V", "vf", "vl", "xf", "xl", "x1post", "x2post",
        "x3post",
    ]
    .into_iter()
    .collect();
    assert_eq!(names, expected);
    let Formula::Imply(pre, post) = parsed.formula else {
        panic!("expected pre -> post")
    };
    assert!(matches!(*pre, Formula::And(..)));
    assert!(matches!(*post, Formula::Or(..)));
}

/// Differential test: the NCubeV formulas use a syntax that KeYmaera X reads the same way
/// (`->` lowest and right-nested, `|`, `&`, comparisons, `+ - * / ^`), so the independent
/// KeYmaera X parser must produce the identical tree.
#[test]
fn ncubev_and_keymaera_parsers_agree_on_the_artifact_formulas() {
    let Some(dir) = spec_dir() else { return };
    for name in FORMULAS.iter().copied().chain(["versaille-property.txt"]) {
        let Some(src) = read(&dir, name) else {
            continue;
        };
        let ours = parse_formula(name, &src).unwrap().formula;
        let kyx = logic::parse_formula(&src).unwrap_or_else(|d| panic!("{}", d.render()));
        assert_eq!(ours, kyx, "{name}");
    }
}
