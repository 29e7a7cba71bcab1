//! The learning curve as a PNG: top panel the mean evaluation reward, bottom panel the
//! evaluation crash rate (solid) and the training-episode crash rate (thin), against the
//! environment step; one colour per run (blue, red, green, ...). Grey guides: the reward
//! panel has a line at every integer reward, the crash panel at 0, 0.25, 0.5, 0.75, 1.
//!
//! plotters is built without a font backend (no system font libraries in CI), so the image
//! has no text; the guide lines carry the scale.

use crate::train::LogRow;
use crate::TrainError;
use plotters::prelude::*;
use std::path::Path;

const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

fn err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Output {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes the learning curve of one or more runs to `path` (PNG, 900x600).
pub fn learning_curve(path: &Path, runs: &[&[LogRow]]) -> Result<(), TrainError> {
    let rows = runs.iter().flat_map(|r| r.iter());
    let max_step = rows.clone().map(|r| r.step).max().unwrap_or(1).max(1) as f64;
    let rewards: Vec<f64> = rows
        .clone()
        .map(|r| r.eval_reward)
        .filter(|v| v.is_finite())
        .collect();
    let lo = rewards.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = rewards.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() {
        (lo.floor() - 0.5, hi.ceil() + 0.5)
    } else {
        (0.0, 1.0)
    };
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (top, bottom) = root.split_vertically(300);
    let mut reward = ChartBuilder::on(&top)
        .margin(12)
        .build_cartesian_2d(0.0..max_step, lo..hi)
        .map_err(|e| err(path, e))?;
    let mut crash = ChartBuilder::on(&bottom)
        .margin(12)
        .build_cartesian_2d(0.0..max_step, -0.02..1.02)
        .map_err(|e| err(path, e))?;
    let grey = RGBColor(200, 200, 200);
    let mut y = lo.ceil();
    while y <= hi {
        reward
            .draw_series(LineSeries::new([(0.0, y), (max_step, y)], grey))
            .map_err(|e| err(path, e))?;
        y += 1.0;
    }
    for y in [0.0, 0.25, 0.5, 0.75, 1.0] {
        crash
            .draw_series(LineSeries::new([(0.0, y), (max_step, y)], grey))
            .map_err(|e| err(path, e))?;
    }
    for (k, run) in runs.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let pts = |f: fn(&LogRow) -> f64| -> Vec<(f64, f64)> {
            run.iter()
                .map(|r| (r.step as f64, f(r)))
                .filter(|p| p.1.is_finite())
                .collect()
        };
        reward
            .draw_series(LineSeries::new(pts(|r| r.eval_reward), c.stroke_width(2)))
            .map_err(|e| err(path, e))?;
        crash
            .draw_series(LineSeries::new(
                pts(|r| r.eval_crash_rate),
                c.stroke_width(2),
            ))
            .map_err(|e| err(path, e))?;
        crash
            .draw_series(LineSeries::new(pts(|r| r.train_crash_rate), c.mix(0.5)))
            .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))
}
