//! The paper's replay figures as data ([`figures::Figure`]): a crash trajectory, an Euler crash
//! (the same scene at two integration frequencies), and maps of where the network is unsafe.

use crate::input::CheckedRegion;
use figures::{Figure, Series};
use highway::Frame;

/// Car length (m): the gap is `x_front - x_ego - L`.
const L: f64 = 5.0;

/// Position over time of the ego and the car it follows (the first seeded car), with the crash
/// marked at the first frame where the ego is crashed.
pub fn crash_trajectory(frames: &[Frame], title: &str) -> Figure {
    let ego: Vec<(f64, f64)> = frames.iter().map(|f| (f.t, f.cars[0].0)).collect();
    let front: Vec<(f64, f64)> = frames
        .iter()
        .filter(|f| f.cars.len() > 1)
        .map(|f| (f.t, f.cars[1].0))
        .collect();
    let mut fig = Figure::new(title, "time (s)", "position (m)")
        .with(Series::line("ego car", ego))
        .with(Series::line("front car", front));
    if let Some(f) = frames.iter().find(|f| f.cars[0].2) {
        fig = fig.mark("crash", (f.t, f.cars[0].0));
    }
    fig
}

/// The gap to the front car over time, one line per run (e.g. 15 Hz and 100 Hz), each crash
/// marked.
pub fn gap_over_time(runs: &[(&str, &[Frame])], title: &str) -> Figure {
    let mut fig = Figure::new(title, "time (s)", "gap to the front car (m)");
    for (name, frames) in runs {
        let gaps: Vec<(f64, f64)> = frames
            .iter()
            .filter(|f| f.cars.len() > 1)
            .map(|f| (f.t, gap(f)))
            .collect();
        if let Some(f) = frames.iter().find(|f| f.cars[0].2 && f.cars.len() > 1) {
            fig = fig.mark(&format!("crash at {name}"), (f.t, gap(f)));
        }
        fig = fig.with(Series::line(name, gaps));
    }
    fig
}

/// [`gap_over_time`] over the whole episode, and zoomed to 2 s around the closest approach of
/// the first run (where an Euler crash happens or not).
pub fn euler_crash(runs: &[(&str, &[Frame])], title: &str) -> Vec<Figure> {
    let full = gap_over_time(runs, title);
    let closest = runs
        .first()
        .and_then(|(_, frames)| {
            frames
                .iter()
                .filter(|f| f.cars.len() > 1)
                .min_by(|a, b| gap(a).total_cmp(&gap(b)))
                .map(|f| f.t)
        })
        .unwrap_or(0.0);
    let window: Vec<(String, Vec<Frame>)> = runs
        .iter()
        .map(|(name, frames)| {
            let kept = frames
                .iter()
                .filter(|f| (f.t - closest).abs() <= 1.0)
                .cloned()
                .collect();
            (name.to_string(), kept)
        })
        .collect();
    let refs: Vec<(&str, &[Frame])> = window
        .iter()
        .filter(|(_, f)| !f.is_empty())
        .map(|(n, f)| (n.as_str(), f.as_slice()))
        .collect();
    let mut out = vec![full];
    if !refs.is_empty() {
        out.push(gap_over_time(
            &refs,
            "the same, 2 s around the closest approach",
        ));
    }
    out
}

fn gap(f: &Frame) -> f64 {
    f.cars[1].0 - f.cars[0].0 - L
}

/// Action names in the network's output order.
pub const ACTIONS: [&str; 3] = ["brake", "idle", "accelerate"];

/// The action the network takes at a region's exact witness (exact argmax, ties to the lower
/// index as the controllers break them).
pub fn witness_action(net: &nn::Network, region: &CheckedRegion) -> usize {
    let y = nn::exact::forward(net, &region.witness);
    let mut best = 0;
    for k in 1..y.len() {
        if y[k] > y[best] {
            best = k;
        }
    }
    best
}

/// Two slices of the counterexample regions, one point per region at its witness, coloured by
/// the action the network chooses there: ego speed against the gap, and front speed against
/// ego speed (physical units, the NCubeV de-normalisation).
pub fn region_maps(net: &nn::Network, regions: &[CheckedRegion], what: &str) -> [Figure; 2] {
    let mut by_action: [Vec<(f64, f64, f64)>; 3] = Default::default();
    for r in regions {
        let o = &r.seed_observation;
        let vf = 80.0 * o[3];
        let gap = 200.0 * o[6] - L;
        let vl = 80.0 * (o[8] + o[3]);
        by_action[witness_action(net, r).min(2)].push((vf, gap, vl));
    }
    let mut speed_gap = Figure::new(
        &format!("Where {what} is unsafe: ego speed and gap"),
        "gap to the front car (m)",
        "ego speed (m/s)",
    );
    let mut speeds = Figure::new(
        &format!("Where {what} is unsafe: speeds"),
        "ego speed (m/s)",
        "front car speed (m/s)",
    );
    for (a, pts) in by_action.iter().enumerate() {
        if pts.is_empty() {
            continue;
        }
        let name = format!("{} ({} regions)", ACTIONS[a], pts.len());
        // Fixed colours: brake green, idle blue, accelerate red.
        let colour = [2, 0, 1][a];
        speed_gap = speed_gap
            .with(Series::points(&name, pts.iter().map(|p| (p.1, p.0)).collect()).colour(colour));
        speeds = speeds
            .with(Series::points(&name, pts.iter().map(|p| (p.0, p.2)).collect()).colour(colour));
    }
    [speed_gap, speeds]
}
