//! The three readers: exact numbers and their rounding to `f64`, the ONNX reader (models built
//! here with a tiny protobuf encoder, and the RL benchmark networks when present), and the
//! VNN-LIB reader's DNF.

mod common;

use certcheck::number::{self, round_rational, Dir, Dyadic, Num};
use certcheck::{onnx, vnnlib};
use common::*;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Zero};

fn q(s: &str) -> BigRational {
    s.parse().unwrap()
}

/// The `f64` equal to `d`, which must be one.
fn f64_of(d: &Dyadic) -> f64 {
    let m: i64 = d.mantissa().try_into().expect("a small mantissa");
    assert!(m.unsigned_abs() <= 1 << 53);
    let e = d.exponent() as i32;
    let f = m as f64 * 2f64.powi(e / 2) * 2f64.powi(e - e / 2);
    assert_eq!(Dyadic::from_f64(f).as_ref(), Some(d), "not exactly an f64");
    f
}

#[test]
fn numbers_parse_exactly() {
    assert_eq!(number::parse_rational("3p-2"), Ok(q("3/4")));
    assert_eq!(number::parse_rational("-5p3"), Ok(q("-40")));
    assert_eq!(number::parse_rational("-7/2"), Ok(q("-7/2")));
    assert_eq!(number::parse_rational("6/4"), Ok(q("3/2")));
    assert_eq!(number::parse_rational("-0.25"), Ok(q("-1/4")));
    assert_eq!(number::parse_rational("7"), Ok(q("7")));
    assert_eq!(number::parse_rational("1e-5"), Ok(q("1/100000")));
    assert_eq!(number::parse_rational("1.5E3"), Ok(q("1500")));
    assert_eq!(number::parse_rational(".5"), Ok(q("1/2")));
    assert!(matches!(number::parse("0.75"), Ok(Num::D(_))));
    assert!(matches!(number::parse("0.1"), Ok(Num::Q(_))));
    for bad in [
        "", "-", "1/0", "1/-2", "abc", "1p", "p3", "1e", "1e99999", "1p999999", "1.2.3", "0x10",
        " 1", "1/2/3",
    ] {
        assert!(number::parse(bad).is_err(), "{bad:?}");
    }
}

#[test]
fn dyadic_arithmetic_is_exact() {
    let a = Dyadic::from_f64(0.1).unwrap();
    let b = Dyadic::from_f64(3.0e-300).unwrap();
    let exact = a.to_rational() + b.to_rational();
    assert_eq!(a.add(&b).to_rational(), exact);
    assert_eq!(a.mul(&b).to_rational(), a.to_rational() * b.to_rational());
    assert_eq!(a.sub(&a), Dyadic::zero());
    assert_eq!(
        Dyadic::from_f32(0.1).unwrap().to_rational(),
        BigRational::from_float(0.1f32).unwrap()
    );
    assert_eq!(
        Dyadic::from_f64(f64::MIN_POSITIVE / 4.0)
            .unwrap()
            .to_rational(),
        BigRational::from_float(f64::MIN_POSITIVE / 4.0).unwrap()
    );
}

/// Sums, dot products and products against rationals, over mantissas from tiny to beyond 128
/// bits and exponents far apart (the `i128` fast path and its `BigInt` fallback).
#[test]
fn dyadic_sums_and_products_match_rationals() {
    let mut r = Rng(0x1234_5678);
    let random = |r: &mut Rng| {
        let words = r.below(4);
        let m = (0..words).fold(BigInt::from(r.next() >> r.below(64)), |acc, _| {
            (acc << 64u32) + BigInt::from(r.next())
        });
        let m = if r.below(2) == 0 { -m } else { m };
        let e = match r.below(3) {
            0 => r.below(20) as i64 - 10,
            1 => r.below(200) as i64 - 100,
            _ => r.below(4000) as i64 - 2000,
        };
        Dyadic::new(m, e)
    };
    for _ in 0..3_000 {
        let n = r.below(12) as usize;
        let a: Vec<Dyadic> = (0..n).map(|_| random(&mut r)).collect();
        let b: Vec<Dyadic> = (0..n).map(|_| random(&mut r)).collect();
        let q = |d: &Dyadic| d.to_rational();
        let sum: BigRational = a.iter().map(q).sum();
        assert_eq!(number::sum(a.clone()).to_rational(), sum);
        let dot: BigRational = a.iter().zip(&b).map(|(x, y)| q(x) * q(y)).sum();
        assert_eq!(number::dot(a.iter().zip(&b)).to_rational(), dot);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.mul(y).to_rational(), q(x) * q(y));
            assert_eq!(x.sub(y).to_rational(), q(x) - q(y));
            assert_eq!(x.neg().to_rational(), -q(x));
            assert_eq!(x.cmp_to(y), q(x).cmp(&q(y)));
            // One value, one representation.
            assert_eq!(Dyadic::from_rational(&q(x)).as_ref(), Some(x));
        }
    }
}

