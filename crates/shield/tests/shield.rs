//! The run-time monitor and shield, checked against independent formulations and in closed loop.

use highway::invariant::{DirectSampler, DlConstants};
use logic::eval::eval_formula_exact;
use logic::Rational;
use nn::{Layer, Network};
use shield::{
    evaluate, ActionMonitor, Controller, EvalConfig, EvalEnv, MonitorConstants, PhysicalState,
    QPolicy,
};
use std::collections::BTreeMap;

fn model_entry() -> logic::Entry {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/highway/abz25.kyx"
    );
    let src = std::fs::read_to_string(path).unwrap();
    let a = logic::parse_archive(path, &src).unwrap();
    a.entries
        .into_iter()
        .find(|e| e.name == "ABZ/NN controller step")
        .unwrap()
}

fn monitor(b_min: f64) -> ActionMonitor {
    ActionMonitor::from_entry(&model_entry(), MonitorConstants::paper(b_min), (0.0, 40.0)).unwrap()
}

/// The artifact's hand-written shield conditions (research notes, §11), as an independent
/// reference: idle iff xf + vf²/(2Bmin) + T vf + L < xl + vl²/(2Bmax); accelerate iff
/// xf + vf²/(2Bmin) + (Amax/Bmin + 1)(Amax T²/2 + T vf) + L < xl + vl²/(2Bmax).
fn reference(action: usize, b_min: f64) -> logic::Formula {
    let b = b_min;
    let text = match action {
        0 => "xf <= xl".to_string(),
        1 => format!("xf + vf^2/(2*{b}) + 1*vf + 5 < xl + vl^2/(2*5)"),
        _ => format!("xf + vf^2/(2*{b}) + (5/{b} + 1)*(5/2*1^2 + 1*vf) + 5 < xl + vl^2/(2*5)"),
    };
    logic::parse_formula(&text).unwrap()
}

fn obs32(o: &[f64; 25]) -> [f32; 25] {
    o.map(|v| v as f32)
}

