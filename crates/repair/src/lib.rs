//! Verification-guided training: train (or start from) a Q-network, verify it against a
//! polynomial property over all inputs, turn the counterexample regions into training signal,
//! and repeat until the verifier says `safe` (`dlguard train --verify-loop`).
//!
//! The loop alternates
//! 1. all-regions verification ([`nnv::poly::verify_poly`]) of the current network;
//! 2. labelling: the engine point of every leaf, the exact witness of every certain region,
//!    points near them and points drawn in the input box, each with the actions that are
//!    unsafe there ([`labels`], [`points`]);
//! 3. a repair step ([`margin`]: fine-tune every layer with a hinge and a distillation loss;
//!    [`last_layer`]: an LP that changes only the last layer).
//!
//! It stops when a round's verdict is `safe` and the certified run (exact leaves, certificate
//! recorded) refutes every piece of the relaxed unsafe set in the engine: the certificate then
//! has no open region, and `dlguard-certcheck` can check it. A `safe` whose leaves only the
//! exact polynomial decisions refute is true but not certifiable, so the loop goes on
//! training at those points (and reports `safe-uncertified` if the rounds run out).
//!
//! Nothing here is trusted: training and labelling are `f64`/`f32` heuristics; every verdict
//! the loop reports is the verifier's, on the exact rational meaning of the network's f32
//! weights, and a loop that runs out of rounds reports the last `unsafe` verdict with its
//! regions, never a claim of safety.

pub mod labels;
pub mod last_layer;
pub mod margin;
pub mod plot;
pub mod points;

use highway::rng::Pcg64;
use nnv::poly::{verify_poly, PolyOptions, PolyOutcome, PolyProgress, PolyRegion, PolySpec};
use rl::qnet::QNet;
use rl::{RepairMethod, TrainConfig, VerifyLoopConfig};
use serde::Serialize;
use shield::{evaluate_from, initial_states, ActionMonitor, QPolicy};
use std::sync::Mutex;
use std::time::{Duration, Instant};

