//! The learning curve: the mean evaluation reward (top) and the evaluation and training crash
//! rates (bottom) against the environment step, one colour per run, as PNG and SVG with titles,
//! axis labels and legends (crate `figures`, bundled font).

use crate::train::LogRow;
use crate::TrainError;
use figures::{Figure, Series};
use std::path::Path;

/// The two panels of the learning curve of the named runs (data only; see [`learning_curve`]).
pub fn learning_curve_figures(runs: &[(&str, &[LogRow])]) -> Vec<Figure> {
    let pts = |run: &[LogRow], f: fn(&LogRow) -> f64| -> Vec<(f64, f64)> {
        run.iter()
            .map(|r| (r.step as f64, f(r)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let mut reward = Figure::new(
        "Learning curve: mean evaluation reward",
        "environment step",
        "mean reward per episode",
    );
    let mut crash = Figure::new(
        "Crash rate: evaluation and training episodes",
        "environment step",
        "crash rate",
    );
    for (name, run) in runs {
        reward = reward.with(Series::line(name, pts(run, |r| r.eval_reward)));
        crash = crash.with(Series::line(
            &format!("{name}: evaluation"),
            pts(run, |r| r.eval_crash_rate),
        ));
        let train = pts(run, |r| r.train_crash_rate);
        if !train.is_empty() {
            crash = crash.with(Series::line(&format!("{name}: training episodes"), train));
        }
    }
    vec![reward, crash]
}

/// Writes the learning curve of one or more named runs beside `path` (`X.png` and `X.svg`).
pub fn learning_curve(path: &Path, runs: &[(&str, &[LogRow])]) -> Result<(), TrainError> {
    let err = |e: figures::FigureError| TrainError::Output {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    figures::save_stacked_at(&learning_curve_figures(runs), path, "learning-curve").map_err(err)?;
    Ok(())
}
