//! Every column of `shared/highway-env/highway_env_trace.csv` (highway-env 1.12.1, seed 42),
//! reproduced from the seed and the logged actions.

mod common;

use common::{cell_f64, read_csv, shared_dir, DiffTracker};
use highway::config::{ActionConfig, EnvConfig, RewardConfig};
use highway::physics::front_of;
use highway::HighwayEnv;

fn config_for(label: &str, sim_freq: u32) -> EnvConfig {
    match label {
        "DiscreteAction(-5,5)" | "DiscreteAction(-5,5) crash-seq" => EnvConfig::probe(sim_freq),
        "ABZ-agents DiscreteMetaAction" => EnvConfig {
            simulation_frequency: sim_freq,
            action: ActionConfig::Meta {
                target_speeds: (0..=8).map(|k| 5.0 * k as f64).collect(),
                lateral: true,
            },
            reward: RewardConfig::abz(),
            ..EnvConfig::highway_fast_v0()
        },
        other => panic!("unknown config label {other:?} in the reference trace"),
    }
}

#[test]
fn reproduces_the_reference_trace_bit_for_bit() {
    let Some(shared) = shared_dir() else {
        eprintln!("SKIP: ../shared is absent, cannot compare with highway_env_trace.csv");
        return;
    };
    let rows = read_csv(&shared.join("highway-env/highway_env_trace.csv"));
    assert_eq!(rows.len(), 66, "the reference trace has 6 traces x 11 rows");
    let mut diffs = DiffTracker::default();
    let mut traces = 0;
    let mut i = 0;
    while i < rows.len() {
        let label = rows[i]["config"].clone();
        let sf: u32 = rows[i]["sim_freq"].parse().unwrap();
        let seed: u64 = rows[i]["seed"].parse().unwrap();
        let mut j = i + 1;
        while j < rows.len() && rows[j]["step"] != "0" {
            j += 1;
        }
        let trace = &rows[i..j];
        let mut env = HighwayEnv::new(config_for(&label, sf)).unwrap();
        env.reset(seed);
        let mut result = None;
        for (k, row) in trace.iter().enumerate() {
            if k > 0 {
                let a: usize = row["action"].parse().unwrap();
                result = Some(env.step(a).unwrap());
            }
            let ctx = format!("{label} {sf} Hz step {k}");
            let cars = env.cars();
            let ego = cars[0];
            let mut chk =
                |col: &str, actual: f64| diffs.check(col, cell_f64(row, col), actual, &ctx);
            chk("time_s", env.time());
            chk("ego_accel_last", ego.acc);
            chk("ego_x", ego.x);
            chk("ego_y", ego.y);
            chk("ego_v", ego.v);
            chk("ego_heading", 0.0);
            let target = match env.config().action {
                ActionConfig::Meta { .. } => ego.target_speed,
                ActionConfig::Discrete { .. } | ActionConfig::Asymmetric { .. } => f64::NAN,
            };
            chk("ego_target_speed", target);
            let front = front_of(cars, 0);
            chk("front_x", front.map_or(f64::NAN, |f| cars[f].x));
            chk("front_v", front.map_or(f64::NAN, |f| cars[f].v));
            chk(
                "gap_bumper",
                front.map_or(f64::NAN, |f| cars[f].x - ego.x - 5.0),
            );
            chk("ego_crashed", ego.crashed as u8 as f64);
            for (n, c) in cars.iter().enumerate().skip(1).take(4) {
                chk(&format!("v{n}_x"), c.x);
                chk(&format!("v{n}_v"), c.v);
                chk(&format!("v{n}_crashed"), c.crashed as u8 as f64);
            }
            let obs = env.last_observation();
            for (q, &o) in obs.iter().enumerate() {
                chk(&format!("obs_{q}"), o as f64);
            }
            if let Some(r) = result {
                chk("reward", r.reward);
                chk("terminated", r.terminated as u8 as f64);
                chk("truncated", r.truncated as u8 as f64);
            }
            let expected_front: Option<usize> = row["front_idx"].parse().ok();
            assert_eq!(front, expected_front, "{ctx}: front vehicle index");
        }
        traces += 1;
        i = j;
    }
    assert_eq!(traces, 6);
    eprintln!(
        "compared {} values, max |diff| = {:e}",
        diffs.compared,
        diffs.max()
    );
    assert!(diffs.max() == 0.0, "not bit-exact:\n{}", diffs.report());
}