#[derive(Debug, thiserror::Error)]
pub enum RepairError {
    #[error(transparent)]
    Train(#[from] rl::TrainError),
    #[error("verification: {0}")]
    Verify(String),
    #[error("repair step: {0}")]
    Step(String),
    #[error("tensor library: {0}")]
    Tensor(#[from] candle_core::Error),
}

/// One round: the verdict on the round's network and what the repair step did after it.
#[derive(Clone, Debug, Serialize)]
pub struct RoundRow {
    pub round: usize,
    pub verdict: String,
    pub certain: u64,
    pub uncertain: u64,
    pub refuted: u64,
    /// Leaves of the engine (pieces of the relaxed unsafe set it could not refute).
    pub leaves: u64,
    pub verify_s: f64,
    /// Training points after the round's additions, and those still violating the margin
    /// after the repair step (NaN-free: 0 before any step).
    pub points: usize,
    pub violated_points: usize,
    pub repair_s: f64,
    /// The round's network, evaluated as training evaluates (periodic evaluation settings).
    pub eval_reward: f64,
    pub eval_crash_rate: f64,
    pub elapsed_s: f64,
}

pub struct LoopOutcome {
    /// `safe` (certified: the final run's certificate has no open region), `unsafe` or
    /// `unknown`: the verifier's verdict on [`LoopOutcome::network`].
    pub verdict: String,
    pub rounds: Vec<RoundRow>,
    pub network: nn::Network,
    /// The last verification: its outcome (with the certificate body when `safe`) and regions.
    pub last: PolyOutcome,
    pub regions: Vec<PolyRegion>,
    /// The training run that produced the starting network (none when started from `init`).
    pub train: Option<rl::TrainOutcome>,
    pub time_s: f64,
}

pub struct LoopInputs<'a> {
    pub cfg: &'a TrainConfig,
    pub loop_cfg: &'a VerifyLoopConfig,
    pub spec: &'a PolySpec,
    pub monitor: &'a ActionMonitor,
    /// The starting network; `None` trains one from scratch with `cfg`.
    pub init: Option<nn::Network>,
    pub progress: bool,
}

/// The verification of one round: all regions, engine leaves refuted in floats
/// (`exact_leaves=false`, the fast setting) unless `certificate`.
pub fn verify_round(
    net: &nn::Network,
    spec: &PolySpec,
    threads: usize,
    timeout: Duration,
    certificate: bool,
) -> Result<(PolyOutcome, Vec<PolyRegion>), RepairError> {
    let opts = PolyOptions {
        threads,
        timeout: Some(timeout),
        settings: nnv::report::default_settings(true, certificate),
        certificate,
        ..PolyOptions::default()
    };
    let regions = Mutex::new(Vec::new());
    let outcome = verify_poly(
        net,
        spec,
        &opts,
        &nnv::simplex::DenseSimplex,
        &PolyProgress::default(),
        &|r: &PolyRegion| regions.lock().expect("lock").push(r.clone()),
    )
    .map_err(|e| RepairError::Verify(e.to_string()))?;
    Ok((outcome, regions.into_inner().expect("lock")))
}

/// The loop's stop: the verifier says `safe` and its engine refuted everything (with
/// `exact_leaves`, a certificate of it has no open region).
pub fn refuted_in_engine(o: &PolyOutcome) -> bool {
    o.verdict == "safe" && o.leaf_regions == 0
}

/// The highway loop: trains the starting network (or takes `init`), keeps the states it visits
/// as the distillation set, and runs [`repair`] with the periodic evaluation of `cfg` as the
/// rounds' evaluation. `on_round` sees every row as it is made.
pub fn verify_loop(
    inp: &LoopInputs,
    on_round: &dyn Fn(&RoundRow),
) -> Result<LoopOutcome, RepairError> {
    let started = Instant::now();
    let lc = inp.loop_cfg;
    let (net0, train) = match &inp.init {
        Some(n) => (n.clone(), None),
        None => {
            let t = rl::train(
                inp.cfg,
                inp.monitor,
                &rl::TrainOptions {
                    shielded: false,
                    progress: inp.progress,
                },
            )?;
            (t.best.network.clone(), Some(t))
        }
    };
    let mut rng = Pcg64::from_seed(inp.cfg.seed ^ 0x7e1f_1ed0);
    let visited = rl::visited_states(inp.cfg, &net0, lc.distill_episodes, rng.next_u64())?;
    let distill = visited
        .iter()
        .map(|s| {
            let x: Vec<f64> = s.iter().map(|v| f64::from(*v)).collect();
            let q = net0.forward_f64(&x);
            (s.to_vec(), q.iter().map(|v| *v as f32).collect())
        })
        .collect();
    let ecfg = rl::train::eval_config(inp.cfg);
    let init_states =
        initial_states(&ecfg, inp.monitor).map_err(|e| RepairError::Step(e.to_string()))?;
    let eval = |net: &nn::Network| -> Result<(f64, f64), RepairError> {
        let policy = QPolicy::new(net.clone()).map_err(|e| RepairError::Step(e.to_string()))?;
        let r = evaluate_from(&policy, inp.monitor, &ecfg, &init_states)
            .map_err(|e| RepairError::Step(e.to_string()))?;
        Ok((r.reward_mean, r.crash_rate))
    };
    let job = Repair {
        spec: inp.spec,
        settings: lc,
        distill,
        seed: rng.next_u64(),
        eval: Some(&eval),
    };
    let mut out = repair(net0, &job, on_round)?;
    out.train = train;
    out.time_s = started.elapsed().as_secs_f64();
    Ok(out)
}

/// A round's evaluation: (mean reward, crash rate) of a network.
pub type EvalFn<'a> = dyn Fn(&nn::Network) -> Result<(f64, f64), RepairError> + 'a;

/// The loop on any network and property: what [`verify_loop`] runs after training.
pub struct Repair<'a> {
    pub spec: &'a PolySpec,
    /// The loop's settings (its property paths are not read here).
    pub settings: &'a VerifyLoopConfig,
    /// States and the starting network's outputs there (the distillation set; may be empty).
    pub distill: Vec<(Vec<f32>, Vec<f32>)>,
    pub seed: u64,
    /// Evaluates a round's network: (mean reward, crash rate); `None` logs NaN.
    pub eval: Option<&'a EvalFn<'a>>,
}

