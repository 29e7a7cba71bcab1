//! ONNX import against the Python `onnx` reference evaluator (fixtures made by
//! `tools/make_onnx_fixtures.py`), exact/interval passes, export round trips.

use nn::onnx::{self, ExportPrecision};
use nn::{Interval, Network, Rational};
use num_traits::ToPrimitive;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn shared() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared");
    p.is_dir().then_some(p)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * (1.0 + b.abs())
}

fn load_json(name: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(data(name)).unwrap()).unwrap()
}

fn vecs(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

/// Checks f64, exact and interval passes of `net` on one input against the reference output.
fn check_point(net: &Network, x: &[f64], expected: &[f64], what: &str) {
    let y = net.forward_f64(x);
    assert_eq!(y.len(), expected.len(), "{what}: output length");
    let xr: Vec<Rational> = x.iter().map(|&v| nn::to_rational(v).unwrap()).collect();
    let ye = net.forward_exact(&xr);
    let yi = net.forward_interval(&x.iter().map(|&v| Interval::point(v)).collect::<Vec<_>>());
    for k in 0..y.len() {
        assert!(
            close(y[k], expected[k]),
            "{what}: f64 output {k}: {} vs reference {}",
            y[k],
            expected[k]
        );
        let e = ye[k].to_f64().unwrap();
        assert!(
            close(e, expected[k]),
            "{what}: exact output {k}: {e} vs {}",
            expected[k]
        );
        let lo = Rational::from_float(yi[k].lo).unwrap();
        let hi = Rational::from_float(yi[k].hi).unwrap();
        assert!(
            lo <= ye[k] && ye[k] <= hi,
            "{what}: interval {:?} misses exact output {k}",
            yi[k]
        );
    }
}

#[test]
fn fixtures_match_reference_evaluator() {
    for name in ["gemm_relu", "matmul_norm", "sb3_argmax", "column_form"] {
        let net =
            onnx::load(&data(&format!("{name}.onnx"))).unwrap_or_else(|e| panic!("{name}: {e}"));
        let j = load_json(&format!("{name}.json"));
        let xs = vecs(&j["inputs"]);
        let ys = vecs(&j["outputs"]);
        assert_eq!(xs.len(), 6);
        for (x, y) in xs.iter().zip(&ys) {
            check_point(&net, x, y, name);
        }
        if let Some(am) = j.get("argmax") {
            assert!(net.argmax_stripped, "{name}: ArgMax should be stripped");
            for (x, a) in xs.iter().zip(am.as_array().unwrap()) {
                let y = net.forward_f64(x);
                let best = (0..y.len())
                    .max_by(|&i, &k| y[i].total_cmp(&y[k]).then(k.cmp(&i)))
                    .unwrap();
                assert_eq!(best as u64, a.as_u64().unwrap(), "{name}: argmax");
            }
        } else {
            assert!(!net.argmax_stripped);
        }
    }
}

#[test]
fn fixture_shapes() {
    let net = onnx::load(&data("sb3_argmax.onnx")).unwrap();
    assert_eq!(net.input_shape, vec![2, 3]);
    assert_eq!(
        (net.input_dim(), net.output_dim(), net.layers.len()),
        (6, 3, 3)
    );
    // Division by 3, 6.28.. and 1100 folds into inexact f64 weights: enclosures must be present.
    let net = onnx::load(&data("matmul_norm.onnx")).unwrap();
    assert!(net.layers[0].enclosure.is_some());
    assert_eq!(net.relu_count(), 6);
}

#[test]
fn unsupported_op_names_node_and_op() {
    let err = onnx::load(&data("unsupported_sigmoid.onnx"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("squash") && err.contains("Sigmoid"), "{err}");
    let err = onnx::from_bytes(b"\xff\xff\xff").unwrap_err().to_string();
    assert!(err.contains("not a valid ONNX"), "{err}");
    let err = onnx::load(Path::new("/nonexistent/x.onnx"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("/nonexistent/x.onnx"), "{err}");
}

#[test]
fn shared_networks_load_and_match_reference() {
    let Some(root) = shared() else {
        eprintln!("SKIP: ../shared not present");
        return;
    };
    let j = load_json("shared_expected.json");
    let map = j.as_object().unwrap();
    assert_eq!(map.len(), 12);
    for (rel, rec) in map {
        let net = onnx::load(&root.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
        let xs = vecs(&rec["inputs"]);
        let ys = vecs(&rec["outputs"]);
        for (x, y) in xs.iter().zip(&ys) {
            if net.argmax_stripped {
                let out = net.forward_f64(x);
                let best = (0..out.len())
                    .max_by(|&i, &k| out[i].total_cmp(&out[k]).then(k.cmp(&i)))
                    .unwrap();
                assert_eq!(best as f64, y[0], "{rel}: argmax");
            } else {
                check_point(&net, x, y, rel);
            }
        }
    }
}

fn same_exact_weights(a: &Network, b: &Network) {
    assert_eq!(a.layers.len(), b.layers.len());
    for (la, lb) in a.layers.iter().zip(&b.layers) {
        assert_eq!(
            (la.inputs, la.outputs, la.relu),
            (lb.inputs, lb.outputs, lb.relu)
        );
        assert_eq!(la.w, lb.w);
        assert_eq!(la.b, lb.b);
    }
}

#[test]
fn export_round_trips() {
    for name in ["gemm_relu", "sb3_argmax", "column_form"] {
        let net = onnx::load(&data(&format!("{name}.onnx"))).unwrap();
        assert!(net.is_f32_exact(), "{name}");
        // Left in the temp dir so `tools/make_onnx_fixtures.py --check` can validate it.
        let tmp = std::env::temp_dir().join(format!("dlguard_export_{name}.onnx"));
        onnx::save(&net, &tmp, ExportPrecision::Auto).unwrap();
        for prec in [
            ExportPrecision::F32,
            ExportPrecision::F64,
            ExportPrecision::Auto,
        ] {
            let back = onnx::from_bytes(&onnx::to_bytes(&net, prec)).unwrap();
            same_exact_weights(&net, &back);
        }
    }
    // Inexact (folded) weights: F64 export keeps the f64 weights exactly.
    let net = onnx::load(&data("matmul_norm.onnx")).unwrap();
    let back = onnx::from_bytes(&onnx::to_bytes(&net, ExportPrecision::Auto)).unwrap();
    same_exact_weights(&net, &back);
}

mod random {
    use super::*;
    use nn::Layer;
    use proptest::prelude::*;

    fn arb_net() -> impl Strategy<Value = (Network, Vec<f64>)> {
        (1usize..4, 1usize..5, 1usize..4, 1usize..4).prop_flat_map(|(n_in, h, depth, n_out)| {
            let mut dims = vec![n_in];
            dims.extend(std::iter::repeat_n(h, depth));
            dims.push(n_out);
            let sizes: Vec<(usize, usize)> = dims.windows(2).map(|w| (w[0], w[1])).collect();
            let layers = sizes
                .iter()
                .map(|&(i, o)| {
                    (
                        prop::collection::vec(-2.0f64..2.0, i * o),
                        prop::collection::vec(-1.0f64..1.0, o),
                    )
                })
                .collect::<Vec<_>>();
            (layers, prop::collection::vec(-3.0f64..3.0, n_in)).prop_map(move |(ws, x)| {
                let n = ws.len();
                let layers = ws
                    .into_iter()
                    .zip(&sizes)
                    .enumerate()
                    .map(|(k, ((w, b), &(i, o)))| Layer::from_f64(i, o, w, b, k + 1 < n).unwrap())
                    .collect();
                (Network::new(layers).unwrap(), x)
            })
        })
    }

    proptest! {
        #[test]
        fn passes_agree_and_intervals_enclose((net, x) in arb_net(), r in 0.0f64..0.5) {
            let xr: Vec<Rational> = x.iter().map(|&v| nn::to_rational(v).unwrap()).collect();
            let exact = net.forward_exact(&xr);
            let approx = net.forward_f64(&x);
            let boxed: Vec<Interval> = x.iter().map(|&v| Interval::new(v - r, v + r)).collect();
            let iv = net.forward_interval(&boxed);
            for k in 0..exact.len() {
                let e = exact[k].to_f64().unwrap();
                prop_assert!((e - approx[k]).abs() <= 1e-9 * (1.0 + e.abs()));
                prop_assert!(Rational::from_float(iv[k].lo).unwrap() <= exact[k]);
                prop_assert!(exact[k] <= Rational::from_float(iv[k].hi).unwrap());
            }
            let back = onnx::from_bytes(&onnx::to_bytes(&net, ExportPrecision::F64)).unwrap();
            prop_assert_eq!(back.forward_exact(&xr), exact);
        }
    }
}
