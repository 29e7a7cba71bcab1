//! Episode traces (one row per policy step, row 0 after reset) and exact float printing.

use crate::env::{EnvError, HighwayEnv, Observation};
use serde::Serialize;

/// One row of `dlguard sim trace`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TraceRow {
    pub step: usize,
    pub time_s: f64,
    /// `None` for row 0 (the reset).
    pub action: Option<usize>,
    pub ego_x: f64,
    pub ego_v: f64,
    pub ego_crashed: bool,
    /// `None` for row 0.
    pub reward: Option<f64>,
    pub terminated: Option<bool>,
    pub truncated: Option<bool>,
    /// (x, v) of the first four other cars in spawn order (`None` if there are fewer).
    pub others: [Option<(f64, f64)>; 4],
    pub obs: Observation,
}

fn others_of(env: &HighwayEnv) -> [Option<(f64, f64)>; 4] {
    let cars = env.cars();
    std::array::from_fn(|i| cars.get(i + 1).map(|c| (c.x, c.v)))
}

/// Resets with `seed` and steps through `actions`, continuing after a crash like highway-env.
pub fn run_trace(
    env: &mut HighwayEnv,
    seed: u64,
    actions: &[usize],
) -> Result<Vec<TraceRow>, EnvError> {
    let obs = env.reset(seed);
    trace_from_reset(env, obs, actions)
}

/// Like [`run_trace`] for an environment that was just reset (e.g. from an observation seed).
pub fn trace_from_reset(
    env: &mut HighwayEnv,
    obs: Observation,
    actions: &[usize],
) -> Result<Vec<TraceRow>, EnvError> {
    let mut rows = Vec::with_capacity(actions.len() + 1);
    let ego = env.cars()[0];
    rows.push(TraceRow {
        step: 0,
        time_s: env.time(),
        action: None,
        ego_x: ego.x,
        ego_v: ego.v,
        ego_crashed: ego.crashed,
        reward: None,
        terminated: None,
        truncated: None,
        others: others_of(env),
        obs,
    });
    for (k, &a) in actions.iter().enumerate() {
        let r = env.step(a)?;
        let ego = env.cars()[0];
        rows.push(TraceRow {
            step: k + 1,
            time_s: env.time(),
            action: Some(a),
            ego_x: ego.x,
            ego_v: ego.v,
            ego_crashed: ego.crashed,
            reward: Some(r.reward),
            terminated: Some(r.terminated),
            truncated: Some(r.truncated),
            others: others_of(env),
            obs: r.obs,
        });
    }
    Ok(rows)
}