/// A random rational over a wide range of magnitudes (subnormals and overflow included).
fn random_rational(r: &mut Rng) -> BigRational {
    let big = |r: &mut Rng| {
        let words = 1 + r.below(4);
        (0..words).fold(BigInt::zero(), |acc, _| {
            (acc << 64u32) + BigInt::from(r.next())
        }) >> r.below(64) as usize
    };
    let n = big(r);
    let d = big(r) + BigInt::one();
    let mut v = BigRational::new(n, d);
    let shift = r.below(2300) as i64 - 1150;
    let p = BigRational::from_integer(BigInt::one() << shift.unsigned_abs() as usize);
    v = if shift >= 0 { v * p } else { v / p };
    if r.below(2) == 0 {
        -v
    } else {
        v
    }
}

#[test]
fn rounding_gives_the_adjacent_f64_values() {
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut overflow, mut exact, mut tiny) = (0, 0, 0);
    for i in 0..20_000 {
        let v = if i % 10 == 0 {
            // Exact f64 values, where down = up = v.
            BigRational::from_float(f64::from_bits(r.next())).unwrap_or_default()
        } else {
            random_rational(&mut r)
        };
        let (d, u) = (round_rational(&v, Dir::Down), round_rational(&v, Dir::Up));
        let max = BigRational::from_float(f64::MAX).unwrap();
        if v > max || v < -max.clone() {
            overflow += 1;
            let (inside, outside) = if v > max { (d, u) } else { (u, d) };
            assert!(outside.is_none());
            assert_eq!(f64_of(&inside.unwrap()).abs(), f64::MAX);
            continue;
        }
        let (d, u) = (d.unwrap(), u.unwrap());
        let (df, uf) = (f64_of(&d), f64_of(&u));
        assert!(d.to_rational() <= v && v <= u.to_rational(), "{v}");
        if d == u {
            exact += 1;
            assert_eq!(d.to_rational(), v);
        } else {
            assert!(BigRational::from_float(df.next_up()).unwrap() > v, "{v}");
            assert!(BigRational::from_float(uf.next_down()).unwrap() < v, "{v}");
            assert_eq!(df.next_up(), uf);
        }
        if df.abs() < f64::MIN_POSITIVE {
            tiny += 1;
        }
        // Rounding a dyadic agrees with rounding its rational.
        let dy = Dyadic::from_rational(&d.to_rational().clone()).unwrap();
        assert_eq!(number::round_dyadic(&dy, Dir::Up), Some(d.clone()));
    }
    assert!(
        overflow > 100 && exact > 1000 && tiny > 100,
        "{overflow} {exact} {tiny}"
    );
}

#[test]
fn rounding_dyadics_with_long_mantissas() {
    let mut r = Rng(7);
    for _ in 0..5_000 {
        let m = (BigInt::from(r.next()) << 64u32) + BigInt::from(r.next());
        let m = if r.below(2) == 0 { -m } else { m };
        let x = Dyadic::new(m, r.below(2400) as i64 - 1250);
        let v = x.to_rational();
        for dir in [Dir::Down, Dir::Up] {
            assert_eq!(number::round_dyadic(&x, dir), round_rational(&v, dir));
        }
    }
}