fn exact_state(o: &[f32; 25]) -> BTreeMap<String, Rational> {
    let q = |v: f32| Rational::from_float(v as f64).unwrap();
    let c = |n: i64| Rational::from_integer(n.into());
    [
        ("xf", c(200) * q(o[1])),
        ("vf", c(80) * q(o[3])),
        ("xl", c(200) * (q(o[6]) + q(o[1]))),
        ("vl", c(80) * (q(o[8]) + q(o[3]))),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

#[test]
fn monitor_agrees_with_the_artifacts_shield_inside_the_invariant() {
    for b_min in [3.0, 5.0] {
        let m = monitor(b_min);
        let mut sampler = DirectSampler::new(7, DlConstants::paper(b_min));
        let (mut allowed, mut total) = ([0usize; 3], 0);
        for _ in 0..3000 {
            let o = obs32(&sampler.sample());
            let s = PhysicalState::from_observation(&o).unwrap();
            let exact = exact_state(&o);
            total += 1;
            for (a, count) in allowed.iter_mut().enumerate() {
                let mine = m.allows(a, &s);
                let theirs = eval_formula_exact(&reference(a, b_min), &exact).unwrap();
                // Soundness: never allowed where the exact condition fails.
                assert!(
                    !mine || theirs,
                    "action {a} allowed but unsafe at {exact:?}"
                );
                // Precision: the interval evaluation may only be undecided right at the boundary.
                if theirs && !mine {
                    let m_exact = eval_formula_exact(&m.allowed[a], &exact).unwrap();
                    assert!(
                        m_exact,
                        "monitor and reference disagree at {exact:?} for {a}"
                    );
                }
                *count += usize::from(mine);
            }
            assert!(
                m.inside_invariant(&s),
                "sampled state outside the invariant"
            );
        }
        // Brake is always allowed inside the invariant; idle and accelerate only sometimes.
        assert_eq!(allowed[0], total);
        assert!(allowed[1] > 0 && allowed[1] < total, "{allowed:?}");
        assert!(allowed[2] > 0 && allowed[2] < allowed[1], "{allowed:?}");
    }
}

/// A 25-3 network with constant Q-values (zero weights).
fn constant_net(q: [f64; 3]) -> QPolicy {
    let l = Layer::from_f64(25, 3, vec![0.0; 75], q.to_vec(), false).unwrap();
    QPolicy::new(Network::new(vec![l]).unwrap()).unwrap()
}

fn run(policy: &QPolicy, env: EvalEnv, controller: Controller) -> shield::EvalReport {
    run_at(policy, env, controller, 15)
}

fn run_at(
    policy: &QPolicy,
    env: EvalEnv,
    controller: Controller,
    sim_freq: u32,
) -> shield::EvalReport {
    let cfg = EvalConfig {
        env,
        sampler: shield::Sampler::Scenes,
        controller,
        episodes: 60,
        sim_freq,
        seed: 0,
        b_min: 5.0,
    };
    evaluate(policy, &monitor(5.0), &cfg).unwrap()
}

#[test]
fn always_accelerating_crashes_unless_monitored() {
    // At 100 Hz the simulator is close to the continuous dL model; at 15 Hz Euler integration and
    // the simulator's look-ahead collision test (gap < L + dv/f) produce a few "Euler crashes",
    // as the paper observed.
    let gas = constant_net([0.0, 0.5, 1.0]);
    let nn = run_at(&gas, EvalEnv::FrontBrake, Controller::Nn, 100);
    assert!(nn.crashes > 30, "{nn:?}");
    let r = run_at(&gas, EvalEnv::FrontBrake, Controller::Monitor, 100);
    assert_eq!(r.crashes, 0, "{r:?}");
    assert!(r.interventions > 0 && r.actions[2] > 0, "{r:?}");
    let coarse = run(&gas, EvalEnv::FrontBrake, Controller::Monitor);
    assert!(coarse.crashes < nn.crashes / 10, "{coarse:?}");
}

#[test]
fn the_shield_prefers_the_second_best_safe_action_the_monitor_brakes() {
    // Accelerate first, idle second: where accelerating is unsafe but idling is safe, the
    // shield idles while the VeriPhy monitor falls back to braking.
    let gas = constant_net([0.0, 0.5, 1.0]);
    let m = run(&gas, EvalEnv::Idm, Controller::Monitor);
    let s = run(&gas, EvalEnv::Idm, Controller::Shield);
    assert_eq!(m.actions[1], 0, "{m:?}");
    assert!(s.actions[1] > 0, "{s:?}");
    assert!(s.reward_mean >= m.reward_mean - 1e-9, "{s:?} vs {m:?}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let gas = constant_net([0.0, 0.5, 1.0]);
    let a = run(&gas, EvalEnv::FrontBrake, Controller::Shield);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool.install(|| run(&gas, EvalEnv::FrontBrake, Controller::Shield));
    assert_eq!(
        (a.reward_mean, a.crashes, a.actions, a.interventions),
        (b.reward_mean, b.crashes, b.actions, b.interventions)
    );
}

/// The artifact's Table 1 sampler (issue 16): every state is inside the monitor's relaxed
/// invariant with increasing relative speeds, sampled from braking-traffic scenes, and seeding a
/// state into an environment reproduces its observation exactly (scene → observation → seeded
/// scene → the same observation), in every environment.
#[test]
fn artifact_initial_states_round_trip_through_observation_seeding() {
    let relaxed =
        ActionMonitor::from_entry(&model_entry(), MonitorConstants::paper(5.0), (-0.5, 40.5))
            .unwrap();
    let cfg = EvalConfig {
        env: EvalEnv::Idm,
        sampler: shield::Sampler::Artifact,
        controller: Controller::Nn,
        episodes: 200,
        sim_freq: 15,
        seed: 0,
        b_min: 5.0,
    };
    let init = shield::initial_states(&cfg, &relaxed).unwrap();
    assert_eq!(init.states.len(), 200);
    assert!(init.scenes >= 200);
    for env in [
        EvalEnv::Idm,
        EvalEnv::Braking,
        EvalEnv::WeakBrake,
        EvalEnv::FrontBrake,
    ] {
        let ecfg = shield::evaluate::env_config(&EvalConfig { env, ..cfg.clone() }).unwrap();
        let mut sim = highway::HighwayEnv::new(ecfg).unwrap();
        for s in &init.states {
            let o: [f32; 25] = s.obs.map(|v| v as f32);
            let st = PhysicalState::from_observation(&o).unwrap();
            assert!(relaxed.inside_invariant(&st), "seed {}", s.seed);
            assert!(
                o[8] < o[13] && o[13] < o[18] && o[18] < o[23],
                "seed {}",
                s.seed
            );
            let seeded = sim.reset_from_observation(s.seed, &s.obs).unwrap();
            assert_eq!(
                seeded, o,
                "{env:?}, seed {}: seeding changed the observation",
                s.seed
            );
        }
    }
    // The sampler draws from braking-traffic scenes: the first accepted scene, reset in the
    // braking environment, shows that observation.
    let braking = shield::evaluate::env_config(&EvalConfig {
        env: EvalEnv::Braking,
        ..cfg.clone()
    })
    .unwrap();
    let mut sim = highway::HighwayEnv::new(braking).unwrap();
    let first = &init.states[0];
    assert_eq!(sim.reset(first.seed).map(f64::from), first.obs);
    // Replaying the artifact's states as whole scenes only makes sense in braking traffic.
    let idm_scenes = EvalConfig {
        sampler: shield::Sampler::ArtifactScenes,
        ..cfg.clone()
    };
    assert!(shield::initial_states(&idm_scenes, &relaxed).is_err());
    let braking_scenes = EvalConfig {
        env: EvalEnv::Braking,
        ..idm_scenes
    };
    let again = shield::initial_states(&braking_scenes, &relaxed).unwrap();
    let seeds = |i: &shield::InitialStates| i.states.iter().map(|s| s.seed).collect::<Vec<_>>();
    assert_eq!(
        seeds(&again),
        seeds(&init),
        "the same states, however they are replayed"
    );
}

/// In braking traffic (every other car at -5 m/s² from reset) a network that always
/// accelerates crashes in nearly every episode; monitored, it does not.
#[test]
fn braking_traffic_crashes_the_accelerator_unless_monitored() {
    let gas = constant_net([0.0, 0.5, 1.0]);
    let cfg = |controller| EvalConfig {
        env: EvalEnv::Braking,
        sampler: shield::Sampler::Artifact,
        controller,
        episodes: 100,
        sim_freq: 15,
        seed: 0,
        b_min: 5.0,
    };
    let relaxed =
        ActionMonitor::from_entry(&model_entry(), MonitorConstants::paper(5.0), (-0.5, 40.5))
            .unwrap();
    let nn = evaluate(&gas, &relaxed, &cfg(Controller::Nn)).unwrap();
    assert!(nn.crash_rate > 0.9, "{nn:?}");
    let m = evaluate(&gas, &relaxed, &cfg(Controller::Monitor)).unwrap();
    assert!(m.crashes < nn.crashes, "{m:?}");
}

fn euler_monitor(sim_freq: u32) -> ActionMonitor {
    ActionMonitor::from_entry_euler(
        &model_entry(),
        MonitorConstants::paper(5.0),
        (-0.5, 40.5),
        sim_freq,
    )
    .unwrap()
}

#[test]
fn euler_margin_is_the_exact_lemma_value() {
    // d = dt/2 (vhi - vlo) + Bmax dt²/2 at 15 Hz, speeds [-0.5, 40.5]: 41/30 + 1/90 = 62/45.
    let m = shield::EulerMargin::new(15, (-0.5, 40.5), 5.0).unwrap();
    assert_eq!(m.delta, Rational::new(62.into(), 45.into()));
    // Finer integration, smaller margin.
    let fine = shield::EulerMargin::new(1000, (-0.5, 40.5), 5.0).unwrap();
    assert!(fine.delta < m.delta);
    assert!(shield::EulerMargin::new(0, (-0.5, 40.5), 5.0).is_err());
}

/// The Euler monitor reads an enclosure of the simulator's own shifted state: for every step of
/// random episodes, the observed car's shifted gap `(xl + dt/2·vl) - (xf + dt/2·vf)` and both
/// speeds (exact, from the simulator's f64 state) lie in the monitor's intervals. (The ego's own
/// position is clipped in the observation once it passes 200 m; the model is
/// translation-invariant, so only the gap matters.)
#[test]
fn euler_observation_encloses_the_simulators_shifted_state() {
    let m = euler_monitor(15);
    let cfg = shield::evaluate::env_config(&EvalConfig {
        env: EvalEnv::FrontBrake,
        sampler: shield::Sampler::Scenes,
        controller: Controller::Nn,
        episodes: 1,
        sim_freq: 15,
        seed: 0,
        b_min: 5.0,
    })
    .unwrap();
    let mut env = highway::HighwayEnv::new(cfg).unwrap();
    let half_dt = Rational::new(1.into(), 30.into());
    let q = |x: f64| Rational::from_float(x).unwrap();
    let shifted = |c: &highway::physics::Car| q(c.x) + &half_dt * q(c.v);
    let mut checked = 0;
    for seed in 0..200u64 {
        let mut obs = env.reset(seed);
        for step in 0..30 {
            if let Some(s) = m.observe(&obs) {
                let cars = env.cars();
                let gap = s.xl.sub(&s.xf);
                assert!(s.vf.contains(&q(cars[0].v)), "seed {seed} step {step}");
                let ego = shifted(&cars[0]);
                let leader = cars[1..]
                    .iter()
                    .any(|c| gap.contains(&(shifted(c) - &ego)) && s.vl.contains(&q(c.v)));
                assert!(leader, "seed {seed} step {step}: no car at gap {gap:?}");
                checked += 1;
            }
            let r = env.step((seed as usize + step) % 3).unwrap();
            obs = r.obs;
            if r.terminated {
                break;
            }
        }
    }
    assert!(checked > 500, "{checked}");
}

/// Issue 16 §3: the monitor and shield crash in the simulator at 15 Hz when the front car brakes
/// to a stop (Euler crashes); with the margin they do not, at no cost in reward.
#[test]
fn euler_margin_closes_the_simulators_gap() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../nets/first.onnx");
    let policy = QPolicy::new(nn::onnx::load(std::path::Path::new(path)).unwrap()).unwrap();
    let plain =
        ActionMonitor::from_entry(&model_entry(), MonitorConstants::paper(5.0), (-0.5, 40.5))
            .unwrap();
    let euler = euler_monitor(15);
    for controller in [Controller::Monitor, Controller::Shield] {
        let cfg = EvalConfig {
            env: EvalEnv::FrontBrake,
            sampler: shield::Sampler::Artifact,
            controller,
            episodes: 1000,
            sim_freq: 15,
            seed: 0,
            b_min: 5.0,
        };
        let init = shield::initial_states(&cfg, &plain).unwrap();
        let before = shield::evaluate_from(&policy, &plain, &cfg, &init).unwrap();
        let after = shield::evaluate_from(&policy, &euler, &cfg, &init).unwrap();
        assert!(before.crashes > 0, "{controller:?}: {before:?}");
        assert_eq!(after.crashes, 0, "{controller:?}: {after:?}");
        assert!(
            after.reward_mean >= 0.99 * before.reward_mean,
            "{controller:?}: {} vs {}",
            after.reward_mean,
            before.reward_mean
        );
    }
}

/// Between the Euler margin's invariant and the continuous one the Euler shield does not hand
/// the car to an unchecked network: it checks the network's action and brakes otherwise.
#[test]
fn euler_shield_checks_the_network_outside_its_invariant() {
    let gas = constant_net([0.0, 0.5, 1.0]);
    let euler = euler_monitor(15);
    let plain =
        ActionMonitor::from_entry(&model_entry(), MonitorConstants::paper(5.0), (-0.5, 40.5))
            .unwrap();
    // Both cars at 20 m/s, 0.5 m between them: inside the continuous invariant (gap > L), outside
    // the margin's (gap > L + 62/45 needed).
    let mut o = [0.0f32; 25];
    o[0] = 1.0;
    o[1] = 0.5;
    o[3] = 0.25;
    o[5] = 1.0;
    o[6] = 5.5 / 200.0;
    let q = gas.q_values(&o);
    let s = plain.observe(&o).unwrap();
    assert!(plain.inside_invariant(&s));
    assert!(!euler.inside_invariant(&euler.observe(&o).unwrap()));
    let d = Controller::Shield.decide(&q, &o, &euler);
    assert_eq!(d.action, shield::policy::BRAKE, "{d:?}");
    assert!(d.intervened);
    // Far behind the car ahead the network's choice stands.
    o[6] = 150.0 / 200.0;
    let d = Controller::Shield.decide(&q, &o, &euler);
    assert_eq!(d.action, 2, "{d:?}");
}

/// Table 1's bar charts carry the reports' numbers, one bar series per environment and one
/// category per controller.
#[test]
fn table_figures_carry_the_reports() {
    let gas = constant_net([0.0, 0.5, 1.0]);
    let mut rows = Vec::new();
    for env in [EvalEnv::Idm, EvalEnv::Braking] {
        for c in [Controller::Nn, Controller::Monitor] {
            rows.push((env, c, run(&gas, env, c)));
        }
    }
    let refs: Vec<_> = rows.iter().map(|(e, c, r)| (*e, *c, r)).collect();
    let [reward, crash] = shield::evaluate::table_figures(&refs);
    for f in [&reward, &crash] {
        f.check().unwrap();
        assert_eq!(f.categories.len(), 2);
        assert_eq!(f.series.len(), 2);
        assert!(f.has_legend());
    }
    for (k, (_, _, r)) in rows.iter().enumerate() {
        let (env, ctl) = (k / 2, k % 2);
        assert_eq!(reward.series[env].points[ctl].1, r.reward_mean);
        assert_eq!(reward.series[env].err[ctl], r.reward_std);
        assert_eq!(crash.series[env].points[ctl].1, 100.0 * r.crash_rate);
    }
    assert_eq!(reward.series[1].name, "braking traffic");
}
