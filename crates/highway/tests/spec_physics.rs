//! Property tests of the ABZ-spec physics: speeds stay in [0, V], the exact integrator
//! agrees with the closed-form solution, Euler converges to it as sub-steps grow, and the
//! resulting "Euler crash" (a crash that disappears at a finer step) can be shown.

use highway::config::{ActionConfig, EnvConfig, Integrator, Physics, SpecConfig, TrafficConfig};
use highway::spec::{integrate, Segment};
use highway::HighwayEnv;
use proptest::prelude::*;

fn spec_cfg(integrator: Integrator, sim_freq: u32, b_min: f64, vehicles: usize) -> EnvConfig {
    EnvConfig {
        vehicles_count: vehicles,
        simulation_frequency: sim_freq,
        physics: Physics::Spec(SpecConfig::paper(b_min, integrator)),
        ..EnvConfig::probe(sim_freq)
    }
}

/// Closed form of constant acceleration `a` for time `t` from (x, v), speed clamped to [0, V]
/// (written independently of `highway::spec`: stopping / saturation distance first).
fn closed_form(x: f64, v: f64, a: f64, t: f64, v_max: f64) -> (f64, f64) {
    if a < 0.0 && v + a * t <= 0.0 {
        (x + v * v / (2.0 * -a), 0.0)
    } else if a > 0.0 && v + a * t >= v_max {
        let t_sat = (v_max - v) / a;
        (
            x + (v_max * v_max - v * v) / (2.0 * a) + v_max * (t - t_sat),
            v_max,
        )
    } else {
        (x + v * t + a * t * t / 2.0, v + a * t)
    }
}

fn run_substeps(seg0: Segment, total: f64, n: usize, integrator: Integrator) -> (f64, f64) {
    let h = total / n as f64;
    let mut seg = seg0;
    for _ in 0..n {
        let (x, v) = integrate(&seg, h, integrator);
        seg.x = x;
        seg.v = v;
    }
    (seg.x, seg.v)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn speeds_stay_within_0_and_v(
        seed in 0u64..10_000,
        actions in proptest::collection::vec(0usize..3, 1..30),
        euler in any::<bool>(),
        sim_freq in 1u32..60,
        b_min in 1.0f64..5.0,
        front_brake in any::<bool>(),
        brake_probability in 0.0f64..0.5,
        vehicles in 0usize..8,
    ) {
        let integrator = if euler { Integrator::Euler } else { Integrator::Exact };
        let mut cfg = spec_cfg(integrator, sim_freq, b_min, vehicles);
        cfg.traffic = TrafficConfig { front_brake, brake_probability, ..TrafficConfig::default() };
        let mut env = HighwayEnv::new(cfg).unwrap();
        env.reset(seed);
        for &a in &actions {
            env.step(a).unwrap();
            for c in env.cars() {
                prop_assert!((0.0..=40.0).contains(&c.v), "speed {} outside [0, 40]", c.v);
            }
            let ego = env.cars()[0];
            if a == 0 && !ego.crashed {
                // The braking force of this cycle, drawn from [B_min, B_max].
                prop_assert!(ego.acc <= -b_min && ego.acc >= -5.0, "ego braking {}", ego.acc);
            }
        }
    }

    #[test]
    fn exact_integrator_matches_closed_form(
        x in -100.0f64..100.0,
        v in 0.0f64..40.0,
        a in -8.0f64..8.0,
        total in 0.01f64..5.0,
        n in 1usize..200,
    ) {
        let seg = Segment { x, v, a, v_max: 40.0 };
        let (xn, vn) = run_substeps(seg, total, n, Integrator::Exact);
        let (xc, vc) = closed_form(x, v, a, total, 40.0);
        prop_assert!((xn - xc).abs() <= 1e-9 * (1.0 + xc.abs()), "x {} vs {}", xn, xc);
        prop_assert!((vn - vc).abs() <= 1e-9 * (1.0 + vc.abs()), "v {} vs {}", vn, vc);
    }

    #[test]
    fn euler_converges_to_the_closed_form(
        v in 0.0f64..40.0,
        a in -8.0f64..8.0,
        total in 0.1f64..3.0,
    ) {
        let seg = Segment { x: 0.0, v, a, v_max: 40.0 };
        let (xc, vc) = closed_form(0.0, v, a, total, 40.0);
        let mut prev = f64::INFINITY;
        for n in [1usize, 2, 4, 8, 16, 32, 64, 128, 256, 512] {
            let (xe, ve) = run_substeps(seg, total, n, Integrator::Euler);
            let err = (xe - xc).abs();
            // Euler positions are a left Riemann sum of the exact, monotone speed:
            // |error| <= |v(T) - v(0)| * h.
            let bound = (vc - v).abs() * total / n as f64 + 1e-9;
            prop_assert!(err <= bound, "n={} err={} bound={}", n, err, bound);
            prop_assert!(err <= prev + 1e-9, "n={} error grew: {} > {}", n, err, prev);
            prop_assert!((ve - vc).abs() <= 1e-9 * (1.0 + vc.abs()));
            prev = err;
        }
    }
}

