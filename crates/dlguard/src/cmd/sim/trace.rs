//! `dlguard sim trace`: one episode with a given action sequence, as CSV or JSON rows (the
//! golden traces' format). Not the simulator (`highway::trace`).

use super::{finite, parse_list, MAX_SIM_FREQ};
use crate::cmd::{CmdResult, Failure};
use highway::config::{
    ActionConfig, EnvConfig, Integrator, OtherVehicles, Physics, RewardConfig, SpecConfig,
};
use highway::trace::{csv_header, csv_line, run_trace, trace_from_reset, TraceRow};
use highway::HighwayEnv;
use std::io::Write;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OthersArg {
    /// highway-env's IDM cars (its default `other_vehicles_type`).
    Idm,
    /// The artifact's braking traffic: every other car brakes at -5 m/s² from reset and ignores
    /// IDM (its `BrakingVehicle`, whose `randomize_behavior` draws nothing).
    Braking,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ActionKind {
    /// DiscreteAction, longitudinal only: 0 = brake, 1 = idle, 2 = accelerate.
    Discrete,
    /// DiscreteMetaAction (MDPVehicle with target speeds).
    Meta,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// highway-env 1.12.1, bit for bit.
    HighwayEnv,
    /// The ABZ-spec physics of the dL model.
    Spec,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Csv,
    Json,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RewardPreset {
    /// The ABZ'25 / LS-Lab reward: collision -1, high speed 1, right lane 0, speeds [0, 40].
    Abz,
    /// highway-env's defaults: -1, 0.4, 0.1, speeds [20, 30].
    HighwayEnv,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorArg {
    Exact,
    Euler,
}

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard sim trace --seed 1 --actions 2,2,2,2,2,2\n  dlguard sim trace --config highway-fast-v0 --vehicles 4 --actions 0,1,2 --format json\n  dlguard sim trace --mode spec --b-min 3 --integrator euler --front-brake --actions 1,1,1,1\n  dlguard sim trace --config highway-fast-v0 --density 0.5 --sim-freq 15 --others braking \\\n      --braking-min-speed 1 --min-speed 0 --seed 60 --actions 0,1,2,1\n  dlguard sim trace --config highway-fast-v0 --density 0.5 --sim-freq 15 --ego-brake 3 --actions 0,0,2\n\nCSV columns: step, time_s, action, ego_x, ego_v, ego_crashed, reward, terminated, truncated,\nx and speed of the first four other cars (v1_x, v1_v, ...), and the 25 observation values\n(obs_0 ... obs_24), floats printed as Python's repr (the golden traces' format)."
)]
pub struct TraceArgs {
    /// Environment preset (gymnasium id).
    #[arg(long, default_value = "highway-v0")]
    config: String,
    /// Number of lanes (only 1 is ported).
    #[arg(long, default_value_t = 1)]
    lanes: usize,
    /// Number of other cars (default: the preset's, 50 / 20).
    #[arg(long)]
    vehicles: Option<usize>,
    /// vehicles_density (spacing factor 1/density).
    #[arg(long)]
    density: Option<f64>,
    /// ego_spacing (default: the preset's, 2 / 1.5).
    #[arg(long)]
    ego_spacing: Option<f64>,
    /// Episode duration in seconds (default: the preset's, 40 / 30).
    #[arg(long)]
    duration: Option<f64>,
    /// simulation_frequency in Hz (default: the preset's, 15 / 5).
    #[arg(long)]
    sim_freq: Option<u32>,
    /// policy_frequency in Hz.
    #[arg(long, default_value_t = 1)]
    policy_freq: u32,
    /// Collision checks between other cars (default: on for highway-v0, off for highway-fast-v0).
    #[arg(long)]
    others_collide: Option<bool>,
    /// Action type.
    #[arg(long, value_enum, default_value = "discrete")]
    action: ActionKind,
    /// DiscreteAction acceleration range `lo,hi`.
    #[arg(long, default_value = "-5,5", allow_hyphen_values = true)]
    accel_range: String,
    /// The ABZ'25 artifact's weak ego brake: the three actions are -B, 0 and +5 m/s²
    /// (its AsymmetricDiscreteAction) instead of DiscreteAction's evenly spaced range.
    #[arg(long, value_name = "B", allow_hyphen_values = true)]
    ego_brake: Option<f64>,
    /// Who the other cars are.
    #[arg(long, value_enum, default_value = "idm")]
    others: OthersArg,
    /// `BrakingVehicle.MIN_SPEED` with --others braking, m/s (the class: 0; the artifact's
    /// Table 1 script: 1).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    braking_min_speed: f64,
    /// `Vehicle.MIN_SPEED` of the ego and the IDM cars, m/s (highway-env: -40; the artifact's
    /// evaluation: 0).
    #[arg(long, default_value_t = highway::physics::MIN_SPEED, allow_hyphen_values = true)]
    min_speed: f64,
    /// DiscreteMetaAction target speeds (default 20,25,30).
    #[arg(long)]
    target_speeds: Option<String>,
    /// DiscreteMetaAction action count: 5 (LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER) or 3
    /// (SLOWER, IDLE, FASTER).
    #[arg(long, default_value_t = 5)]
    meta_actions: usize,
    /// Reward weights.
    #[arg(long, value_enum, default_value = "abz")]
    reward: RewardPreset,
    /// Reset seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Comma-separated action indices, one per policy step.
    #[arg(long, default_value = "")]
    actions: String,
    /// Physics.
    #[arg(long, value_enum, default_value = "highway-env")]
    mode: Mode,
    /// The first other car performs an emergency brake (-5 m/s^2, never below 0 m/s).
    #[arg(long)]
    front_brake: bool,
    /// Per control round, each other car starts (and keeps) an emergency brake with this probability.
    #[arg(long, default_value_t = 0.0)]
    brake_probability: f64,
    /// Spec mode: B_min (ego braking force drawn per cycle from [B_min, B_max]).
    #[arg(long, default_value_t = 3.0)]
    b_min: f64,
    /// Spec mode: B_max.
    #[arg(long, default_value_t = 5.0)]
    b_max: f64,
    /// Spec mode: integrator (sub-steps per control cycle = sim-freq / policy-freq).
    #[arg(long, value_enum, default_value = "exact")]
    integrator: IntegratorArg,
    /// Spec mode: control-cycle length drawn from (0, T] per cycle (reaction time up to T).
    #[arg(long)]
    random_cycle: bool,
    /// Place the scene from a 25-value normalised observation (comma-separated) instead of
    /// the seeded highway-env scene; the seed then only drives the IDM exponents.
    #[arg(long, allow_hyphen_values = true)]
    obs_seed: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    format: Format,
}

