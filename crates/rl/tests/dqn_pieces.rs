//! The target update and one gradient step, checked against an independent computation.

use candle_core::{Device, Tensor};
use rl::qnet::{clip_grad_norm, QNet};

#[test]
fn target_copy_is_exact_and_independent() {
    let mut rng = highway::rng::Pcg64::from_seed(1);
    let online = QNet::new(&[8], &mut rng).unwrap();
    let target = online.duplicate().unwrap();
    assert_eq!(
        online.weight_bytes().unwrap(),
        target.weight_bytes().unwrap()
    );
    // Changing the online net leaves the target alone until the next copy.
    let w = online.layers[0].w.as_tensor();
    online.layers[0].w.set(&(w + 1.0).unwrap()).unwrap();
    assert_ne!(
        online.weight_bytes().unwrap(),
        target.weight_bytes().unwrap()
    );
    target.copy_from(&online).unwrap();
    assert_eq!(
        online.weight_bytes().unwrap(),
        target.weight_bytes().unwrap()
    );
    // ... and the copy does not alias: another online change is not seen by the target.
    let w = online.layers[0].w.as_tensor();
    online.layers[0].w.set(&(w * 2.0).unwrap()).unwrap();
    assert_ne!(
        online.weight_bytes().unwrap(),
        target.weight_bytes().unwrap()
    );
}

#[test]
fn gradient_of_huber_loss_matches_finite_differences() {
    let mut rng = highway::rng::Pcg64::from_seed(2);
    let net = QNet::new(&[6], &mut rng).unwrap();
    let obs: Vec<f32> = (0..4 * 25).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
    let actions: Vec<u32> = vec![0, 2, 1, 2];
    let y: Vec<f32> = vec![0.3, -2.0, 1.5, 0.1];
    let dev = Device::Cpu;
    let loss_of = |net: &QNet| {
        let x = Tensor::from_slice(&obs, (4, 25), &dev).unwrap();
        let a = Tensor::from_slice(&actions, (4, 1), &dev).unwrap();
        let t = Tensor::from_slice(&y, (4, 1), &dev).unwrap();
        let q = net.forward(&x).unwrap().gather(&a, 1).unwrap();
        candle_nn::loss::huber(&q, &t, 1.0).unwrap()
    };
    let grads = loss_of(&net).backward().unwrap();
    let b_last = net.layers[1].b.clone();
    let g = grads
        .get(b_last.as_tensor())
        .unwrap()
        .to_vec1::<f32>()
        .unwrap();
    // Central differences in f64 on a copy of the output bias.
    for k in 0..3 {
        let base = b_last.as_tensor().to_vec1::<f32>().unwrap();
        let eval = |delta: f32| {
            let mut b = base.clone();
            b[k] += delta;
            b_last
                .set(&Tensor::from_slice(&b, 3, &dev).unwrap())
                .unwrap();
            let l = loss_of(&net).to_scalar::<f32>().unwrap() as f64;
            b_last
                .set(&Tensor::from_slice(&base, 3, &dev).unwrap())
                .unwrap();
            l
        };
        let h = 1e-2f32;
        let fd = (eval(h) - eval(-h)) / (2.0 * h as f64);
        assert!(
            (fd - g[k] as f64).abs() < 2e-3,
            "bias {k}: fd {fd}, autodiff {}",
            g[k]
        );
    }
    // Clipping rescales to the requested norm and leaves small gradients alone.
    let mut grads = loss_of(&net).backward().unwrap();
    let vars = net.vars();
    let norm = clip_grad_norm(&mut grads, &vars, 0.0).unwrap();
    assert!(norm > 0.0);
    let norm2 = clip_grad_norm(&mut grads, &vars, norm / 4.0).unwrap();
    assert!((norm2 - norm).abs() < 1e-9 * norm.max(1.0));
    let after = clip_grad_norm(&mut grads, &vars, 0.0).unwrap();
    assert!(
        (after - norm / 4.0).abs() < 1e-4 * norm,
        "{after} vs {}",
        norm / 4.0
    );
}

/// The learning-curve figures carry the log: one reward series per run, evaluation and training
/// crash rates, labelled axes, a legend when two runs are compared.
#[test]
fn learning_curve_figures_carry_the_log() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../nets");
    let a = rl::log::read_csv(&dir.join("improved.csv")).unwrap();
    let b = rl::log::read_csv(&dir.join("improved-shielded.csv")).unwrap();
    let figs = rl::plot::learning_curve_figures(&[("improved", &a), ("improved-shielded", &b)]);
    assert_eq!(figs.len(), 2);
    for f in &figs {
        f.check().unwrap();
        assert!(f.has_legend());
        assert!(!f.x_label.is_empty() && !f.y_label.is_empty());
    }
    assert_eq!(figs[0].series.len(), 2);
    let rewards: Vec<(f64, f64)> = a
        .iter()
        .filter(|r| r.eval_reward.is_finite())
        .map(|r| (r.step as f64, r.eval_reward))
        .collect();
    assert_eq!(figs[0].series[0].points, rewards);
    assert!(figs[1]
        .series
        .iter()
        .any(|s| s.name == "improved-shielded: evaluation"));
    let out = std::env::temp_dir().join(format!("rl-curve-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    rl::plot::learning_curve(&out.join("c.png"), &[("improved", &a)]).unwrap();
    let svg = std::fs::read_to_string(out.join("c.svg")).unwrap();
    assert!(svg.contains("environment step") && svg.contains("mean reward per episode"));
    let _ = std::fs::remove_dir_all(&out);
}
