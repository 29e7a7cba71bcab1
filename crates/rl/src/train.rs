//! The DQN training loop (Stable-Baselines3's `DQN.learn` with `train_freq` environment steps
//! per round): epsilon-greedy collection into the replay buffer, a hard target copy every
//! `target_update_interval` steps, Huber-loss gradient steps with Adam, periodic evaluation
//! of the greedy network and the best checkpoint.
//!
//! Every random choice comes from one PCG64 stream seeded by the configuration (weights,
//! exploration, replay sampling, episode seeds), the invariant sampler gets a seed derived
//! from it, and candle's CPU kernels are deterministic for these shapes, so a seed fixes the
//! trained network bit for bit.

use crate::config::{EvalEnvKind, Selection, TrainConfig};
use crate::qnet::{clip_grad_norm, QNet, N_ACTIONS, N_INPUTS};
use crate::replay::{uniform_index, ReplayBuffer, Transition};
use crate::schedule::LinearEpsilon;
use crate::td::td_targets;
use crate::TrainError;
use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use highway::invariant::{DirectSampler, DlConstants};
use highway::rng::Pcg64;
use highway::HighwayEnv;
use serde::Serialize;
use shield::{
    argmax_brake_first, evaluate_from, initial_states, ActionMonitor, Controller, EvalConfig,
    EvalEnv, EvalReport, InitialStates, QPolicy, Sampler,
};

/// Run options that are not part of the configuration file.
///
/// With `shielded`, the periodic evaluation (and so the best checkpoint) uses the shielded
/// controller too.
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    /// Pass every action (random or greedy) through the JSC shield before it is executed, and
    /// store the executed action.
    pub shielded: bool,
    /// Show an `indicatif` progress bar on stderr.
    pub progress: bool,
}

/// One row of the training log, written after each periodic evaluation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogRow {
    pub step: u64,
    pub time_s: f64,
    pub epsilon: f64,
    /// Mean Huber loss of the gradient steps since the previous row (NaN before learning).
    pub loss: f64,
    /// Training episodes finished since the previous row, their mean return and crash rate.
    pub train_episodes: u64,
    pub train_reward: f64,
    pub train_crash_rate: f64,
    /// Steps since the previous row at which the shield changed the agent's action.
    pub shield_interventions: u64,
    pub eval_reward: f64,
    pub eval_reward_std: f64,
    pub eval_crash_rate: f64,
    /// Whether this evaluation became the best checkpoint.
    pub best: bool,
}

/// The kept network and the evaluation that chose it.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub step: u64,
    pub eval: EvalReport,
    pub network: nn::Network,
    pub weight_bytes: Vec<u8>,
}

pub struct TrainOutcome {
    pub steps: u64,
    pub time_s: f64,
    pub best: Checkpoint,
    pub last: Checkpoint,
    /// The network before any gradient step (the log's step-0 row).
    pub untrained: Checkpoint,
    pub log: Vec<LogRow>,
    pub train_episodes: u64,
    pub train_crashes: u64,
    pub shield_interventions: u64,
}

/// `a` is better than `b` under the selection rule.
pub fn better(select: Selection, a: &EvalReport, b: &EvalReport) -> bool {
    match select {
        Selection::Reward => a.reward_mean > b.reward_mean,
        Selection::CrashThenReward => {
            a.crash_rate < b.crash_rate
                || (a.crash_rate == b.crash_rate && a.reward_mean > b.reward_mean)
        }
    }
}

/// The evaluation settings of a configuration, for the network alone.
pub fn eval_config(cfg: &TrainConfig) -> EvalConfig {
    EvalConfig {
        env: match cfg.eval.env {
            EvalEnvKind::Idm => EvalEnv::Idm,
            EvalEnvKind::FrontBrake => EvalEnv::FrontBrake,
        },
        // The periodic evaluation replays scenes of its own environment (the committed
        // networks' acceptance numbers are measured so).
        sampler: Sampler::Scenes,
        controller: Controller::Nn,
        episodes: cfg.eval.episodes,
        sim_freq: cfg.eval.sim_freq,
        seed: cfg.eval.seed,
        b_min: cfg.eval.b_min,
    }
}

