//! Points drawn uniformly inside a region by hit-and-run, each checked exactly to lie inside.
//!
//! Floats enter in the walk: directions, chord ends and points are `f64`, and the chord is cut
//! from the rows `A x <= b` in floating point. That is safe because no point is reported on the
//! strength of the float computation: every kept point is checked to lie in the region exactly
//! ([`exactly_inside`]) and dropped (counted as rejected) otherwise.

use crate::input::CheckedRegion;
use highway::env::validate_observation_seed;
use highway::rng::Pcg64;
use logic::Rational;
use nn::Network;

/// Steps of the walk before the first kept point, and between kept points.
const BURN_IN: usize = 25;
const THIN: usize = 5;

/// Points of one region.
#[derive(Clone, Debug, Default)]
pub struct Samples {
    pub points: Vec<[f64; 25]>,
    /// Walk points that failed the exact check (kept count excludes them).
    pub rejected: usize,
}

/// Up to `k` points inside `region`, uniform in the limit of the walk, starting at the witness.
/// Coordinates the rows pin (chord of length 0 both ways, such as presence flags and `y`) stay
/// at the witness's values. Deterministic in `seed`.
pub fn hit_and_run(net: &Network, region: &CheckedRegion, k: usize, seed: u64) -> Samples {
    let mut out = Samples::default();
    if k == 0 {
        return out;
    }
    let (a, b) = (&region.record.a, &region.record.b);
    let mut x = region.seed_observation;
    let free: Vec<usize> = (0..25)
        .filter(|&j| {
            let mut e = [0.0; 25];
            e[j] = 1.0;
            let (lo, hi) = chord(a, b, &x, &e);
            hi - lo > 1e-12
        })
        .collect();
    if free.is_empty() {
        return out;
    }
    let mut rng = Pcg64::from_seed(seed);
    let max_steps = BURN_IN + THIN * k * 20;
    let mut steps = 0;
    while out.points.len() < k && steps < max_steps {
        steps += 1;
        let mut d = [0.0; 25];
        let mut norm = 0.0;
        for &j in &free {
            d[j] = gaussian(&mut rng);
            norm += d[j] * d[j];
        }
        let norm = norm.sqrt();
        if norm == 0.0 {
            continue;
        }
        d.iter_mut().for_each(|v| *v /= norm);
        let (lo, hi) = chord(a, b, &x, &d);
        if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
            continue;
        }
        let t = lo + (hi - lo) * rng.next_f64();
        let mut y = x;
        for &j in &free {
            y[j] += t * d[j];
        }
        x = y;
        if steps >= BURN_IN && (steps - BURN_IN).is_multiple_of(THIN) {
            if exactly_inside(net, region, &x) {
                out.points.push(x);
            } else {
                out.rejected += 1;
            }
        }
    }
    out
}

/// The float chord `{t : A (x + t d) <= b}` (negative slack read as 0: the walk may sit on a
/// row it rounded across).
fn chord(a: &[Vec<f64>], b: &[f64], x: &[f64; 25], d: &[f64; 25]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for (row, &bi) in a.iter().zip(b) {
        let s: f64 = row.iter().zip(d).map(|(p, q)| p * q).sum();
        let slack = (bi - row.iter().zip(x).map(|(p, q)| p * q).sum::<f64>()).max(0.0);
        if s > 1e-300 {
            hi = hi.min(slack / s);
        } else if s < -1e-300 {
            lo = lo.max(slack / s);
        }
    }
    (lo, hi)
}

fn gaussian(rng: &mut Pcg64) -> f64 {
    // Box-Muller; 1 - u in (0, 1] keeps the logarithm finite.
    let u = 1.0 - rng.next_f64();
    let v = rng.next_f64();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// `x` lies in the region, decided exactly: a valid observation seed, every row `a·x <= b` with
/// the `f64` entries as exact rationals, and the exact activation pattern of the region.
pub fn exactly_inside(net: &Network, region: &CheckedRegion, x: &[f64; 25]) -> bool {
    if validate_observation_seed(x).is_err() {
        return false;
    }
    let (a, b) = (&region.record.a, &region.record.b);
    if !a
        .iter()
        .zip(b)
        .all(|(row, &bi)| row_holds_exactly(row, bi, x))
    {
        return false;
    }
    let q: Option<Vec<Rational>> = x.iter().map(|&v| Rational::from_float(v)).collect();
    let Some(q) = q else { return false };
    nnv::exact::in_pattern_region(net, &region.record.pattern, &q).unwrap_or(false)
}

/// `a·x <= b` exactly. A float filter first: with `n` terms, `|fl(a·x) - a·x| <=
/// γ(n+1)·Σ|a_i x_i|` (γ(m) = m·u/(1 - m·u), u = 2^-53; computed with the magnitude sum rounded
/// up by a further factor), so a float sum that clears `b` by more than that bound decides the
/// row, and only rows inside the band are summed in rationals.
fn row_holds_exactly(a: &[f64], b: f64, x: &[f64; 25]) -> bool {
    let mut s = 0.0;
    let mut mag = 0.0;
    for (p, q) in a.iter().zip(x) {
        s += p * q;
        mag += (p * q).abs();
    }
    let n = a.len() as f64 + 1.0;
    let u = f64::EPSILON / 2.0;
    let gamma = n * u / (1.0 - n * u);
    let bound = 2.0 * gamma * mag + f64::MIN_POSITIVE;
    if s + bound < b {
        return true;
    }
    if s - bound > b {
        return false;
    }
    let exact = |v: f64| Rational::from_float(v);
    let mut sum = Rational::from_integer(0.into());
    for (p, q) in a.iter().zip(x) {
        if *p == 0.0 || *q == 0.0 {
            continue;
        }
        match (exact(*p), exact(*q)) {
            (Some(p), Some(q)) => sum += p * q,
            _ => return false,
        }
    }
    exact(b).is_some_and(|b| sum <= b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The float filter never decides a row the exact sum decides the other way.
    #[test]
    fn row_filter_agrees_with_exact_sums() {
        let mut rng = Pcg64::from_seed(3);
        for _ in 0..20_000 {
            let a: Vec<f64> = (0..25).map(|_| rng.uniform(-3.0, 3.0)).collect();
            let mut x = [0.0; 25];
            x.iter_mut().for_each(|v| *v = rng.uniform(-1.0, 1.0));
            let dot: f64 = a.iter().zip(&x).map(|(p, q)| p * q).sum();
            // b at the float dot product, a few ulps off, or far away.
            let b = match rng.next_u64() % 3 {
                0 => dot,
                1 => dot + (rng.uniform(-4.0, 4.0).round()) * dot.abs().max(1e-300) * f64::EPSILON,
                _ => dot + rng.uniform(-1.0, 1.0),
            };
            let mut sum = Rational::from_integer(0.into());
            for (p, q) in a.iter().zip(&x) {
                sum += Rational::from_float(*p).unwrap() * Rational::from_float(*q).unwrap();
            }
            let want = sum <= Rational::from_float(b).unwrap();
            assert_eq!(row_holds_exactly(&a, b, &x), want, "{a:?} {x:?} {b}");
        }
    }
}