fn build_config(a: &TraceArgs) -> Result<EnvConfig, Failure> {
    let mut cfg = EnvConfig::preset(&a.config).ok_or_else(|| {
        Failure::input(format!(
            "error: --config: unknown configuration {:?} (expected highway-v0 or highway-fast-v0)",
            a.config
        ))
    })?;
    if a.lanes != 1 {
        return Err(Failure::input(format!(
            "error: --lanes: only the single-lane highway is ported, got {}",
            a.lanes
        )));
    }
    cfg.lanes_count = a.lanes;
    if let Some(n) = a.vehicles {
        cfg.vehicles_count = n;
    }
    if let Some(d) = a.density {
        cfg.vehicles_density = finite("density", d)?;
    }
    if let Some(s) = a.ego_spacing {
        cfg.ego_spacing = finite("ego-spacing", s)?;
    }
    if let Some(d) = a.duration {
        cfg.duration = finite("duration", d)?;
    }
    if let Some(f) = a.sim_freq {
        // highway-env integrates at 15 Hz by default; 10 kHz is far beyond any use and keeps a
        // trace finite (4294967295 Hz ran forever).
        if !(1..=MAX_SIM_FREQ).contains(&f) {
            return Err(Failure::input(format!(
                "error: --sim-freq {f}: need 1 to {MAX_SIM_FREQ} steps per second"
            )));
        }
        cfg.simulation_frequency = f;
    }
    cfg.policy_frequency = a.policy_freq;
    if let Some(c) = a.others_collide {
        cfg.others_check_collisions = c;
    }
    cfg.action = match a.action {
        ActionKind::Discrete => {
            let r: Vec<f64> = parse_list("accel-range", &a.accel_range)?;
            if r.len() != 2 {
                return Err(Failure::input(format!(
                    "error: --accel-range: expected two numbers lo,hi, got {:?}",
                    a.accel_range
                )));
            }
            let (lo, hi) = (finite("accel-range", r[0])?, finite("accel-range", r[1])?);
            // highway-env's DiscreteAction spreads its actions over [lo, hi]; a reversed or
            // absurdly large range is an input error, not a silent NaN trace.
            let max = highway::config::MAX_ACCELERATION;
            if !(lo < hi && lo.abs() <= max && hi.abs() <= max) {
                return Err(Failure::input(format!(
                    "error: --accel-range {lo},{hi}: need lo < hi within [-{max}, {max}] m/s²"
                )));
            }
            ActionConfig::Discrete {
                acceleration_range: (lo, hi),
            }
        }
        ActionKind::Meta => {
            let speeds = match &a.target_speeds {
                Some(s) => parse_list::<f64>("target-speeds", s)?,
                None => highway::config::DEFAULT_TARGET_SPEEDS.to_vec(),
            };
            let lateral = match a.meta_actions {
                5 => true,
                3 => false,
                n => {
                    return Err(Failure::input(format!(
                        "error: --meta-actions: must be 3 or 5, got {n}"
                    )))
                }
            };
            ActionConfig::Meta {
                target_speeds: speeds,
                lateral,
            }
        }
    };
    if a.target_speeds.is_some() && a.action != ActionKind::Meta {
        return Err(Failure::input("error: --target-speeds needs --action meta"));
    }
    cfg.reward = match a.reward {
        RewardPreset::Abz => RewardConfig::abz(),
        RewardPreset::HighwayEnv => RewardConfig::highway_env_default(),
    };
    if let Some(b) = a.ego_brake {
        let b = finite("ego-brake", b)?;
        if a.action != ActionKind::Discrete {
            return Err(Failure::input("error: --ego-brake needs --action discrete"));
        }
        if !(b > 0.0 && b <= highway::config::MAX_ACCELERATION) {
            return Err(Failure::input(format!(
                "error: --ego-brake {b}: need 0 < B <= {} m/s²",
                highway::config::MAX_ACCELERATION
            )));
        }
        cfg.action = ActionConfig::Asymmetric {
            brake: -b,
            accelerate: 5.0,
        };
    }
    cfg.traffic.others = match a.others {
        OthersArg::Idm => OtherVehicles::Idm,
        OthersArg::Braking => OtherVehicles::Braking,
    };
    cfg.traffic.braking_min_speed = finite("braking-min-speed", a.braking_min_speed)?;
    cfg.min_speed = finite("min-speed", a.min_speed)?;
    cfg.traffic.front_brake = a.front_brake;
    cfg.traffic.brake_probability = finite("brake-probability", a.brake_probability)?;
    if a.mode == Mode::Spec {
        let integrator = match a.integrator {
            IntegratorArg::Exact => Integrator::Exact,
            IntegratorArg::Euler => Integrator::Euler,
        };
        cfg.physics = Physics::Spec(SpecConfig {
            b_min: finite("b-min", a.b_min)?,
            b_max: finite("b-max", a.b_max)?,
            random_cycle: a.random_cycle,
            ..SpecConfig::paper(a.b_min, integrator)
        });
    }
    cfg.validate()
        .map_err(|e| Failure::input(format!("error: {e}")))?;
    Ok(cfg)
}

