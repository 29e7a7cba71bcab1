//! Evaluation and normal-form throughput on the ABZ'25 NCubeV specification (skipped when
//! `../shared/abz25/spec` is absent): exact, f64 and interval evaluation of the substituted
//! formula at a point / on a box, the polynomial normal form of all atoms, and loading the spec.
//! Run: `cargo bench -p logic --bench eval`.

use criterion::{criterion_group, criterion_main, Criterion};
use logic::eval::{eval_formula_exact, eval_formula_f64, eval_formula_interval};
use logic::interval::Interval;
use logic::ncubev::{Source, Spec};
use logic::Rational;
use num_bigint::BigInt;
use num_traits::ToPrimitive;
use std::collections::BTreeMap;
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/abz25/spec");
    let read = |n: &str| std::fs::read_to_string(dir.join(n));
    let (Ok(f), Ok(x), Ok(m)) = (
        read("formula-var-cars-arbitrary-cars"),
        read("fixed"),
        read("mapping"),
    ) else {
        eprintln!("SKIP: {} is absent", dir.display());
        return;
    };
    let load = || {
        Spec::load(
            Source {
                name: "formula",
                text: &f,
            },
            Source {
                name: "fixed",
                text: &x,
            },
            Source {
                name: "mapping",
                text: &m,
            },
        )
        .unwrap()
    };
    let spec = load();
    // A point in the input box (all inputs 1/8, outputs 1, 2, 3) and a box of width 1/64 around it.
    let mut point: BTreeMap<String, Rational> = BTreeMap::new();
    for name in &spec.inputs {
        point.insert(
            name.clone(),
            Rational::new(BigInt::from(1), BigInt::from(8)),
        );
    }
    for (j, name) in spec.outputs.iter().enumerate() {
        point.insert(
            name.clone(),
            Rational::from_integer(BigInt::from(j as i64 + 1)),
        );
    }
    let fpoint: BTreeMap<String, f64> = point
        .iter()
        .map(|(k, v)| (k.clone(), v.to_f64().unwrap()))
        .collect();
    let width = Rational::new(BigInt::from(1), BigInt::from(64));
    let ibox: BTreeMap<String, Interval> = point
        .iter()
        .map(|(k, v)| {
            let hi = v + &width;
            (k.clone(), Interval::from_rational_bounds(v, &hi).unwrap())
        })
        .collect();

    let mut g = c.benchmark_group("eval_spec");
    g.bench_function("exact_point", |b| {
        b.iter(|| eval_formula_exact(black_box(&spec.formula), &point).unwrap())
    });
    g.bench_function("f64_point", |b| {
        b.iter(|| eval_formula_f64(black_box(&spec.formula), &fpoint).unwrap())
    });
    g.bench_function("interval_box", |b| {
        b.iter(|| eval_formula_interval(black_box(&spec.formula), &ibox).unwrap())
    });
    g.bench_function("normal_form_all_atoms", |b| {
        b.iter(|| logic::poly::normalize_formula(black_box(&spec.formula)).unwrap())
    });
    g.bench_function("load_spec", |b| b.iter(load));
    g.finish();
}

criterion_group!(eval_benches, benches);
criterion_main!(eval_benches);
