//! The checker's own NCubeV reader (`certcheck::ncubev`) against dlguard's (`logic::ncubev` and
//! `nnv::poly::PolySpec`): on the artifact's specifications, both unsafe sets agree at
//! thousands of exact points drawn from the root box (mostly 0 and its end points, so that the
//! specifications' equalities hold) with outputs on a coarse grid (so that ties occur).

use logic::ncubev::{Source, Spec};
use nnv::poly::{PolySpec, Prepared};
use nnv::Rational;
use std::path::Path;

mod random;
use random::Rng;

/// A uniform integer below `n`.
fn below(r: &mut Rng, n: u64) -> u64 {
    ((r.next() * n as f64) as u64).min(n - 1)
}

fn q(n: i64, d: i64) -> Rational {
    Rational::new(n.into(), d.into())
}

#[test]
fn the_checkers_reader_agrees_with_dlguards_on_the_artifacts_specs() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/abz25/spec");
    if !dir.exists() {
        println!("SKIP: {} is absent", dir.display());
        return;
    }
    let rd = |p: &str| std::fs::read_to_string(dir.join(p)).unwrap();
    let mapping = rd("mapping");
    let mut r = Rng(0x2545_f491_4f6c_dd1d);
    let mut compared = 0;
    let net_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../nets/improved.onnx");
    let net = nn::onnx::load(&net_path).unwrap();
    let exact = nnv::exact::ExactNetwork::new(&net);
    let pool = witness_pool(&net, &dir, &mapping);
    for formula in [
        "formula-var-cars-2cars",
        "formula-var-cars-2cars-simple",
        "formula-var-cars-arbitrary-cars",
    ] {
        for fixed in ["fixed", "fixed-bmin"] {
            let (f, fx) = (rd(formula), rd(fixed));
            let ours = dlguard_reading(formula, &f, fixed, &fx, &mapping);
            let theirs = certcheck::ncubev::read(&f, &fx, &mapping)
                .unwrap_or_else(|e| panic!("{formula} / {fixed}: {e}"));
            assert_eq!(
                (theirs.inputs, theirs.outputs),
                (ours.n_inputs(), ours.n_outputs())
            );
            let root = Prepared::new(ours.clone(), 3, 27)
                .root_tile()
                .unwrap()
                .unwrap();
            let (mut yes, mut no) = (0, 0);
            for _ in 0..3000 {
                let x: Vec<Rational> = root
                    .x
                    .iter()
                    .map(|b| {
                        let zero = Rational::from_integer(0.into());
                        let has_zero = b.lo <= zero && zero <= b.hi;
                        match below(&mut r, 20) {
                            _ if b.lo == b.hi => b.lo.clone(),
                            // Mostly zero, so that the specs' "absent car" equalities hold.
                            0..=8 if has_zero => zero,
                            0..=10 => b.lo.clone(),
                            11..=12 => b.hi.clone(),
                            _ => {
                                let t = q(below(&mut r, 33) as i64, 32);
                                &b.lo + (&b.hi - &b.lo) * t
                            }
                        }
                    })
                    .collect();
                let y: Vec<Rational> = (0..ours.n_outputs())
                    .map(|_| q(below(&mut r, 9) as i64 - 4, 2))
                    .collect();
                let expected = ours.is_unsafe(&x, &y);
                let z: Vec<Rational> = x.iter().chain(&y).cloned().collect();
                assert_eq!(
                    theirs.unsafe_set.holds(&z),
                    expected,
                    "{formula} / {fixed} at x = {x:?}, y = {y:?}"
                );
                if expected {
                    yes += 1;
                } else {
                    no += 1;
                }
            }
            // Points on and near the unsafe sets (the pooled witnesses, see `witness_pool`).
            for (x, pattern) in pool.iter() {
                let region = exact.region(pattern).unwrap();
                for k in 0..6 {
                    let mut x = x.clone();
                    if k > 0 {
                        for (v, b) in x.iter_mut().zip(&root.x) {
                            if b.lo != b.hi {
                                *v += q(below(&mut r, 9) as i64 - 4, 256);
                            }
                        }
                    }
                    let y = region.output(&x);
                    let expected = ours.is_unsafe(&x, &y);
                    let z: Vec<Rational> = x.iter().chain(&y).cloned().collect();
                    assert_eq!(
                        theirs.unsafe_set.holds(&z),
                        expected,
                        "{formula} / {fixed} near a witness, x = {x:?}, y = {y:?}"
                    );
                    if expected {
                        yes += 1;
                    } else {
                        no += 1;
                    }
                }
            }
            eprintln!("{formula} / {fixed}: {yes} unsafe, {no} safe points");
            assert!(
                yes >= 30 && no >= 100,
                "{formula} / {fixed}: {yes} unsafe, {no} safe"
            );
            compared += 1;
        }
    }
    assert_eq!(compared, 6);
}

