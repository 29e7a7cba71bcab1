//! The paper's two network checks (ABZ'25 artifact specs and networks in `../shared/abz25`):
//! the verdict is unsafe, every certain witness violates the property when the *parsed NCubeV
//! formula* (pre -> post, `fixed` substituted) is evaluated in exact rationals at the exact
//! network output (an evaluator independent of the pipeline's own normal form), and the region
//! counts are of the order of NCubeV's.

use logic::ncubev::{Source, Spec};
use nnv::poly::{verify_poly, PolyOptions, PolyProgress, PolyRegion, PolySpec, Status};
use nnv::Rational;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

fn shared() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/abz25");
    p.is_dir().then_some(p)
}

fn load(dir: &Path, formula: &str, fixed: &str) -> Spec {
    let read = |p: PathBuf| {
        (
            p.display().to_string(),
            std::fs::read_to_string(&p).unwrap(),
        )
    };
    let (fname, ftext) = read(dir.join("spec").join(formula));
    let (xname, xtext) = read(dir.join("spec").join(fixed));
    let (mname, mtext) = read(dir.join("spec/mapping"));
    Spec::load(
        Source {
            name: &fname,
            text: &ftext,
        },
        Source {
            name: &xname,
            text: &xtext,
        },
        Source {
            name: &mname,
            text: &mtext,
        },
    )
    .unwrap_or_else(|d| panic!("{}", d.render()))
}

fn paper_check(net: &str, formula: &str, fixed: &str, min_leaves: u64) {
    let Some(dir) = shared() else {
        eprintln!("SKIP: ../shared/abz25 is not available");
        return;
    };
    let spec = load(&dir, formula, fixed);
    let poly = PolySpec::from_ncubev(&spec).unwrap();
    let network = nn::onnx::load(&dir.join("nets").join(net)).unwrap();
    let regions = Mutex::new(Vec::new());
    let out = verify_poly(
        &network,
        &poly,
        &PolyOptions::default(),
        &nnv::simplex::DenseSimplex,
        &PolyProgress::default(),
        &|r: &PolyRegion| {
            if r.status == Status::Certain {
                regions.lock().unwrap().push(r.clone())
            }
        },
    )
    .unwrap();
    eprintln!("{net} {formula}: {out:?}");
    assert_eq!(out.verdict, "unsafe");
    let regions = regions.into_inner().unwrap();
    assert_eq!(regions.len() as u64, out.certain);
    assert!(
        out.leaf_regions >= min_leaves,
        "only {} leaf regions",
        out.leaf_regions
    );
    assert!(out.patterns > 0 && out.patterns as u64 <= out.certain);
    for r in &regions {
        let x: Vec<Rational> = r
            .witness_input_exact
            .as_ref()
            .unwrap()
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        // The `BigInt` pass, independent of the dyadic fast path the pipeline uses.
        let y = nn::exact::forward_bigint(&network, &x).0;
        let mut env: BTreeMap<String, Rational> = BTreeMap::new();
        for (n, v) in spec.inputs.iter().zip(&x) {
            env.insert(n.clone(), v.clone());
        }
        for (n, v) in spec.outputs.iter().zip(&y) {
            env.insert(n.clone(), v.clone());
        }
        let holds = logic::eval::eval_formula_exact(&spec.formula, &env)
            .unwrap_or_else(|e| panic!("evaluating the property at {x:?}: {e}"));
        assert!(!holds, "certain witness {x:?} satisfies the property");
        assert!(r
            .witness_physical
            .as_ref()
            .is_some_and(|p| p.contains_key("vf")));
    }
}

/// Improved network, all cars, `fixed-bmin` (NCubeV: 11,059 regions). About 15 s in release on
/// the 2-core machine.
#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn improved_network_all_cars_is_unsafe_with_exact_witnesses() {
    paper_check(
        "nn_small_improved-ld-adjusted.onnx",
        "formula-var-cars-arbitrary-cars",
        "fixed-bmin",
        1000,
    );
}

/// First network, 2 cars, `fixed` (NCubeV: 14,917 regions). About 2.5 minutes in release on the
/// 2-core machine (the witness re-check in `BigInt` arithmetic included).
#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn first_network_two_cars_is_unsafe_with_exact_witnesses() {
    paper_check(
        "highspeed-rew-1-adjusted.onnx",
        "formula-var-cars-2cars",
        "fixed",
        1000,
    );
}

/// The ABZ quadratic parts diagonalise into squares of the two physical speeds' forms,
/// `vfNet` and `vlNet + vfNet` (input positions 3 and 8).
#[test]
fn abz_squares_are_the_speed_forms() {
    let Some(dir) = shared() else {
        eprintln!("SKIP: ../shared/abz25 is not available");
        return;
    };
    let spec = load(&dir, "formula-var-cars-arbitrary-cars", "fixed-bmin");
    let prep = nnv::poly::Prepared::new(PolySpec::from_ncubev(&spec).unwrap(), 3, 27);
    let one = Rational::from_integer(1.into());
    let mut forms = prep.forms.forms.clone();
    forms.sort();
    assert_eq!(
        forms,
        vec![vec![(3, one.clone())], vec![(3, one.clone()), (8, one)]],
        "{forms:?}"
    );
    let root = prep.root_tile().unwrap().unwrap();
    // vfNet in [0, 1/2] (0 <= vf <= V = 40 with vf = 80 vfNet).
    assert_eq!(root.x[3].lo, Rational::from_integer(0.into()));
    assert_eq!(root.x[3].hi, Rational::new(1.into(), 2.into()));
}

/// With two cars and `fixed-bmin` the improved network has no counterexample: every candidate
/// leaf of the relaxation is refuted exactly (consistent with the all-cars run, whose certain
/// witnesses all have car 3 present).
#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn improved_network_two_cars_bmin_candidates_are_all_refuted() {
    let Some(dir) = shared() else {
        eprintln!("SKIP: ../shared/abz25 is not available");
        return;
    };
    let spec = load(&dir, "formula-var-cars-2cars", "fixed-bmin");
    let poly = PolySpec::from_ncubev(&spec).unwrap();
    let network = nn::onnx::load(&dir.join("nets/nn_small_improved-ld-adjusted.onnx")).unwrap();
    let out = verify_poly(
        &network,
        &poly,
        &PolyOptions::default(),
        &nnv::lp::MicroLp,
        &PolyProgress::default(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(out.verdict, "safe", "{out:?}");
    assert!(
        out.leaf_regions > 0,
        "the relaxation should produce candidates: {out:?}"
    );
    assert_eq!(out.refuted, out.leaf_regions);
}