/// The trace as text (CSV or JSON), or an input error.
fn render_trace(a: &TraceArgs) -> Result<String, Failure> {
    let cfg = build_config(a)?;
    let actions: Vec<usize> = parse_list("actions", &a.actions)?;
    let n_actions = cfg.action.n_actions();
    if let Some((k, bad)) = actions.iter().enumerate().find(|(_, &x)| x >= n_actions) {
        return Err(Failure::input(format!(
            "error: --actions: element {} is {bad}, but this action space has {n_actions} actions (0..{})",
            k + 1,
            n_actions - 1
        )));
    }
    let mut env =
        HighwayEnv::new(cfg.clone()).map_err(|e| Failure::input(format!("error: {e}")))?;
    let rows = match &a.obs_seed {
        None => run_trace(&mut env, a.seed, &actions),
        Some(s) => {
            let vals: Vec<f64> = parse_list("obs-seed", s)?;
            let obs: [f64; 25] = vals.try_into().map_err(|v: Vec<f64>| {
                Failure::input(format!(
                    "error: --obs-seed: {}",
                    highway::EnvError::ObservationSeedLength(v.len())
                ))
            })?;
            let first = env
                .reset_from_observation(a.seed, &obs)
                .map_err(|e| Failure::input(format!("error: --obs-seed: {e}")))?;
            trace_from_reset(&mut env, first, &actions)
        }
    }
    .map_err(|e| Failure::input(format!("error: {e}")))?;
    let text = match a.format {
        Format::Csv => {
            let mut s = csv_header();
            s.push('\n');
            for r in &rows {
                s.push_str(&csv_line(r));
                s.push('\n');
            }
            s
        }
        Format::Json => {
            let json_rows: Vec<serde_json::Value> = rows.iter().map(row_json).collect();
            let doc = serde_json::json!({ "config": cfg, "seed": a.seed, "rows": json_rows });
            let mut s = serde_json::to_string_pretty(&doc)
                .map_err(|e| Failure::input(format!("error: {e}")))?;
            s.push('\n');
            s
        }
    };
    Ok(text)
}

