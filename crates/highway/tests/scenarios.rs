//! Worst-case traffic, observation seeding, initial-state samplers, batch determinism and
//! input errors.

use highway::batch::{rollouts, run_episode};
use highway::config::{ActionConfig, EnvConfig, TrafficConfig};
use highway::invariant::{check_observation, rejection_sample, DirectSampler, DlConstants};
use highway::{EnvError, HighwayEnv};

#[test]
fn front_car_brakes_at_5_and_never_below_zero() {
    let mut cfg = EnvConfig::probe(15);
    cfg.traffic.front_brake = true;
    let mut env = HighwayEnv::new(cfg).unwrap();
    env.reset(4);
    let v0 = env.cars()[1].v;
    let mut prev_x = env.cars()[1].x;
    for k in 1..=8 {
        env.step(0).unwrap();
        let c = env.cars()[1];
        let expected = (v0 - 5.0 * k as f64).max(0.0);
        assert!(
            (c.v - expected).abs() < 1e-9,
            "step {k}: {} vs {expected}",
            c.v
        );
        assert!(c.v >= 0.0);
        assert!(c.x >= prev_x, "a braking car never moves backwards");
        prev_x = c.x;
    }
    assert_eq!(env.cars()[1].v, 0.0, "stopped exactly");
    // The cars behind-the-leader IDM logic is untouched: the other cars are not braking.
    assert!(env.cars()[2..].iter().all(|c| !c.braking));
}

#[test]
fn braking_probability_starts_and_keeps_brakes() {
    let run = |p: f64, seed: u64| {
        let mut cfg = EnvConfig::probe(15);
        cfg.traffic = TrafficConfig {
            brake_probability: p,
            ..TrafficConfig::default()
        };
        let mut env = HighwayEnv::new(cfg).unwrap();
        env.reset(seed);
        let mut braking = Vec::new();
        for _ in 0..5 {
            env.step(1).unwrap();
            braking.push(
                env.cars()[1..]
                    .iter()
                    .map(|c| c.braking)
                    .collect::<Vec<_>>(),
            );
        }
        braking
    };
    assert!(run(0.0, 1).iter().flatten().all(|b| !b));
    assert!(run(1.0, 1)[0].iter().all(|&b| b));
    // Persistence: once braking, always braking.
    let mut started_first_round = 0;
    for seed in 0..500 {
        let b = run(0.15, seed);
        for round in 1..b.len() {
            for (now, before) in b[round].iter().zip(&b[round - 1]) {
                assert!(*now || !*before, "seed {seed}: a brake was released");
            }
        }
        started_first_round += b[0].iter().filter(|&&x| x).count();
    }
    // 2000 Bernoulli(0.15) draws: mean 300, sd ~16.
    assert!(
        (230..=370).contains(&started_first_round),
        "{started_first_round}"
    );
}

#[test]
fn observation_seed_places_the_cars() {
    let mut env = HighwayEnv::new(EnvConfig::probe(15)).unwrap();
    let mut obs = [0.0f64; 25];
    obs[0] = 1.0;
    obs[1] = 0.5;
    obs[3] = 0.3125;
    obs[5] = 1.0;
    obs[6] = 0.125;
    obs[8] = -0.0625;
    obs[10] = 1.0;
    obs[11] = 0.25;
    obs[13] = 0.0;
    let out = env.reset_from_observation(9, &obs).unwrap();
    let cars = env.cars();
    assert_eq!(cars.len(), 3);
    assert_eq!((cars[0].x, cars[0].v), (100.0, 25.0));
    assert_eq!((cars[1].x, cars[1].v), (125.0, 20.0));
    assert_eq!((cars[2].x, cars[2].v), (150.0, 25.0));
    // The observation of the seeded scene is the seed itself (up to float32 rounding).
    for (a, b) in out.iter().zip(obs.iter()) {
        assert!((*a as f64 - b).abs() < 1e-6, "{out:?}");
    }
}

#[test]
fn malformed_observation_seeds_are_errors() {
    let mut env = HighwayEnv::new(EnvConfig::probe(15)).unwrap();
    let mut good = [0.0f64; 25];
    good[0] = 1.0;
    good[1] = 0.5;
    for (i, v) in [(3, f64::NAN), (6, 1.5), (5, 0.5), (2, 0.25), (11, 0.3)] {
        let mut o = good;
        o[i] = v;
        match env.reset_from_observation(0, &o) {
            Err(EnvError::BadObservationSeed { index, .. }) => assert_eq!(index, i),
            other => panic!("value {v} at {i}: {other:?}"),
        }
    }
    let mut o = good;
    o[0] = 0.0;
    assert!(
        env.reset_from_observation(0, &o).is_err(),
        "the ego must be present"
    );
}