fn layer_shapes(net: &onnx::Network) -> Vec<(usize, usize, bool)> {
    net.layers
        .iter()
        .map(|l| (l.wt.len(), l.outputs(), l.relu))
        .collect()
}

fn d(x: f32) -> Dyadic {
    Dyadic::from_f32(x).unwrap()
}

#[test]
fn onnx_gemm_matmul_add_relu_flatten() {
    let nodes = vec![
        node("Flatten", &["x"], &["f"], &[attr_i("axis", 1)]),
        // Gemm with transB = 0: B is [in, out] = [2, 3].
        node(
            "Gemm",
            &["f", "B0", "C0"],
            &["g"],
            &[
                attr_i("transA", 0),
                attr_f("alpha", 1.0),
                attr_f("beta", 1.0),
            ],
        ),
        node("Relu", &["g"], &["r"], &[]),
        node("MatMul", &["r", "M1"], &["m"], &[]),
        node("Add", &["A1", "m"], &["a"], &[]),
        node("Identity", &["a"], &["y"], &[]),
    ];
    let inits = vec![
        tensor("B0", &[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 0.1], false, false),
        tensor("C0", &[3], &[0.5, -0.5, 0.25], true, false),
        tensor("M1", &[3, 1], &[1.0, -1.0, 2.0], false, true),
        tensor("A1", &[1], &[7.0], true, false),
    ];
    // Older exporters list initializers among the inputs.
    let m = model(&nodes, &inits, &["B0", "x", "C0"], &["y"]);
    let net = onnx::read(&m).unwrap();
    assert_eq!(net.inputs, 2);
    assert_eq!(layer_shapes(&net), vec![(2, 3, true), (3, 1, false)]);
    let l0 = &net.layers[0];
    assert_eq!(l0.w[0], vec![d(1.0), d(4.0)]);
    assert_eq!(l0.w[2], vec![d(3.0), d(0.1)]);
    assert_eq!(l0.b, vec![d(0.5), d(-0.5), d(0.25)]);
    assert_eq!(net.layers[1].w, vec![vec![d(1.0), d(-1.0), d(2.0)]]);
    assert_eq!(net.layers[1].b, vec![d(7.0)]);
    // Every prefix of the file is an error or a complete model, never a panic.
    for n in 0..m.len() {
        if let Ok(p) = onnx::read(&m[..n]) {
            assert_eq!(layer_shapes(&p), layer_shapes(&net));
        }
    }
}

#[test]
fn onnx_gemm_trans_b() {
    let m = mlp(&[(
        vec![vec![1.0, 2.0], vec![3.0, 4.0], vec![5.0, 6.0]],
        vec![1.0, 2.0, 3.0],
        true,
    )]);
    let net = onnx::read(&m).unwrap();
    assert_eq!(layer_shapes(&net), vec![(2, 3, true)]);
    assert_eq!(net.layers[0].w[1], vec![d(3.0), d(4.0)]);
    assert_eq!(net.layers[0].wt[1], vec![d(2.0), d(4.0), d(6.0)]);
}

#[test]
fn onnx_errors_are_named() {
    let conv = model(
        &[node("Conv", &["x", "W"], &["y"], &[])],
        &[tensor("W", &[1, 1], &[1.0], true, false)],
        &["x"],
        &["y"],
    );
    let e = onnx::read(&conv).unwrap_err();
    assert!(e.contains("node 0") && e.contains("`Conv`"), "{e}");
    let alpha = model(
        &[node("Gemm", &["x", "W"], &["y"], &[attr_f("alpha", 2.0)])],
        &[tensor("W", &[1, 1], &[1.0], true, false)],
        &["x"],
        &["y"],
    );
    assert!(onnx::read(&alpha).unwrap_err().contains("alpha"));
    let dims = model(
        &[node("MatMul", &["x", "W"], &["y"], &[])],
        &[tensor("W", &[2, 2], &[1.0], true, false)],
        &["x"],
        &["y"],
    );
    assert!(onnx::read(&dims).unwrap_err().contains("dims"));
    let shapes = model(
        &[
            node("MatMul", &["x", "W"], &["h"], &[]),
            node("MatMul", &["h", "V"], &["y"], &[]),
        ],
        &[
            tensor("W", &[1, 2], &[1.0, 2.0], true, false),
            tensor("V", &[3, 1], &[1.0; 3], true, false),
        ],
        &["x"],
        &["y"],
    );
    assert!(onnx::read(&shapes).unwrap_err().contains("node 1"));
    let broken = model(&[node("Relu", &["x"], &["h"], &[])], &[], &["x"], &["y"]);
    assert!(onnx::read(&broken).is_err());
    assert!(onnx::read(b"\xff\xff\xff").is_err());
    assert!(onnx::read(&[0x3a, 0x05, 0x0a]).is_err()); // graph runs past the end
}

