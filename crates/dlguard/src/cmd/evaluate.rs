//! `dlguard evaluate`: the paper's Table 1 on this project's simulator.

use super::{load_model, CmdResult, Failure};
use shield::{
    evaluate_from, initial_states, ActionMonitor, Controller, EvalConfig, EvalEnv,
    MonitorConstants, QPolicy, Sampler,
};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EnvArg {
    /// IDM traffic (highway-env's default); the ego brakes at -5.
    Idm,
    /// The artifact's braking traffic: every other car brakes at -5 m/s² from reset (down to
    /// 1 m/s), the ego's brake is -Bmin (the paper's "frontBrake" rows).
    Braking,
    /// The artifact's weak ego brake: IDM traffic, the ego's actions -3 / 0 / +5.
    WeakBrake,
    /// Only the car ahead brakes (never below 0); the ego's brake is -Bmin.
    FrontBrake,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SamplerArg {
    /// The artifact's Table 1 set-up: scenes of the braking environment kept under the relaxed
    /// invariant with increasing speeds, seeded into every environment as observations.
    Artifact,
    /// The artifact's states replayed as whole braking-traffic scenes (with --env braking
    /// only): what observation seeding changes.
    ArtifactScenes,
    /// Scenes of the evaluated environment inside the exact NCubeV precondition, replayed from
    /// their seeds.
    Scenes,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    /// The network alone.
    Nn,
    /// VeriPhy-style: the monitor checks the network's action and falls back to braking.
    Monitor,
    /// JSC shield: the best-ranked action the monitor accepts.
    Shield,
}

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard evaluate --net ../shared/abz25/nets/highspeed-rew-1-adjusted.onnx --env front-brake --controller shield\n  dlguard evaluate --net NET.onnx --table --json\n\nThe monitor and shield are synthesised by ModelPlex from the model's NNctrl (entry\n\"ABZ/NN controller step\"), not written by hand."
)]
pub struct Args {
    /// The network (ONNX, 25 inputs, 3 Q-values: brake, idle, accelerate).
    #[arg(long)]
    pub net: PathBuf,
    /// The traffic the ego car meets.
    #[arg(long, value_enum, default_value = "idm")]
    pub env: EnvArg,
    /// How the initial states are drawn.
    #[arg(long, value_enum, default_value = "artifact")]
    pub sampler: SamplerArg,
    /// Who picks the ego car's action.
    #[arg(long, value_enum, default_value = "nn")]
    pub controller: ControllerArg,
    /// All three controllers in IDM and braking traffic (the whole Table 1).
    #[arg(long)]
    pub table: bool,
    /// Episodes per row (the paper: 1000), each from a sampled initial state inside the
    /// invariant.
    #[arg(long, default_value_t = 1000)]
    pub episodes: usize,
    /// Simulation frequency in Hz (highway-env's default 15; the policy runs at 1 Hz).
    #[arg(long, default_value_t = 15)]
    pub sim_freq: u32,
    /// The dL constant Bmin the monitor, shield and initial-state invariant assume.
    #[arg(long, default_value_t = 5.0)]
    pub bmin: f64,
    /// Speed bounds of the shield's invariant check, `[0, 40]` in the model; the paper relaxes
    /// them because the simulator's soft speed clip overshoots both ends (default -0.5,40.5).
    #[arg(long, value_delimiter = ',', num_args = 2, default_values_t = [-0.5, 40.5])]
    pub invariant_speeds: Vec<f64>,
    /// Monitor and shield with the margin that covers the simulator's Euler integration at
    /// --sim-freq (shifted positions, car length L + δ; models/highway/euler-margin.kyx): their
    /// guarantee then holds for the frames the simulator runs, not only for the continuous
    /// plant. The initial states are the same as without it.
    #[arg(long)]
    pub euler_margin: bool,
    /// First reset seed of the initial-state sampler.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The model (default: the bundled models/highway/abz25.kyx).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Draw the rows as bar charts (reward ± std, crash rate) into DIR/table1.png and .svg.
    #[arg(long, value_name = "DIR")]
    pub figures: Option<PathBuf>,
    /// Print machine-readable JSON instead of the table: one object, or with --table
    /// `{"runs": [one object per row], "sampling_s", "time_s"}` (docs/json.md).
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> CmdResult {
    if !(args.bmin.is_finite() && args.bmin > 0.0 && args.bmin <= 5.0) {
        return Err(Failure::input(format!(
            "error: --bmin must be in (0, 5] (Bmin <= Bmax = 5), got {}",
            args.bmin
        )));
    }
    if args.episodes == 0 {
        return Err(Failure::input("error: --episodes must be positive"));
    }
    let (lo, hi) = (args.invariant_speeds[0], args.invariant_speeds[1]);
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(Failure::input(format!(
            "error: --invariant-speeds {lo},{hi}: need finite bounds with lo <= hi (an empty speed interval would make the shield's invariant check reject every state, so it would never intervene)"
        )));
    }
    let archive = load_model(args.model.as_deref())?;
    let entry = super::nn_controller_entry(&archive)?;
    let monitor = ActionMonitor::from_entry(
        entry,
        MonitorConstants::paper(args.bmin),
        (args.invariant_speeds[0], args.invariant_speeds[1]),
    )
    .map_err(|e| Failure::input(format!("error: {e}")))?;
    // The controllers' monitor; the initial states are always drawn with the plain one, so that
    // rows with and without the margin start from the same states.
    let control_monitor = if args.euler_margin {
        ActionMonitor::from_entry_euler(
            entry,
            MonitorConstants::paper(args.bmin),
            (args.invariant_speeds[0], args.invariant_speeds[1]),
            args.sim_freq,
        )
        .map_err(|e| Failure::input(format!("error: {e}")))?
    } else {
        monitor.clone()
    };
    let net = nn::onnx::load(&args.net)
        .map_err(|e| Failure::input(format!("error: {}: {e}", args.net.display())))?;
    let policy = QPolicy::new(net).map_err(|e| Failure::input(format!("error: {e}")))?;
    let mut runs = Vec::new();
    let envs = if args.table {
        vec![EnvArg::Idm, EnvArg::Braking]
    } else {
        vec![args.env]
    };
    let controllers = if args.table {
        vec![
            ControllerArg::Nn,
            ControllerArg::Monitor,
            ControllerArg::Shield,
        ]
    } else {
        vec![args.controller]
    };
    let started = std::time::Instant::now();
    // Initial states by (sampler, scene generator): the artifact's serve every environment,
    // scenes are the evaluated environment's own.
    let mut inits: Vec<(Option<EnvArg>, shield::InitialStates)> = Vec::new();
    let mut sampling_s = 0.0;
    for &e in &envs {
        for &c in &controllers {
            let cfg = EvalConfig {
                env: match e {
                    EnvArg::Idm => EvalEnv::Idm,
                    EnvArg::Braking => EvalEnv::Braking,
                    EnvArg::WeakBrake => EvalEnv::WeakBrake,
                    EnvArg::FrontBrake => EvalEnv::FrontBrake,
                },
                sampler: match args.sampler {
                    SamplerArg::Artifact => Sampler::Artifact,
                    SamplerArg::ArtifactScenes => Sampler::ArtifactScenes,
                    SamplerArg::Scenes => Sampler::Scenes,
                },
                controller: match c {
                    ControllerArg::Nn => Controller::Nn,
                    ControllerArg::Monitor => Controller::Monitor,
                    ControllerArg::Shield => Controller::Shield,
                },
                episodes: args.episodes,
                sim_freq: args.sim_freq,
                seed: args.seed,
                b_min: args.bmin,
            };
            let key = (args.sampler == SamplerArg::Scenes).then_some(e);
            if !inits.iter().any(|(k, _)| *k == key) {
                let i = initial_states(&cfg, &monitor)
                    .map_err(|e| Failure::input(format!("error: {e}")))?;
                sampling_s += i.time_s;
                inits.push((key, i));
            }
            let states = &inits
                .iter()
                .find(|(k, _)| *k == key)
                .expect("sampled above")
                .1;
            let r = evaluate_from(&policy, &control_monitor, &cfg, states)
                .map_err(|e| Failure::input(format!("error: {e}")))?;
            runs.push((cfg, r));
        }
    }
    if let Some(dir) = &args.figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::input(format!("error: cannot create {}: {e}", dir.display())))?;
        let rows: Vec<_> = runs.iter().map(|(c, r)| (c.env, c.controller, r)).collect();
        let figs = shield::evaluate::table_figures(&rows);
        figures::save_stacked(&figs, dir, "table1")
            .map_err(|e| Failure::input(format!("error: {e}")))?;
    }
    if args.json {
        let v: Vec<serde_json::Value> = runs
            .iter()
            .map(|(c, r)| {
                let mut j = serde_json::to_value(r).expect("json");
                j["env"] = serde_json::to_value(c.env).expect("json");
                j["controller"] = serde_json::to_value(c.controller).expect("json");
                j["sampler"] = serde_json::to_value(c.sampler).expect("json");
                j["euler_margin"] = serde_json::json!(args.euler_margin);
                j
            })
            .collect();
        let total = started.elapsed().as_secs_f64();
        let out = if args.table {
            serde_json::json!({ "runs": v, "sampling_s": sampling_s, "time_s": total })
        } else {
            let mut one = v.into_iter().next().expect("one run");
            one["time_s"] = serde_json::json!(total);
            one
        };
        println!("{}", serde_json::to_string_pretty(&out).expect("json"));
    } else {
        println!(
            "{:<12} {:<8} {:>16} {:>8} {:>22} {:>13} {:>7}",
            "env", "control", "reward", "crashes", "actions (b/i/a)", "interventions", "time"
        );
        for (c, r) in &runs {
            println!(
                "{:<12} {:<8} {:>9.2} ± {:<4.2} {:>7.1}% {:>22} {:>13} {:>6.2}s",
                format!("{:?}", c.env),
                format!("{:?}", c.controller),
                r.reward_mean,
                r.reward_std,
                100.0 * r.crash_rate,
                format!("{}/{}/{}", r.actions[0], r.actions[1], r.actions[2]),
                r.interventions,
                r.time_s
            );
        }
        println!(
            "total {:.2}s (initial-state sampling {:.2}s)",
            started.elapsed().as_secs_f64(),
            sampling_s
        );
    }
    Ok(0)
}