#[test]
fn step_errors_instead_of_panicking() {
    let mut env = HighwayEnv::new(EnvConfig::probe(15)).unwrap();
    assert_eq!(env.step(0), Err(EnvError::NotReset));
    env.reset(0);
    assert_eq!(
        env.step(3),
        Err(EnvError::ActionOutOfRange { action: 3, n: 3 })
    );
    let mut cfg = EnvConfig::probe(15);
    cfg.lanes_count = 4;
    assert!(matches!(HighwayEnv::new(cfg), Err(EnvError::Config(_))));
    let mut cfg = EnvConfig::probe(15);
    cfg.action = ActionConfig::Meta {
        target_speeds: vec![10.0, 10.0],
        lateral: false,
    };
    assert!(HighwayEnv::new(cfg).is_err());
    let mut cfg = EnvConfig::probe(15);
    cfg.vehicles_density = f64::NAN;
    assert!(HighwayEnv::new(cfg).is_err());
}

#[test]
fn rollouts_do_not_depend_on_the_thread_count() {
    let cfg = EnvConfig {
        vehicles_count: 10,
        ..EnvConfig::probe(15)
    };
    let seeds: Vec<u64> = (0..64).collect();
    // A deterministic policy of the observation: brake when the leader is close.
    let policy = |obs: &highway::Observation| if obs[5] == 1.0 && obs[6] < 0.15 { 0 } else { 2 };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| rollouts(&cfg, &seeds, policy, 40).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(4));
    assert_eq!(one, run(3));
    // And each equals a sequential run.
    let mut env = HighwayEnv::new(cfg.clone()).unwrap();
    for (s, summary) in seeds.iter().zip(&one) {
        assert_eq!(&run_episode(&mut env, *s, &policy, 40).unwrap(), summary);
    }
    assert!(one.iter().any(|s| s.crashed) || one.iter().all(|s| s.truncated));
}

#[test]
fn rejection_sampler_accepts_only_invariant_states_and_needs_low_density() {
    let consts = DlConstants::paper(5.0);
    let cfg = |density: f64| EnvConfig {
        vehicles_density: density,
        action: ActionConfig::Discrete {
            acceleration_range: (-5.0, 5.0),
        },
        ..EnvConfig::highway_fast_v0()
    };
    let (low, low_stats) = rejection_sample(&cfg(0.5), &consts, 0, 40, 20_000).unwrap();
    assert_eq!(low.len(), 40);
    let mut env = HighwayEnv::new(cfg(0.5)).unwrap();
    for s in &low {
        assert_eq!(check_observation(&consts, &s.obs), Ok(()));
        assert_eq!(
            env.reset(s.seed).map(|v| v as f64),
            s.obs,
            "the seed reproduces the scene"
        );
    }
    let (_, high_stats) = rejection_sample(&cfg(1.0), &consts, 0, 40, low_stats.proposals).unwrap();
    let rate = |s: &highway::invariant::SamplerStats| s.accepted as f64 / s.proposals as f64;
    assert!(
        rate(&high_stats) < rate(&low_stats),
        "density 1 accepts less often than 0.5"
    );
}

#[test]
fn direct_samples_replay_as_scenes() {
    let consts = DlConstants::paper(3.0);
    let mut sampler = DirectSampler::new(5, consts);
    let mut env = HighwayEnv::new(EnvConfig::probe(15)).unwrap();
    for k in 0..200 {
        let obs = sampler.sample();
        env.reset_from_observation(k, &obs).unwrap();
        let cars = env.cars();
        assert!(
            highway::invariant::hback(&consts, cars[0].x, cars[0].v, cars[1].x, cars[1].v),
            "placed state {k} leaves Hback"
        );
    }
}

#[test]
fn min_speed_zero_stops_braking_cars_from_reversing() {
    // highway-env's MIN_SPEED is -40, so braking at a standstill reverses; the ABZ'25 artifact's
    // evaluation patches it to 0, a soft floor that the speed undercuts by at most a*dt.
    let run = |min_speed: f64| {
        let mut cfg = EnvConfig::probe(15);
        cfg.min_speed = min_speed;
        let mut env = HighwayEnv::new(cfg).unwrap();
        env.reset(3);
        let mut lowest = f64::INFINITY;
        for _ in 0..12 {
            env.step(0).unwrap();
            lowest = lowest.min(env.cars()[0].v);
        }
        lowest
    };
    assert!(run(-40.0) < -10.0, "stock highway-env reverses");
    let floored = run(0.0);
    assert!((-5.0 / 15.0 - 1e-12..0.0).contains(&floored), "{floored}");
    let mut bad = EnvConfig::probe(15);
    bad.min_speed = 1.0;
    assert!(HighwayEnv::new(bad).is_err());
}