#[test]
fn onnx_rl_benchmarks() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/vnncomp/rl_benchmarks/onnx");
    for (name, shape) in [
        ("cartpole", vec![4, 64, 64, 2]),
        ("lunarlander", vec![8, 64, 64, 4]),
        ("dubinsrejoin", vec![8, 256, 256, 8]),
    ] {
        let p = dir.join(format!("{name}.onnx"));
        let Ok(bytes) = std::fs::read(&p) else {
            println!("SKIP: {} is absent", p.display());
            continue;
        };
        let net = onnx::read(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut got = vec![net.inputs];
        got.extend(net.layers.iter().map(|l| l.outputs()));
        assert_eq!(got, shape, "{name}");
        let relu: Vec<bool> = net.layers.iter().map(|l| l.relu).collect();
        assert_eq!(relu, vec![true, true, false], "{name}");
    }
}

fn atom_text(a: &certcheck::atom::Atom) -> String {
    let mut s: Vec<String> = a.x.iter().map(|(i, c)| format!("{c}x{i}")).collect();
    s.extend(a.y.iter().map(|(j, c)| format!("{c}y{j}")));
    format!(
        "{} {} {}",
        s.join("+"),
        a.k,
        if a.strict { "<" } else { "<=" }
    )
}

#[test]
fn vnnlib_dnf_of_nested_and_or() {
    let src = "; header\n(declare-const X_0 Real)\n(declare-const X_1 Real) ; two inputs\n(declare-const Y_0 Real)\n(declare-const Y_1 Real)\n\
               (assert (<= X_0 0.5))\n(assert (>= X_0 -5e-1))\n(assert (and (<= X_1 1) (>= X_1 0)))\n\
               (assert (or (and (<= Y_0 Y_1) (or (> Y_0 3) (< (* 2 Y_1) (- Y_0 1)))) (>= (+ Y_0 (* 2 Y_1) X_1) 3)))";
    let s = vnnlib::read(src).unwrap();
    assert_eq!((s.inputs, s.outputs), (2, 2));
    let dnf: Vec<Vec<String>> = s
        .dnf
        .iter()
        .map(|c| c.iter().map(atom_text).collect())
        .collect();
    let boxes = ["1x0 -1/2 <=", "-1x0 -1/2 <=", "1x1 -1 <=", "-1x1 0 <="];
    assert_eq!(dnf.len(), 3);
    for c in &dnf {
        assert_eq!(&c[..4], &boxes);
    }
    assert_eq!(&dnf[0][4..], ["1y0+-1y1 0 <=", "-1y0 3 <"]);
    assert_eq!(&dnf[1][4..], ["1y0+-1y1 0 <=", "-1y0+2y1 1 <"]);
    assert_eq!(&dnf[2][4..], ["-1x1+-1y0+-2y1 3 <="]);
}