/// Episode starts: a fraction inside the dL invariant (seeded scene from a sampled
/// observation), the rest from highway-env's scene generator.
struct Episodes {
    env: HighwayEnv,
    sampler: DirectSampler,
    invariant_fraction: f64,
}

impl Episodes {
    fn start(&mut self, rng: &mut Pcg64) -> Result<[f32; 25], TrainError> {
        let seed = rng.next_u64();
        if self.invariant_fraction > 0.0 && rng.next_f64() < self.invariant_fraction {
            let obs = self.sampler.sample();
            Ok(self.env.reset_from_observation(seed, &obs)?)
        } else {
            Ok(self.env.reset(seed))
        }
    }
}

/// One gradient step on a sampled minibatch; returns the loss.
fn gradient_step(
    online: &QNet,
    target: &QNet,
    opt: &mut AdamW,
    replay: &ReplayBuffer,
    rng: &mut Pcg64,
    cfg: &TrainConfig,
) -> Result<f64, TrainError> {
    let d = &cfg.dqn;
    let batch = replay.sample(d.batch_size, rng);
    let n = batch.len();
    let next_q = target.q_values(&batch.next_obs)?;
    let y = td_targets(
        &batch.rewards,
        &batch.dones,
        &next_q,
        N_ACTIONS,
        d.gamma as f32,
    );
    let dev = Device::Cpu;
    let x = Tensor::from_slice(&batch.obs, (n, N_INPUTS), &dev)?;
    let actions = Tensor::from_slice(&batch.actions, (n, 1), &dev)?;
    let y = Tensor::from_slice(&y, (n, 1), &dev)?;
    let q = online.forward(&x)?.gather(&actions, 1)?;
    let loss = candle_nn::loss::huber(&q, &y, d.huber_delta)?;
    let mut grads = loss.backward()?;
    clip_grad_norm(&mut grads, &online.vars(), d.max_grad_norm)?;
    opt.step(&grads)?;
    Ok(loss.to_scalar::<f32>()? as f64)
}

fn checkpoint(
    net: &QNet,
    step: u64,
    monitor: &ActionMonitor,
    ecfg: &EvalConfig,
    init: &InitialStates,
    eval_pool: &rayon::ThreadPool,
) -> Result<Checkpoint, TrainError> {
    let network = net.to_network()?;
    let policy = QPolicy::new(network.clone()).map_err(|e| TrainError::Network(e.to_string()))?;
    let eval = eval_pool
        .install(|| evaluate_from(&policy, monitor, ecfg, init))
        .map_err(|e| TrainError::Eval(e.to_string()))?;
    Ok(Checkpoint {
        step,
        eval,
        network,
        weight_bytes: net.weight_bytes()?,
    })
}

/// Running sums between two log rows.
#[derive(Default)]
struct Window {
    loss_sum: f64,
    loss_n: u64,
    episodes: u64,
    reward_sum: f64,
    crashes: u64,
    interventions: u64,
}

/// Trains a Q-network. `monitor` is the ModelPlex monitor of `shield` (built for
/// `cfg.eval.b_min`): it drives the periodic evaluation and, with `opts.shielded`, the shield.
///
/// candle hands every matmul to gemm with as many threads as `RAYON_NUM_THREADS` says (default:
/// all cores); for these small matrices the splitting costs far more than it gains (5x slower
/// on the 2-core machine), so training sets `RAYON_NUM_THREADS=1` unless the caller set it.
/// The periodic evaluations run on their own pool with all cores (their result does not
/// depend on the thread count).
pub fn train(
    cfg: &TrainConfig,
    monitor: &ActionMonitor,
    opts: &TrainOptions,
) -> Result<TrainOutcome, TrainError> {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let eval_pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cores)
        .build()
        .map_err(|e| TrainError::Eval(format!("thread pool: {e}")))?;
    train_on(cfg, monitor, opts, &eval_pool)
}

