//! `dlguard sim initial-states`: observations inside the dL invariant, by rejection over seeded
//! scenes or drawn directly (`highway::invariant`).

use super::finite;
use crate::cmd::{CmdResult, Failure};
use highway::config::{ActionConfig, EnvConfig};
use std::io::Write;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SamplerKind {
    /// Reset highway-fast-v0 scenes for seeds first-seed, first-seed+1, ... and keep those inside.
    Rejection,
    /// Draw observations from the invariant set directly.
    Direct,
}

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  dlguard sim initial-states --n 100 > states.jsonl\n  dlguard sim initial-states --method direct --n 1000 --b-min 3 --first-seed 7\n\nOne JSON line per state: {\"obs\": the 25 normalised observation values (5 cars x presence, x, y,\nvx, vy), \"seed\": the reset seed of its scene}; the acceptance rate goes to stderr."
)]
pub struct InitialStatesArgs {
    /// How states are drawn.
    #[arg(long, value_enum, default_value = "rejection")]
    method: SamplerKind,
    /// Number of initial states.
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// B_min of the invariant (B_max = 5, V = 40, L = 5).
    #[arg(long, default_value_t = 5.0)]
    b_min: f64,
    /// Rejection: vehicles_density of the highway-fast-v0 scenes (the paper reduces it).
    #[arg(long, default_value_t = 0.5)]
    density: f64,
    /// Rejection: other cars in the scene.
    #[arg(long, default_value_t = 20)]
    vehicles: usize,
    /// First reset seed (rejection) or the sampler's seed (direct).
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Rejection: give up after this many scenes.
    #[arg(long, default_value_t = 1_000_000)]
    max_proposals: u64,
}

/// Prints one JSON object per line: `{"seed": s, "obs": [25 values]}` (plus a summary line
/// on stderr). Replay a state with `dlguard sim trace --obs-seed` or, for rejection samples,
/// `--config highway-fast-v0 --density D --seed s`.
pub(super) fn initial_states(a: InitialStatesArgs) -> CmdResult {
    use highway::invariant::{rejection_sample, DirectSampler, DlConstants};
    let b_min = finite("b-min", a.b_min)?;
    if !(b_min > 0.0 && b_min <= 5.0) {
        return Err(Failure::input(
            "error: --b-min must be in (0, 5] (B_max = 5)",
        ));
    }
    let consts = DlConstants::paper(b_min);
    let states: Vec<(u64, [f64; 25])> = match a.method {
        SamplerKind::Rejection => {
            let cfg = EnvConfig {
                vehicles_count: a.vehicles,
                vehicles_density: finite("density", a.density)?,
                action: ActionConfig::Discrete {
                    acceleration_range: (-5.0, 5.0),
                },
                ..EnvConfig::highway_fast_v0()
            };
            let (found, stats) =
                rejection_sample(&cfg, &consts, a.first_seed, a.n, a.max_proposals)
                    .map_err(|e| Failure::input(format!("error: {e}")))?;
            eprintln!(
                "accepted {} of {} scenes ({:.2}%)",
                stats.accepted,
                stats.proposals,
                100.0 * stats.accepted as f64 / stats.proposals.max(1) as f64
            );
            if found.len() < a.n {
                return Err(Failure::input(format!(
                    "error: only {} of {} states found within --max-proposals {}",
                    found.len(),
                    a.n,
                    a.max_proposals
                )));
            }
            found.into_iter().map(|s| (s.seed, s.obs)).collect()
        }
        SamplerKind::Direct => {
            let mut sampler = DirectSampler::new(a.first_seed, consts);
            (0..a.n as u64).map(|k| (k, sampler.sample())).collect()
        }
    };
    let mut out = String::new();
    for (seed, obs) in states {
        out.push_str(&serde_json::json!({ "seed": seed, "obs": obs.to_vec() }).to_string());
        out.push('\n');
    }
    std::io::stdout()
        .lock()
        .write_all(out.as_bytes())
        .map_err(|e| Failure::input(format!("error: writing the states: {e}")))?;
    Ok(0)
}