#[test]
fn vnnlib_not_equality_chains_division() {
    let src = "(declare-const X_0 Real)(declare-const Y_0 Real)\
               (assert (not (and (< Y_0 1) (>= X_0 2))))(assert (= X_0 (/ 1 4)))(assert (<= 0 X_0 1))";
    let s = vnnlib::read(src).unwrap();
    let dnf: Vec<Vec<String>> = s
        .dnf
        .iter()
        .map(|c| c.iter().map(atom_text).collect())
        .collect();
    let rest = ["-1x0 1/4 <=", "1x0 -1/4 <=", "-1x0 0 <=", "1x0 -1 <="];
    assert_eq!(dnf.len(), 2);
    assert_eq!(dnf[0][0], "-1y0 1 <=");
    assert_eq!(dnf[1][0], "1x0 -2 <");
    assert_eq!(&dnf[1][1..], &rest);
    assert!(vnnlib::read("(assert false)").unwrap().dnf.is_empty());
    assert_eq!(vnnlib::read("(assert true)").unwrap().dnf, vec![vec![]]);
}

#[test]
fn vnnlib_errors_are_located() {
    let e = vnnlib::read("(declare-const X_0 Real)\n(assert (<= X_0 foo))").unwrap_err();
    assert!(
        e.starts_with("line 2, column 17:") && e.contains("foo"),
        "{e}"
    );
    let e = vnnlib::read("(declare-const X_0 Real)\n  (assert (<= (* X_0 X_0) 1))").unwrap_err();
    assert!(
        e.starts_with("line 2, column 15:") && e.contains("not linear"),
        "{e}"
    );
    assert!(vnnlib::read("(declare-const Z Real)")
        .unwrap_err()
        .contains("X_i or Y_j"));
    assert!(vnnlib::read("(declare-const X_1 Real)")
        .unwrap_err()
        .contains("numbered"));
    assert!(vnnlib::read("(assert (<= 1 2)")
        .unwrap_err()
        .contains("unclosed"));
    assert!(vnnlib::read(")").unwrap_err().contains("unbalanced"));
    assert!(vnnlib::read(&"(".repeat(5000))
        .unwrap_err()
        .contains("nested too deeply"));
    assert!(
        vnnlib::read("(declare-const X_0 Real)(declare-const X_0 Real)")
            .unwrap_err()
            .contains("twice")
    );
    assert!(vnnlib::read("(check-sat)")
        .unwrap_err()
        .contains("unsupported command"));
    // Nesting up to the limit is read (on a test thread's small stack).
    let deep = format!(
        "(declare-const X_0 Real)(assert {}(<= X_0 1){})",
        "(and ".repeat(250),
        ")".repeat(250)
    );
    assert_eq!(vnnlib::read(&deep).unwrap().dnf.len(), 1);
    // 2^17 conjunctions exceed the limit.
    let mut big = String::from("(declare-const X_0 Real)");
    for _ in 0..17 {
        big.push_str("(assert (or (<= X_0 0) (>= X_0 1)))");
    }
    assert!(vnnlib::read(&big).unwrap_err().contains("exceeds"));
}