#[test]
fn the_checkers_reader_refuses_what_it_does_not_support() {
    let m = r#""x" => (Input, 1), "y" => (Output, 1)"#;
    let read = |f: &str, fx: &str| certcheck::ncubev::read(f, fx, m);
    assert!(read("x <= 1 -> y >= 0", "").is_ok());
    assert!(read("x <= 1 -> y >= z", "")
        .unwrap_err()
        .contains("neither mapped nor fixed"));
    assert!(read("x <= 1 -> y >= 1 / x", "")
        .unwrap_err()
        .contains("division"));
    assert!(read("x <= 1 -> y >= x^(1/2)", "")
        .unwrap_err()
        .contains("integer exponents"));
    assert!(read("x <= 1 -> isMax(y, y)", "")
        .unwrap_err()
        .contains("isMax"));
    assert!(read("x <= 1 -> y >= a", r#""a" => "b", "b" => "a""#)
        .unwrap_err()
        .contains("circular"));
    // Deep parentheses parse in time linear in their depth (no exponential backtracking).
    let deep = format!("{}x{} <= 1 -> y >= 0", "(".repeat(150), ")".repeat(150));
    assert!(read(&deep, "").is_ok());
    let too_deep = format!("{}x{} <= 1 -> y >= 0", "(".repeat(300), ")".repeat(300));
    assert!(read(&too_deep, "").is_err());
}

/// Witnesses (with their activation patterns) of the committed improved network's
/// counterexample regions for the two 2-car specifications with both `fixed` files: complete,
/// deterministic runs of a fraction of a second each. Their points also exercise the
/// arbitrary-cars specification (absent cars are zero there).
fn witness_pool(
    net: &nn::Network,
    dir: &Path,
    mapping: &str,
) -> Vec<(Vec<Rational>, Vec<Vec<i8>>)> {
    let rd = |p: &str| std::fs::read_to_string(dir.join(p)).unwrap();
    let out = std::sync::Mutex::new(Vec::new());
    for formula in ["formula-var-cars-2cars", "formula-var-cars-2cars-simple"] {
        for fixed in ["fixed", "fixed-bmin"] {
            let (f, fx) = (rd(formula), rd(fixed));
            let poly = dlguard_reading(formula, &f, fixed, &fx, mapping);
            let opts = nnv::poly::PolyOptions {
                threads: 1,
                no_smt: true,
                ..Default::default()
            };
            nnv::poly::verify_poly(
                net,
                &poly,
                &opts,
                &nnv::simplex::DenseSimplex,
                &nnv::poly::PolyProgress::default(),
                &|reg: &nnv::poly::PolyRegion| {
                    if let Some(w) = &reg.witness_input_exact {
                        let x: Vec<Rational> = w.iter().map(|v| v.parse().unwrap()).collect();
                        out.lock().unwrap().push((x, reg.pattern.clone()));
                    }
                },
            )
            .unwrap();
        }
    }
    let mut pool = out.into_inner().unwrap();
    // The decisions run in parallel internally: a canonical order keeps the test deterministic.
    pool.sort_by(|a, b| a.0.cmp(&b.0));
    pool.truncate(200);
    pool
}

/// dlguard's reading of a property (the reference for the checker's).
fn dlguard_reading(formula: &str, f: &str, fixed: &str, fx: &str, mapping: &str) -> PolySpec {
    let src = |name, text| Source { name, text };
    let spec = Spec::load(src(formula, f), src(fixed, fx), src("mapping", mapping)).unwrap();
    PolySpec::from_ncubev(&spec).unwrap()
}
