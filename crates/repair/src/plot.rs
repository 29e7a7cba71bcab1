//! The loop's curve: per round, the verifier's certain regions and engine leaves (top) and the
//! round network's evaluation reward (bottom), as PNG and SVG (crate `figures`).

use crate::RoundRow;
use figures::{Figure, Series};
use std::path::Path;

/// The two panels (data only; see [`rounds_curve`]).
pub fn rounds_figures(rows: &[RoundRow]) -> Vec<Figure> {
    let pts = |f: fn(&RoundRow) -> f64| -> Vec<(f64, f64)> {
        rows.iter()
            .map(|r| (r.round as f64, f(r)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let regions = Figure::new(
        "Verification-guided training: what the verifier finds per round",
        "round",
        "regions",
    )
    .with(Series::line(
        "certain counterexample regions",
        pts(|r| r.certain as f64),
    ))
    .with(Series::line(
        "engine leaves (0: certified safe)",
        pts(|r| r.leaves as f64),
    ));
    let reward = Figure::new(
        "The round's network: mean evaluation reward",
        "round",
        "mean reward per episode",
    )
    .with(Series::line("evaluation reward", pts(|r| r.eval_reward)));
    vec![regions, reward]
}

/// Writes the curve as `path`'s stem `.png` and `.svg` beside it.
pub fn rounds_curve(path: &Path, rows: &[RoundRow]) -> Result<(), String> {
    figures::save_stacked_at(&rounds_figures(rows), path, "rounds")
        .map(|_| ())
        .map_err(|e| format!("{}: {e}", path.display()))
}