#[test]
fn onnx_weight_first_matmul_and_sub_of_a_constant() {
    // `Sub(x, c)` at the input, then `MatMul(W, x)` with W [out, in] = [2, 2], a bias, a ReLU,
    // `Sub` after the ReLU (folded into the next layer), and `Sub` after an affine layer.
    let nodes = vec![
        node("Sub", &["x", "C"], &["s"], &[]),
        node("MatMul", &["W", "s"], &["m"], &[]),
        node("Add", &["m", "B"], &["a"], &[]),
        node("Relu", &["a"], &["r"], &[]),
        node("Sub", &["r", "D"], &["t"], &[]),
        node("MatMul", &["t", "V"], &["v"], &[]),
        node("Sub", &["v", "E"], &["y"], &[]),
    ];
    let inits = vec![
        tensor("C", &[2], &[1.0, -2.0], true, false),
        tensor("W", &[2, 2], &[1.0, 2.0, 3.0, 4.0], true, false),
        tensor("B", &[2], &[0.5, 0.25], true, false),
        tensor("D", &[1], &[0.5], true, false),
        tensor("V", &[2, 1], &[1.0, -1.0], true, false),
        tensor("E", &[1], &[3.0], true, false),
    ];
    let net = onnx::read(&model(&nodes, &inits, &["x"], &["y"])).unwrap();
    assert_eq!(layer_shapes(&net), vec![(2, 2, true), (2, 1, false)]);
    let l0 = &net.layers[0];
    // y = W (x - c) + b: rows of W as written, bias b - W c = (0.5 - (1 - 4), 0.25 - (3 - 8)).
    assert_eq!(l0.w, vec![vec![d(1.0), d(2.0)], vec![d(3.0), d(4.0)]]);
    assert_eq!(l0.b, vec![d(3.5), d(5.25)]);
    // v = V^T (r - 0.5) - 3: bias -(1 - 1) * 0.5 - 3.
    assert_eq!(net.layers[1].w, vec![vec![d(1.0), d(-1.0)]]);
    assert_eq!(net.layers[1].b, vec![d(-3.0)]);
    // The float tier's copies are of the finished layers (biases after `Add` and `Sub`).
    for l in &net.layers {
        let f: Vec<f64> = l.b.iter().map(|b| b.to_f64().unwrap()).collect();
        assert_eq!(l.bf, f);
        let w: Vec<Vec<f64>> =
            l.w.iter()
                .map(|r| r.iter().map(|v| v.to_f64().unwrap()).collect())
                .collect();
        assert_eq!(l.wf, w);
    }
    assert_eq!(l0.bf, vec![3.5, 5.25]);
    assert_eq!(l0.colmax, vec![3.0, 4.0]);
    // A constant minus the activation is not an affine shift the reader folds.
    let bad = vec![
        node("Sub", &["C", "x"], &["s"], &[]),
        node("MatMul", &["s", "V"], &["y"], &[]),
    ];
    let inits = vec![
        tensor("C", &[2], &[1.0, -2.0], true, false),
        tensor("V", &[2, 1], &[1.0, -1.0], true, false),
    ];
    assert!(onnx::read(&model(&bad, &inits, &["x"], &["y"])).is_err());
}

#[test]
fn ncubev_unsafe_set_is_the_negated_formula() {
    use certcheck::ncubev::read;
    let q = |n: i64, d: i64| num_rational::BigRational::new(n.into(), d.into());
    let m = r#""x" => (Input, 1), "y" => (Output, 1)"#;
    // x in [0, 2], a = 2 x (fixed), and the property y >= a^2 / 4 - 1 unless x = 1.
    let s = read(
        "0 <= x & x <= 2 -> (y >= a^2/4 - 1 | x = 1)",
        r#""a" => "2*x""#,
        m,
    )
    .unwrap();
    assert_eq!((s.inputs, s.outputs), (1, 1));
    let unsafe_at = |x: (i64, i64), y: (i64, i64)| s.unsafe_set.holds(&[q(x.0, x.1), q(y.0, y.1)]);
    assert!(unsafe_at((1, 2), (-1, 1))); // y = -1 < 1/4 - 1
    assert!(!unsafe_at((1, 2), (-3, 4))); // y = -3/4 = x^2 - 1: on the boundary, safe
    assert!(unsafe_at((1, 2), (-4, 5)));
    assert!(!unsafe_at((1, 1), (-5, 1))); // x = 1: the property holds
    assert!(!unsafe_at((3, 1), (-5, 1))); // outside the precondition
                                          // Comparisons of both directions and `!=`, nested negation.
    let s = read("!(x != 0) -> !!(y > x)", "", m).unwrap();
    assert!(s.unsafe_set.holds(&[q(0, 1), q(0, 1)]));
    assert!(!s.unsafe_set.holds(&[q(0, 1), q(1, 1)]));
    assert!(!s.unsafe_set.holds(&[q(1, 1), q(0, 1)]));
    for bad in ["x <=", "x <= 1 ->", "(x <= 1", "x <= 1 & & y", "x @ 1"] {
        assert!(read(bad, "", m).is_err(), "{bad}");
    }
    assert!(read("x <= 1", "", r#""x" => (Input, 2)"#)
        .unwrap_err()
        .contains("indices"));
}