/// Verify, label, repair, until the certified run finds no leaf or the rounds run out.
pub fn repair(
    net0: nn::Network,
    job: &Repair,
    on_round: &dyn Fn(&RoundRow),
) -> Result<LoopOutcome, RepairError> {
    let started = Instant::now();
    let lc = job.settings;
    let mut rng = Pcg64::from_seed(job.seed);
    let labeler = labels::ActionLabeler::new(job.spec, lc.state_margin);
    let sampler = points::BoxSampler::of_spec(job.spec).map_err(RepairError::Verify)?;
    let mut net = net0;
    let mut pts: Vec<points::Point> = Vec::new();
    // The LP's keep set: at most 500 visited states (evenly spaced), with the starting network's
    // action where it is safe (within the margin).
    let keep: Vec<(Vec<f64>, usize)> = if lc.method == RepairMethod::LastLayerLp {
        let step = job.distill.len().div_ceil(500).max(1);
        job.distill
            .iter()
            .step_by(step)
            .filter_map(|(s, q)| {
                let x: Vec<f64> = s.iter().map(|v| f64::from(*v)).collect();
                let a = (0..q.len()).fold(0, |b, i| if q[i] > q[b] { i } else { b });
                (!labeler.unsafe_actions(&x)[a]).then_some((x, a))
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut rows = Vec::new();
    let timeout = Duration::from_secs_f64(lc.verify_timeout_s);
    let mut last = None;
    for round in 1..=lc.max_rounds {
        let t = Instant::now();
        let (outcome, mut regions) =
            verify_round(&net, job.spec, lc.verify_threads, timeout, false)?;
        // The regions arrive in thread order; sorted, the run is the same for any thread count.
        regions.sort_by(|a, b| {
            a.engine_point
                .iter()
                .zip(&b.engine_point)
                .map(|(x, y)| x.total_cmp(y))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let verify_s = t.elapsed().as_secs_f64();
        let (eval_reward, eval_crash_rate) = match job.eval {
            Some(f) => f(&net)?,
            None => (f64::NAN, f64::NAN),
        };
        let mut row = RoundRow {
            round,
            verdict: outcome.verdict.clone(),
            certain: outcome.certain,
            uncertain: outcome.uncertain,
            refuted: outcome.refuted,
            leaves: outcome.leaf_regions,
            verify_s,
            points: pts.len(),
            violated_points: 0,
            repair_s: 0.0,
            eval_reward,
            eval_crash_rate,
            elapsed_s: 0.0,
        };
        // An exact `safe` whose float leaves may all be ties: the certified run (exact leaves)
        // decides whether a certificate without open regions exists.
        let certified = if outcome.verdict == "safe" {
            let c = verify_round(&net, job.spec, lc.verify_threads, timeout, true)?;
            row.verify_s = t.elapsed().as_secs_f64();
            refuted_in_engine(&c.0).then_some(c)
        } else {
            None
        };
        if let Some(c) = certified {
            row.leaves = 0;
            row.elapsed_s = started.elapsed().as_secs_f64();
            on_round(&row);
            rows.push(row);
            last = Some(c);
            break;
        }
        if round == lc.max_rounds {
            row.elapsed_s = started.elapsed().as_secs_f64();
            on_round(&row);
            rows.push(row);
            last = Some((outcome, regions));
            break;
        }
        // Labelling: the leaves' points and around them, then fresh draws in the box.
        let t = Instant::now();
        for r in &regions {
            for x in [Some(&r.engine_point), r.witness_input.as_ref()]
                .into_iter()
                .flatten()
            {
                if x.len() == labeler.n_inputs() {
                    pts.extend(points::around(
                        &labeler,
                        &sampler,
                        x,
                        lc.region_samples,
                        lc.state_margin.max(1e-3) * 2.0,
                        &mut rng,
                    ));
                }
            }
        }
        let fresh = if round == 1 {
            lc.samples
        } else {
            lc.samples / 4
        };
        pts.extend(points::sample_box(&labeler, &sampler, fresh, &mut rng));
        row.points = pts.len();
        match lc.method {
            RepairMethod::Margin => {
                // The round's network as candle variables (its weights are f32, so exactly).
                let qnet = QNet::from_network(&net)?;
                let rep = margin::fine_tune(
                    &qnet,
                    &pts,
                    &job.distill,
                    &margin::MarginSettings {
                        q_margin: lc.q_margin,
                        epochs: lc.epochs,
                        batch_size: lc.batch_size,
                        // Later rounds refine: smaller steps keep what earlier rounds fixed.
                        learning_rate: lc.learning_rate / (round as f64).sqrt(),
                        distill_weight: lc.distill_weight,
                    },
                    &mut rng,
                )?;
                row.violated_points = rep.violated_points;
                net = qnet.to_network()?;
            }
            RepairMethod::LastLayerLp => {
                let rep = last_layer::repair(&mut net, &pts, &keep, lc.q_margin)
                    .map_err(RepairError::Step)?;
                row.violated_points = rep.violated;
            }
        }
        row.repair_s = t.elapsed().as_secs_f64();
        row.elapsed_s = started.elapsed().as_secs_f64();
        on_round(&row);
        rows.push(row);
    }
    let (outcome, regions) = last.expect("max_rounds >= 1");
    let verdict = if refuted_in_engine(&outcome) && matches!(&outcome.proof, Some(Ok(_))) {
        "safe".to_string()
    } else if outcome.verdict == "safe" {
        // True (the exact decisions refuted the leaves) but without a certificate; said so.
        "safe-uncertified".to_string()
    } else {
        outcome.verdict.clone()
    };
    Ok(LoopOutcome {
        verdict,
        rounds: rows,
        network: net,
        last: outcome,
        regions,
        train: None,
        time_s: started.elapsed().as_secs_f64(),
    })
}