/// Ego at 20 m/s braking at exactly 5 m/s^2 towards a standing car 45 m ahead (bumper gap):
/// it needs 40 m, so the exact physics never crashes; Euler with one sub-step per second
/// covers 20 + 15 + 10 + 5 = 50 m and crashes; 100 sub-steps cover 40.2 m and do not.
#[test]
fn euler_crash_disappears_at_a_finer_step() {
    let crashed = |integrator, sim_freq| {
        let mut cfg = spec_cfg(integrator, sim_freq, 5.0, 1);
        cfg.traffic.front_brake = true;
        let mut env = HighwayEnv::new(cfg).unwrap();
        let mut obs = [0.0; 25];
        obs[0] = 1.0;
        obs[1] = 0.1; // ego at 20 m
        obs[3] = 0.25; // 20 m/s
        obs[5] = 1.0;
        obs[6] = 0.25; // leader 50 m ahead (centre to centre)
        obs[8] = -0.25; // standing
        env.reset_from_observation(0, &obs).unwrap();
        let mut crashed = false;
        for _ in 0..8 {
            crashed |= env.step(0).unwrap().terminated;
        }
        crashed
    };
    assert!(!crashed(Integrator::Exact, 1));
    assert!(!crashed(Integrator::Exact, 100));
    assert!(
        crashed(Integrator::Euler, 1),
        "coarse Euler overshoots the stopping distance"
    );
    assert!(!crashed(Integrator::Euler, 100));
}

#[test]
fn spec_mode_rejects_meta_actions_and_bad_constants() {
    let mut cfg = spec_cfg(Integrator::Exact, 15, 3.0, 4);
    cfg.action = ActionConfig::Meta {
        target_speeds: vec![0.0, 20.0, 40.0],
        lateral: true,
    };
    assert!(HighwayEnv::new(cfg).is_err());
    let mut cfg = spec_cfg(Integrator::Exact, 15, 3.0, 4);
    cfg.physics = Physics::Spec(SpecConfig {
        b_min: 6.0,
        ..SpecConfig::paper(3.0, Integrator::Exact)
    });
    assert!(HighwayEnv::new(cfg).is_err(), "B_min > B_max");
}

#[test]
fn random_cycle_lengths_stay_within_t() {
    let mut cfg = spec_cfg(Integrator::Exact, 10, 3.0, 0);
    cfg.physics = Physics::Spec(SpecConfig {
        random_cycle: true,
        ..SpecConfig::paper(3.0, Integrator::Exact)
    });
    let mut env = HighwayEnv::new(cfg).unwrap();
    env.reset(3);
    let mut distances = Vec::new();
    for _ in 0..20 {
        let x0 = env.cars()[0].x;
        env.step(1).unwrap();
        distances.push(env.cars()[0].x - x0);
    }
    // Idle at 25 m/s: each cycle covers 25 * t with t in (0, 1], and the lengths vary.
    assert!(distances.iter().all(|&d| d > 0.0 && d <= 25.0 + 1e-9));
    assert!(distances.iter().any(|&d| d < 24.0));
}

/// The dL model's guarantee, checked against the spec physics: from any state inside the
/// invariant (drawn directly, exact membership), an ego that always brakes (force drawn
/// from [B_min, B_max] each cycle) never crashes into a front car performing an emergency
/// brake at B_max, with the exact integrator. Euler with one sub-step per second does crash
/// near the invariant's boundary ("Euler crashes"); they (mostly) disappear at 200 sub-steps.
#[test]
fn always_brake_from_the_invariant_is_safe_and_euler_crashes_are_counted() {
    use highway::batch::rollouts_from_observations;
    use highway::invariant::{DirectSampler, DlConstants};
    for b_min in [3.0, 5.0] {
        let mut sampler = DirectSampler::new(11, DlConstants::paper(b_min));
        let starts: Vec<(u64, [f64; 25])> = (0..400).map(|k| (k, sampler.sample())).collect();
        let crashes = |integrator, sim_freq| {
            let mut cfg = spec_cfg(integrator, sim_freq, b_min, 4);
            cfg.traffic.front_brake = true;
            cfg.duration = 20.0;
            let runs = rollouts_from_observations(&cfg, &starts, |_| 0, 20).unwrap();
            runs.iter().filter(|r| r.crashed).count()
        };
        assert_eq!(
            crashes(Integrator::Exact, 15),
            0,
            "B_min {b_min}: exact physics"
        );
        assert_eq!(
            crashes(Integrator::Exact, 1),
            0,
            "B_min {b_min}: exact physics, 1 sub-step"
        );
        let coarse = crashes(Integrator::Euler, 1);
        let fine = crashes(Integrator::Euler, 200);
        eprintln!(
            "B_min {b_min}: Euler crashes at 1 sub-step/s: {coarse}, at 200: {fine} (of 400)"
        );
        assert!(fine <= coarse);
        if b_min == 5.0 {
            // With B_min = B_max the ego brakes exactly at the invariant's worst case, so
            // states near the boundary exist and coarse Euler overshoots into the leader.
            // (With B_min = 3 the drawn force is usually stronger than the worst case.)
            assert!(coarse > 0, "coarse Euler should produce Euler crashes");
            assert!(fine < coarse);
        }
    }
}
