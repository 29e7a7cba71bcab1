//! The training log as CSV (one row per periodic evaluation).

use crate::train::LogRow;
use crate::TrainError;
use std::path::Path;

fn out_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Output {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

pub fn write_csv(path: &Path, rows: &[LogRow]) -> Result<(), TrainError> {
    let mut w = csv::Writer::from_path(path).map_err(|e| out_err(path, e))?;
    for r in rows {
        w.serialize(r).map_err(|e| out_err(path, e))?;
    }
    w.flush().map_err(|e| out_err(path, e))
}

/// Reads a log written by [`write_csv`] back (for overlaying runs in one plot).
pub fn read_csv(path: &Path) -> Result<Vec<LogRow>, TrainError> {
    let mut r = csv::Reader::from_path(path).map_err(|e| out_err(path, e))?;
    let mut rows = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| out_err(path, e))?;
        let field = |k: usize| -> Result<&str, TrainError> {
            rec.get(k)
                .ok_or_else(|| out_err(path, format!("row {}: missing column {}", i + 2, k + 1)))
        };
        let num = |k: usize| -> Result<f64, TrainError> {
            let s = field(k)?;
            s.parse::<f64>().map_err(|_| {
                out_err(
                    path,
                    format!("row {}: column {}: not a number: {s:?}", i + 2, k + 1),
                )
            })
        };
        let int = |k: usize| -> Result<u64, TrainError> {
            let s = field(k)?;
            s.parse::<u64>().map_err(|_| {
                out_err(
                    path,
                    format!("row {}: column {}: not an integer: {s:?}", i + 2, k + 1),
                )
            })
        };
        rows.push(LogRow {
            step: int(0)?,
            time_s: num(1)?,
            epsilon: num(2)?,
            loss: num(3)?,
            train_episodes: int(4)?,
            train_reward: num(5)?,
            train_crash_rate: num(6)?,
            shield_interventions: int(7)?,
            eval_reward: num(8)?,
            eval_reward_std: num(9)?,
            eval_crash_rate: num(10)?,
            best: field(11)? == "true",
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip() {
        let rows = vec![
            LogRow {
                step: 1000,
                time_s: 1.5,
                epsilon: 0.9,
                loss: f64::NAN,
                train_episodes: 0,
                train_reward: f64::NAN,
                train_crash_rate: f64::NAN,
                shield_interventions: 3,
                eval_reward: 15.25,
                eval_reward_std: 0.5,
                eval_crash_rate: 0.125,
                best: true,
            },
            LogRow {
                step: 2000,
                time_s: 3.0,
                epsilon: 0.05,
                loss: 0.01,
                train_episodes: 33,
                train_reward: 14.0,
                train_crash_rate: 0.25,
                shield_interventions: 0,
                eval_reward: 16.0,
                eval_reward_std: 0.1,
                eval_crash_rate: 0.0,
                best: false,
            },
        ];
        let dir = std::env::temp_dir().join(format!("rl-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("log.csv");
        write_csv(&p, &rows).unwrap();
        let back = read_csv(&p).unwrap();
        assert_eq!(back.len(), 2);
        assert!(back[0].loss.is_nan() && back[0].train_reward.is_nan());
        assert_eq!(back[1], rows[1]);
        assert_eq!(back[0].eval_crash_rate, 0.125);
        assert!(back[0].best && !back[1].best);
        std::fs::remove_dir_all(&dir).ok();
    }
}
