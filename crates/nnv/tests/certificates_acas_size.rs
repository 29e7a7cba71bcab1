//! Certificates on networks of ACAS Xu's size (5 inputs, six ReLU layers of 50, 5 outputs), as
//! generated stand-ins for VNN-COMP's ACAS Xu set (not in `../shared`): random weights, a small
//! input box around a random centre, and the property "`Y_0 - Y_1 >= t`" with `t` above every
//! sampled value, so that most instances are `unsat`. Every `unsat` verdict's certificate must be
//! valid; the same certificate for a property the whole box violates must be rejected.

mod random;

use nn::{Layer, Network};
use nnv::{Mode, Options, Settings, Verdict};
use random::Rng;
use std::time::Instant;

fn acas_sized(rng: &mut Rng) -> Network {
    let dims = [5, 50, 50, 50, 50, 50, 50, 5];
    let layers = dims
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            // Weights of about 1/sqrt(fan-in), with few bits (exact arithmetic stays cheap).
            let s = 1.5 / (w[0] as f64).sqrt();
            let ws = (0..w[0] * w[1]).map(|_| rng.coarse(-s, s)).collect();
            let bs = (0..w[1]).map(|_| rng.coarse(-0.1, 0.1)).collect();
            Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    Network::new(layers).unwrap()
}

fn property(lo: &[f64], hi: &[f64], t: f64) -> String {
    let mut s = String::new();
    for i in 0..5 {
        s += &format!("(declare-const X_{i} Real)\n");
    }
    for j in 0..5 {
        s += &format!("(declare-const Y_{j} Real)\n");
    }
    for i in 0..5 {
        s += &format!(
            "(assert (>= X_{i} {}))\n(assert (<= X_{i} {}))\n",
            lo[i], hi[i]
        );
    }
    s + &format!("(assert (>= (- Y_0 Y_1) {t}))\n")
}

#[test]
fn certificates_of_acas_sized_networks_are_valid() {
    let mut rng = Rng(0x0123_4567_89ab_cdef);
    let (mut unsat, mut sat, mut other) = (0, 0, 0);
    let (mut t_verify, mut t_check) = (0.0, 0.0);
    for k in 0..12 {
        let net = acas_sized(&mut rng);
        let c: Vec<f64> = (0..5).map(|_| rng.coarse(-1.0, 1.0)).collect();
        let r = 0.1;
        let lo: Vec<f64> = c.iter().map(|v| v - r).collect();
        let hi: Vec<f64> = c.iter().map(|v| v + r).collect();
        // The largest sampled Y_0 - Y_1, plus 3/10 of the sampled spread.
        let (mut best, mut worst) = (f64::NEG_INFINITY, f64::INFINITY);
        for _ in 0..200 {
            let x: Vec<f64> = (0..5).map(|i| rng.range(lo[i], hi[i])).collect();
            let y = net.forward_f64(&x);
            best = best.max(y[0] - y[1]);
            worst = worst.min(y[0] - y[1]);
        }
        let t = ((best + 0.3 * (best - worst).max(1e-3)) * 1024.0).ceil() / 1024.0;
        let text = property(&lo, &hi, t);
        let spec = nnv::vnnlib::parse("acas.vnnlib", &text).unwrap();
        let onnx = nn::onnx::to_bytes(&net, nn::onnx::ExportPrecision::Auto);
        let options = Options {
            mode: Mode::FirstCounterexample,
            threads: 1,
            timeout: Some(std::time::Duration::from_secs(60)),
            settings: Settings::default(),
            certificate: true,
        };
        let t0 = Instant::now();
        let o = nnv::verify(
            &net,
            &spec,
            &options,
            &nnv::simplex::DenseSimplex,
            &nnv::Progress::default(),
            &|_| {},
        )
        .unwrap();
        t_verify += t0.elapsed().as_secs_f64();
        match o.verdict {
            Verdict::Unsat => {
                unsat += 1;
                let layers: Vec<(usize, bool)> =
                    net.layers.iter().map(|l| (l.outputs, l.relu)).collect();
                let body = o.proof.as_ref().expect("an unsat proof");
                let cert = nnv::cert::write(body, 5, &layers, &onnx, text.as_bytes()).unwrap();
                let t1 = Instant::now();
                let s = certcheck::check(&onnx, &text, &cert)
                    .unwrap_or_else(|e| panic!("instance {k}: {e}"));
                t_check += t1.elapsed().as_secs_f64();
                assert!(s.regions.is_empty());
                // Re-aimed at a property the whole box violates (`Y_0 - Y_1 >= worst - 1`
                // holds nowhere false): rejected.
                let wrong = property(&lo, &hi, ((worst - 1.0) * 1024.0).floor() / 1024.0);
                let (h, b) = cert.split_at(cert.iter().position(|&c| c == b'\n').unwrap());
                let mut hv: serde_json::Value = serde_json::from_slice(h).unwrap();
                hv["spec"]["fnv64"] = format!("{:016x}", certcheck::fnv64(wrong.as_bytes())).into();
                let mut moved = serde_json::to_vec(&hv).unwrap();
                moved.extend_from_slice(b);
                assert!(
                    certcheck::check(&onnx, &wrong, &moved).is_err(),
                    "instance {k}"
                );
            }
            Verdict::Sat => sat += 1,
            _ => other += 1,
        }
    }
    println!(
        "ACAS Xu-sized: {unsat} unsat (certificates valid), {sat} sat, {other} other; verify {t_verify:.2} s, check {t_check:.2} s"
    );
    assert!(unsat >= 8, "too few unsat instances: {unsat}");
}