/// The CSV header of [`write_csv`].
pub fn csv_header() -> String {
    let mut cols: Vec<String> = [
        "step",
        "time_s",
        "action",
        "ego_x",
        "ego_v",
        "ego_crashed",
        "reward",
        "terminated",
        "truncated",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for i in 1..=4 {
        cols.push(format!("v{i}_x"));
        cols.push(format!("v{i}_v"));
    }
    for k in 0..25 {
        cols.push(format!("obs_{k}"));
    }
    cols.join(",")
}

/// One CSV line; floats in Python `repr` form (shortest round-trip), missing values empty.
pub fn csv_line(r: &TraceRow) -> String {
    let opt = |v: Option<String>| v.unwrap_or_default();
    let b = |v: bool| if v { "1" } else { "0" }.to_string();
    let mut f: Vec<String> = vec![
        r.step.to_string(),
        py_repr(r.time_s),
        opt(r.action.map(|a| a.to_string())),
        py_repr(r.ego_x),
        py_repr(r.ego_v),
        b(r.ego_crashed),
        opt(r.reward.map(py_repr)),
        opt(r.terminated.map(b)),
        opt(r.truncated.map(b)),
    ];
    for o in &r.others {
        match o {
            Some((x, v)) => {
                f.push(py_repr(*x));
                f.push(py_repr(*v));
            }
            None => {
                f.push("nan".into());
                f.push("nan".into());
            }
        }
    }
    for &v in &r.obs {
        f.push(py_repr(v as f64));
    }
    f.join(",")
}

/// Python's `repr(float)`: the shortest digits that round-trip, in fixed notation for
/// decimal exponents -4..=15 and `1e-05` / `1.5e+16` style otherwise.
pub fn py_repr(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    if x == 0.0 {
        return if x.is_sign_negative() { "-0.0" } else { "0.0" }.into();
    }
    // Rust's `{:e}` prints the shortest round-trip digits as d.ddde<exp>.
    let sci = format!("{:e}", x);
    let (mant, exp) = sci
        .split_once('e')
        .expect("LowerExp always has an exponent");
    let exp: i32 = exp.parse().expect("LowerExp exponent is an integer");
    let (sign, mant) = match mant.strip_prefix('-') {
        Some(m) => ("-", m),
        None => ("", mant),
    };
    let digits = python_tie_break(mant.chars().filter(|c| *c != '.').collect(), exp, x);
    if !(-4..16).contains(&exp) {
        let m = if digits.len() == 1 {
            digits.clone()
        } else {
            format!("{}.{}", &digits[..1], &digits[1..])
        };
        let es = if exp < 0 { "-" } else { "+" };
        return format!("{sign}{m}e{es}{:02}", exp.abs());
    }
    if exp < 0 {
        let zeros = "0".repeat((-exp - 1) as usize);
        return format!("{sign}0.{zeros}{digits}");
    }
    let int_len = exp as usize + 1;
    if digits.len() <= int_len {
        let pad = "0".repeat(int_len - digits.len());
        format!("{sign}{digits}{pad}.0")
    } else {
        format!("{sign}{}.{}", &digits[..int_len], &digits[int_len..])
    }
}

/// Rust and Python both print the shortest round-trip digits, but when two shortest
/// candidates are equally close to the exact value (the exact expansion ends in a 5 right
/// after them) Rust takes the upper one and Python's dtoa the even one.
fn python_tie_break(digits: String, exp: i32, x: f64) -> String {
    // A tie needs an exact expansion of digits.len() + 1 digits; shorter outputs of short
    // exact values never tie, so skip the exact expansion for them.
    if digits.len() < 12 {
        return digits;
    }
    let exact = format!("{:.1100e}", x.abs());
    let Some((m, e)) = exact.split_once('e') else {
        return digits;
    };
    if e.parse::<i32>().ok() != Some(exp) {
        return digits;
    }
    let ed: Vec<u8> = m.bytes().filter(|b| *b != b'.').collect();
    let n = digits.len();
    let tie = ed.len() > n && ed[n] == b'5' && ed[n + 1..].iter().all(|b| *b == b'0');
    if !tie || (ed[n - 1] - b'0') & 1 == 1 {
        return digits;
    }
    let lower = String::from_utf8(ed[..n].to_vec()).expect("ASCII digits");
    // Only switch if the even candidate is a different, still round-tripping string.
    let candidate: f64 = format!("{}.{}e{exp}", &lower[..1], &lower[1..])
        .parse()
        .unwrap_or(f64::NAN);
    if lower != digits && candidate == x.abs() {
        lower
    } else {
        digits
    }
}

#[cfg(test)]
mod tests {
    use super::py_repr;

    #[test]
    fn matches_python_repr() {
        // Expected strings are Python 3.11's repr of the same doubles.
        let cases: [(f64, &str); 15] = [
            // float32 0.13049698 is exactly 0.130496978759765625: a tie between ...62 and ...63.
            (f64::from(0.130_496_98_f32), "0.13049697875976562"),
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (25.0, "25.0"),
            (264.7972105566056, "264.7972105566056"),
            (0.1, "0.1"),
            (1e-5, "1e-05"),
            (0.0001, "0.0001"),
            (1.5e-7, "1.5e-07"),
            (1e16, "1e+16"),
            (1234567890123456.0, "1234567890123456.0"),
            (-0.03354205936193466, "-0.03354205936193466"),
            (20.000000000000018, "20.000000000000018"),
            (f64::NAN, "nan"),
            (-2.5e300, "-2.5e+300"),
        ];
        for (x, s) in cases {
            assert_eq!(py_repr(x), s);
        }
    }

    #[test]
    fn round_trips() {
        let mut x = 1.0e-9f64;
        while x < 1e20 {
            for v in [x, -x, x * 1.000_000_1] {
                assert_eq!(py_repr(v).parse::<f64>().unwrap(), v);
            }
            x *= 3.7;
        }
    }
}