fn train_on(
    cfg: &TrainConfig,
    monitor: &ActionMonitor,
    opts: &TrainOptions,
    eval_pool: &rayon::ThreadPool,
) -> Result<TrainOutcome, TrainError> {
    cfg.validate()
        .map_err(|bad| TrainError::Config(format!("{}: {}", bad.key, bad.message)))?;
    let started = std::time::Instant::now();
    let mut rng = Pcg64::from_seed(cfg.seed);
    let online = QNet::new(&cfg.network.hidden, &mut rng)?;
    let target = online.duplicate()?;
    let d = &cfg.dqn;
    let mut opt = AdamW::new(
        online.vars(),
        ParamsAdamW {
            lr: d.learning_rate,
            beta1: d.adam_beta1,
            beta2: d.adam_beta2,
            eps: d.adam_eps,
            // Plain Adam, as SB3 uses.
            weight_decay: 0.0,
        },
    )?;
    let mut replay = ReplayBuffer::new(d.buffer_size);
    let eps = LinearEpsilon {
        start: d.exploration_initial_eps,
        end: d.exploration_final_eps,
        fraction: d.exploration_fraction,
        total_steps: cfg.steps,
    };
    let mut episodes = Episodes {
        env: HighwayEnv::new(cfg.env.env_config())?,
        sampler: DirectSampler::new(rng.next_u64(), DlConstants::paper(cfg.env.invariant_b_min)),
        invariant_fraction: cfg.env.invariant_fraction,
    };
    // A shielded agent is evaluated as it is deployed: through the shield. (Alone, it tends to
    // rely on the shield: unsafe actions it never executes keep their initial Q-values.)
    let ecfg = EvalConfig {
        controller: if opts.shielded {
            Controller::Shield
        } else {
            Controller::Nn
        },
        ..eval_config(cfg)
    };
    let init = eval_pool
        .install(|| initial_states(&ecfg, monitor))
        .map_err(|e| TrainError::Eval(e.to_string()))?;
    let mut log = Vec::new();

    let bar = if opts.progress {
        indicatif::ProgressBar::new(cfg.steps)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} steps ({per_sec}, eta {eta}) {msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );

    // The untrained network's evaluation opens the log (step 0); it is never the checkpoint.
    let c0 = checkpoint(&online, 0, monitor, &ecfg, &init, eval_pool)?;
    log.push(LogRow {
        step: 0,
        time_s: started.elapsed().as_secs_f64(),
        epsilon: eps.value(0),
        loss: f64::NAN,
        train_episodes: 0,
        train_reward: f64::NAN,
        train_crash_rate: f64::NAN,
        shield_interventions: 0,
        eval_reward: c0.eval.reward_mean,
        eval_reward_std: c0.eval.reward_std,
        eval_crash_rate: c0.eval.crash_rate,
        best: false,
    });
    let mut obs = episodes.start(&mut rng)?;
    let mut ep_reward = 0.0;
    let mut ep_crashed = false;
    let mut window = Window::default();
    let mut best: Option<Checkpoint> = None;
    let mut last = None;
    let untrained = c0;
    let (mut total_episodes, mut total_crashes, mut total_interventions) = (0u64, 0u64, 0u64);
    for t in 1..=cfg.steps {
        let epsilon = eps.value(t - 1);
        // Warm-up steps and exploration steps act uniformly at random.
        let random = t <= d.learning_starts || rng.next_f64() < epsilon;
        let (chosen, q) = if random {
            (uniform_index(&mut rng, N_ACTIONS), None)
        } else {
            let q = online.q_values(&obs)?;
            let q = [q[0] as f64, q[1] as f64, q[2] as f64];
            (argmax_brake_first(&q), Some(q))
        };
        let action = if opts.shielded {
            // Rank the chosen action first and the rest by Q-value, then let the JSC shield
            // pick the first it allows (brake is always allowed inside the invariant;
            // outside it the shield keeps the chosen action).
            let mut rank = q.unwrap_or([0.0; 3]);
            rank[chosen] = f64::INFINITY;
            let d = Controller::Shield.decide(&rank, &obs, monitor);
            if d.action != chosen {
                window.interventions += 1;
                total_interventions += 1;
            }
            d.action
        } else {
            chosen
        };
        let r = episodes.env.step(action)?;
        replay.push(Transition {
            obs,
            action: action as u32,
            reward: r.reward as f32,
            next_obs: r.obs,
            terminated: r.terminated,
        });
        ep_reward += r.reward;
        ep_crashed |= r.info.crashed;
        obs = r.obs;
        if r.terminated || r.truncated {
            window.episodes += 1;
            window.reward_sum += ep_reward;
            window.crashes += u64::from(ep_crashed);
            total_episodes += 1;
            total_crashes += u64::from(ep_crashed);
            ep_reward = 0.0;
            ep_crashed = false;
            obs = episodes.start(&mut rng)?;
        }
        if t % d.target_update_interval == 0 {
            target.copy_from(&online)?;
        }
        if t > d.learning_starts && t % d.train_freq == 0 {
            for _ in 0..d.gradient_steps {
                let loss = gradient_step(&online, &target, &mut opt, &replay, &mut rng, cfg)?;
                window.loss_sum += loss;
                window.loss_n += 1;
            }
        }
        if t % cfg.eval.every == 0 || t == cfg.steps {
            let c = checkpoint(&online, t, monitor, &ecfg, &init, eval_pool)?;
            let is_best = best
                .as_ref()
                .is_none_or(|b| better(cfg.eval.select, &c.eval, &b.eval));
            let div = |a: f64, n: u64| if n == 0 { f64::NAN } else { a / n as f64 };
            log.push(LogRow {
                step: t,
                time_s: started.elapsed().as_secs_f64(),
                epsilon,
                loss: div(window.loss_sum, window.loss_n),
                train_episodes: window.episodes,
                train_reward: div(window.reward_sum, window.episodes),
                train_crash_rate: div(window.crashes as f64, window.episodes),
                shield_interventions: window.interventions,
                eval_reward: c.eval.reward_mean,
                eval_reward_std: c.eval.reward_std,
                eval_crash_rate: c.eval.crash_rate,
                best: is_best,
            });
            bar.set_message(format!(
                "eval reward {:.2}, crashes {:.1}%",
                c.eval.reward_mean,
                100.0 * c.eval.crash_rate
            ));
            window = Window::default();
            if is_best {
                best = Some(c.clone());
            }
            last = Some(c);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(TrainOutcome {
        steps: cfg.steps,
        time_s: started.elapsed().as_secs_f64(),
        best: best.expect("the last step always evaluates"),
        last: last.expect("the last step always evaluates"),
        untrained,
        log,
        train_episodes: total_episodes,
        train_crashes: total_crashes,
        shield_interventions: total_interventions,
    })
}

/// The observations of `episodes` greedy episodes of `net` in the training environment
/// (started as training starts them: a fraction inside the dL invariant), seeded by `seed`:
/// the states a fine-tuned network should keep behaving on (verification-guided training's
/// distillation set).
pub fn visited_states(
    cfg: &TrainConfig,
    net: &nn::Network,
    episodes: usize,
    seed: u64,
) -> Result<Vec<[f32; N_INPUTS]>, TrainError> {
    let mut rng = Pcg64::from_seed(seed);
    let mut eps = Episodes {
        env: HighwayEnv::new(cfg.env.env_config())?,
        sampler: DirectSampler::new(rng.next_u64(), DlConstants::paper(cfg.env.invariant_b_min)),
        invariant_fraction: cfg.env.invariant_fraction,
    };
    let mut out = Vec::new();
    for _ in 0..episodes {
        let mut obs = eps.start(&mut rng)?;
        loop {
            out.push(obs);
            let x: Vec<f64> = obs.iter().map(|v| f64::from(*v)).collect();
            let q = net.forward_f64(&x);
            let r = eps.env.step(argmax_brake_first(&[q[0], q[1], q[2]]))?;
            obs = r.obs;
            if r.terminated || r.truncated {
                break;
            }
        }
    }
    Ok(out)
}