pub(super) fn trace(a: TraceArgs) -> CmdResult {
    let text = render_trace(&a)?;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .map_err(|e| Failure::input(format!("error: writing the trace: {e}")))?;
    Ok(0)
}

/// A trace row as a JSON object with the CSV column names (missing values are null).
fn row_json(r: &TraceRow) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    let f = |x: f64| {
        serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number)
    };
    m.insert("step".into(), r.step.into());
    m.insert("time_s".into(), f(r.time_s));
    m.insert(
        "action".into(),
        r.action.map_or(serde_json::Value::Null, Into::into),
    );
    m.insert("ego_x".into(), f(r.ego_x));
    m.insert("ego_v".into(), f(r.ego_v));
    m.insert("ego_crashed".into(), r.ego_crashed.into());
    m.insert("reward".into(), r.reward.map_or(serde_json::Value::Null, f));
    m.insert(
        "terminated".into(),
        r.terminated.map_or(serde_json::Value::Null, Into::into),
    );
    m.insert(
        "truncated".into(),
        r.truncated.map_or(serde_json::Value::Null, Into::into),
    );
    for (i, o) in r.others.iter().enumerate() {
        m.insert(
            format!("v{}_x", i + 1),
            o.map_or(serde_json::Value::Null, |(x, _)| f(x)),
        );
        m.insert(
            format!("v{}_v", i + 1),
            o.map_or(serde_json::Value::Null, |(_, v)| f(v)),
        );
    }
    for (k, &v) in r.obs.iter().enumerate() {
        m.insert(format!("obs_{k}"), f(v as f64));
    }
    serde_json::Value::Object(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::sim::SimCommand;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(subcommand)]
        cmd: SimCommand,
    }

    fn trace_args(args: &[&str]) -> TraceArgs {
        let mut argv = vec!["dlguard-sim", "trace"];
        argv.extend_from_slice(args);
        match Cli::try_parse_from(argv).expect("arguments parse") {
            Cli {
                cmd: SimCommand::Trace(t),
            } => t,
            _ => unreachable!(),
        }
    }

    fn golden(name: &str) -> String {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../highway/tests/data")
            .join(name);
        std::fs::read_to_string(p).expect("golden trace")
    }

    /// The actions of a golden trace (its `action` column after the reset row).
    fn golden_actions(csv: &str) -> String {
        csv.lines()
            .skip(2)
            .map(|l| l.split(',').nth(2).unwrap())
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The artifact's environments through the command line, against real highway-env with the
    /// generator's `BrakingVehicle` and `AsymmetricDiscreteAction`: braking traffic with the
    /// Table 1 minimum speeds, and the weak ego brake.
    #[test]
    fn artifact_environments_equal_their_golden_traces() {
        let fast = [
            "--config",
            "highway-fast-v0",
            "--density",
            "0.5",
            "--sim-freq",
            "15",
        ];
        // Table 1's braking traffic: BrakingVehicle.MIN_SPEED = 1, Vehicle.MIN_SPEED = 0.
        let table1_braking: &[&str] = &[
            "--others",
            "braking",
            "--braking-min-speed",
            "1",
            "--min-speed",
            "0",
        ];
        for (file, extra, seed) in [
            ("braking_traffic_table1_seed0.csv", table1_braking, "60"),
            ("braking_traffic_crash.csv", table1_braking, "63"),
            (
                "braking_traffic_class_defaults.csv",
                &["--others", "braking"][..],
                "62",
            ),
            (
                "weak_ego_brake.csv",
                &["--ego-brake", "3", "--min-speed", "0"][..],
                "64",
            ),
        ] {
            let theirs = golden(file);
            let actions = golden_actions(&theirs);
            let mut args: Vec<&str> = fast.to_vec();
            args.extend_from_slice(extra);
            args.extend_from_slice(&["--seed", seed, "--actions", &actions]);
            let a = trace_args(&args);
            assert_eq!(render_trace(&a).unwrap(), theirs, "{file}");
        }
        // --ego-brake is DiscreteAction's alternative, not meta's.
        let a = trace_args(&["--action", "meta", "--ego-brake", "3", "--actions", "1"]);
        assert_eq!(render_trace(&a).unwrap_err().code, 2);
        let a = trace_args(&["--ego-brake", "-3", "--actions", "1"]);
        assert_eq!(render_trace(&a).unwrap_err().code, 2);
        let a = trace_args(&[
            "--others",
            "braking",
            "--braking-min-speed",
            "99",
            "--actions",
            "1",
        ]);
        assert_eq!(render_trace(&a).unwrap_err().code, 2);
    }

    #[test]
    fn csv_equals_the_highway_env_golden_trace() {
        // tools/highway_env_traces.py case `crash_always_accelerate` (seed 1, twelve 2s).
        let a = trace_args(&[
            "--config",
            "highway-v0",
            "--lanes",
            "1",
            "--vehicles",
            "4",
            "--sim-freq",
            "15",
            "--policy-freq",
            "1",
            "--action",
            "discrete",
            "--seed",
            "1",
            "--actions",
            "2,2,2,2,2,2,2,2,2,2,2,2",
            "--format",
            "csv",
        ]);
        assert_eq!(
            render_trace(&a).unwrap(),
            golden("crash_always_accelerate.csv")
        );
        // `meta3_default_speeds`: 3-action meta, default target speeds, highway-env reward.
        let actions = "1,0,0,1,0,0,1,1,2,1,2,2,0,0,0,2,1,2,2,1";
        let a = trace_args(&[
            "--vehicles",
            "10",
            "--action",
            "meta",
            "--meta-actions",
            "3",
            "--reward",
            "highway-env",
            "--seed",
            "30",
            "--actions",
            actions,
        ]);
        let ours = render_trace(&a).unwrap();
        let theirs = golden("meta3_default_speeds.csv");
        let golden_actions: Vec<&str> = theirs
            .lines()
            .skip(2)
            .map(|l| l.split(',').nth(2).unwrap())
            .collect();
        if golden_actions.join(",") == actions {
            assert_eq!(ours, theirs);
        } else {
            panic!(
                "update the action list of this test: golden actions are {}",
                golden_actions.join(",")
            );
        }
    }

    #[test]
    fn json_rows_have_the_csv_columns() {
        let a = trace_args(&[
            "--vehicles",
            "2",
            "--seed",
            "3",
            "--actions",
            "0,1,2",
            "--format",
            "json",
        ]);
        let doc: serde_json::Value = serde_json::from_str(&render_trace(&a).unwrap()).unwrap();
        let rows = doc["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 4);
        for col in csv_header().split(',') {
            assert!(rows[1].get(col).is_some(), "column {col}");
        }
        assert!(rows[0]["reward"].is_null());
        assert!(rows[1]["v3_x"].is_null(), "only 2 other cars");
    }

    #[test]
    fn bad_input_is_an_exit_2_error() {
        for args in [
            &["--lanes", "3"][..],
            &["--config", "merge-v0"],
            &["--actions", "0,3"],
            &["--actions", "0,,1"],
            &["--density", "nan"],
            &["--density", "0"],
            &["--sim-freq", "0"],
            &["--action", "meta", "--target-speeds", "30,20"],
            &["--action", "meta", "--meta-actions", "4"],
            &["--target-speeds", "0,40"],
            &["--accel-range", "-5"],
            &["--mode", "spec", "--b-min", "6"],
            &["--mode", "spec", "--action", "meta"],
            &["--obs-seed", "1,0.5"],
            &["--brake-probability", "1.5"],
        ] {
            let err = render_trace(&trace_args(args)).expect_err(&format!("{args:?} must fail"));
            assert_eq!(err.code, 2, "{args:?}");
            assert!(
                err.message.starts_with("error: "),
                "{args:?}: {}",
                err.message
            );
        }
        let mut obs = vec!["0"; 25];
        obs[0] = "1";
        obs[1] = "NaN";
        let joined = obs.join(",");
        let err = render_trace(&trace_args(&["--obs-seed", &joined])).unwrap_err();
        assert!(err.message.contains("row 0, column 1"), "{}", err.message);
    }

    #[test]
    fn spec_mode_and_observation_seed_run() {
        let obs = "1,0.1,0,0.25,0,1,0.25,0,-0.25,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0";
        let a = trace_args(&[
            "--mode",
            "spec",
            "--integrator",
            "euler",
            "--sim-freq",
            "1",
            "--b-min",
            "5",
            "--front-brake",
            "--obs-seed",
            obs,
            "--actions",
            "0,0,0,0,0",
        ]);
        let text = render_trace(&a).unwrap();
        // The coarse Euler crash of the highway crate's tests: the ego ends up crashed.
        let last = text.lines().last().unwrap();
        assert_eq!(last.split(',').nth(5), Some("1"), "{text}");
    }
}
