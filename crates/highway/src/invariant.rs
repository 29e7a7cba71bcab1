//! The dL invariant of the paper's highway model and initial states inside it.
//!
//! `Hback := xf + L <= xl && xf + vf^2/(2 Bmin) + L < xl + vl^2/(2 Bmax)` with `0 <= v <= V`.
//! Membership is decided in exact rationals: every f64/f32 input is converted exactly
//! (binary floats are rationals), so no rounding enters the decision. The samplers use
//! floats to *propose* states and then accept only what the exact check confirms.

use crate::env::{HighwayEnv, Observation};
use crate::rng::Pcg64;
use crate::EnvConfig;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Zero};
use serde::Serialize;

/// The model constants (paper: V = 40, T = 1, L = 5, A = 5, B_max = 5, B_min in {3, 5}).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DlConstants {
    pub v_max: f64,
    pub t: f64,
    pub l: f64,
    pub a_max: f64,
    pub b_min: f64,
    pub b_max: f64,
}

impl DlConstants {
    pub fn paper(b_min: f64) -> Self {
        DlConstants {
            v_max: 40.0,
            t: 1.0,
            l: 5.0,
            a_max: 5.0,
            b_min,
            b_max: 5.0,
        }
    }
}

fn q(x: f64) -> Option<BigRational> {
    BigRational::from_float(x)
}

fn int(n: i64) -> BigRational {
    BigRational::from_integer(BigInt::from(n))
}

/// `Hback` with `0 <= vf, vl <= V`, decided exactly. Non-finite inputs are outside.
pub fn hback(c: &DlConstants, xf: f64, vf: f64, xl: f64, vl: f64) -> bool {
    let (Some(xf), Some(vf), Some(xl), Some(vl)) = (q(xf), q(vf), q(xl), q(vl)) else {
        return false;
    };
    hback_exact(c, &xf, &vf, &xl, &vl)
}

fn hback_exact(
    c: &DlConstants,
    xf: &BigRational,
    vf: &BigRational,
    xl: &BigRational,
    vl: &BigRational,
) -> bool {
    let (Some(v_max), Some(l), Some(b_min), Some(b_max)) =
        (q(c.v_max), q(c.l), q(c.b_min), q(c.b_max))
    else {
        return false;
    };
    let zero = BigRational::zero();
    let two = int(2);
    let in_speed = |v: &BigRational| *v >= zero && *v <= v_max;
    in_speed(vf)
        && in_speed(vl)
        && xf + &l <= *xl
        && xf + vf * vf / (&two * &b_min) + &l < xl + vl * vl / (&two * &b_max)
}

/// Why an observation is outside the NN-verification precondition.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub enum Rejection {
    NotFinite(usize),
    OutOfBox(usize),
    Presence(usize),
    LaneOffset(usize),
    AbsentNotZero(usize),
    PresenceNotMonotone(usize),
    Ordering(usize),
    Hback,
}

/// The NCubeV/VerSAILLE precondition on a 25-value observation, decided exactly:
/// ego and leader present, `xfNet in [0,1]`, every other value in `[-1,1]`, y = vy = 0,
/// presence 0/1 and monotone (car k+1 present only if car k is), absent cars all zero,
/// cars 3-5 ordered (`x_k >= x_{k-1} + L`, `v_k >= v_{k-1}`), and `Hback` on the
/// de-normalised ego/leader state (`xf = 200 xfNet`, `vf = 80 vfNet`,
/// `xl = 200 (xlNet + xfNet)`, `vl = 80 (vlNet + vfNet)`).
pub fn check_observation(c: &DlConstants, obs: &[f64; 25]) -> Result<(), Rejection> {
    let mut vals = Vec::with_capacity(25);
    for (i, &v) in obs.iter().enumerate() {
        vals.push(q(v).ok_or(Rejection::NotFinite(i))?);
    }
    let one = BigRational::one();
    let zero = BigRational::zero();
    for (i, v) in vals.iter().enumerate() {
        let lo = if i == 1 { zero.clone() } else { -one.clone() };
        if *v < lo || *v > one {
            return Err(Rejection::OutOfBox(i));
        }
    }
    for row in 0..5 {
        let p = &vals[row * 5];
        let must_be_present = row < 2;
        if !(p.is_one() || (p.is_zero() && !must_be_present)) {
            return Err(Rejection::Presence(row * 5));
        }
        for col in [2, 4] {
            if !vals[row * 5 + col].is_zero() {
                return Err(Rejection::LaneOffset(row * 5 + col));
            }
        }
        if p.is_zero() {
            for col in [1, 3] {
                if !vals[row * 5 + col].is_zero() {
                    return Err(Rejection::AbsentNotZero(row * 5 + col));
                }
            }
        }
        if row >= 3 && p.is_one() && vals[(row - 1) * 5].is_zero() {
            return Err(Rejection::PresenceNotMonotone(row * 5));
        }
    }
    let (x_scale, v_scale) = (int(200), int(80));
    let (xf_net, vf_net) = (&vals[1], &vals[3]);
    let pos = |row: usize| -> (BigRational, BigRational) {
        if row == 0 {
            (&x_scale * xf_net, &v_scale * vf_net)
        } else {
            (
                &x_scale * (&vals[row * 5 + 1] + xf_net),
                &v_scale * (&vals[row * 5 + 3] + vf_net),
            )
        }
    };
    let l = q(c.l).ok_or(Rejection::Hback)?;
    for row in 2..5 {
        if vals[row * 5].is_one() {
            let (xk, vk) = pos(row);
            let (xp, vp) = pos(row - 1);
            if xk < xp + &l || vk < vp {
                return Err(Rejection::Ordering(row * 5));
            }
        }
    }
    let (xf, vf) = pos(0);
    let (xl, vl) = pos(1);
    if hback_exact(c, &xf, &vf, &xl, &vl) {
        Ok(())
    } else {
        Err(Rejection::Hback)
    }
}

/// An accepted initial condition: the reset seed and the observation the NN sees.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InitialState {
    pub seed: u64,
    pub obs: [f64; 25],
}

/// Statistics of a sampling run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SamplerStats {
    pub proposals: u64,
    pub accepted: u64,
}

fn widen(obs: &Observation) -> [f64; 25] {
    obs.map(|v| v as f64)
}

/// The paper's evaluation sampler: reset highway-env scenes (typically at reduced density)
/// for seeds `first_seed, first_seed + 1, ...` and keep those whose observation satisfies
/// [`check_observation`], until `n` are found or `max_proposals` seeds were tried.
pub fn rejection_sample(
    cfg: &EnvConfig,
    consts: &DlConstants,
    first_seed: u64,
    n: usize,
    max_proposals: u64,
) -> Result<(Vec<InitialState>, SamplerStats), crate::EnvError> {
    rejection_sample_by(cfg, first_seed, n, max_proposals, |obs| {
        check_observation(consts, &widen(obs)).is_ok()
    })
}

/// The rejection loop with another acceptance rule: `reset()` scenes of `cfg` for seeds
/// `first_seed, first_seed + 1, ...`, keeping those whose observation `accept`s, until `n` are
/// found or `max_proposals` seeds were tried.
pub fn rejection_sample_by(
    cfg: &EnvConfig,
    first_seed: u64,
    n: usize,
    max_proposals: u64,
    mut accept: impl FnMut(&Observation) -> bool,
) -> Result<(Vec<InitialState>, SamplerStats), crate::EnvError> {
    let mut env = HighwayEnv::new(cfg.clone())?;
    let mut out = Vec::with_capacity(n);
    let mut stats = SamplerStats::default();
    let mut seed = first_seed;
    while out.len() < n && stats.proposals < max_proposals {
        let obs = env.reset(seed);
        stats.proposals += 1;
        if accept(&obs) {
            out.push(InitialState {
                seed,
                obs: widen(&obs),
            });
            stats.accepted += 1;
        }
        seed = seed.wrapping_add(1);
    }
    Ok((out, stats))
}

/// Draws observations directly from the invariant set (no rejection loop over scenes):
/// leader speed, then an ego speed for which a gap within the 200 m perception range is
/// admissible, then the gap above the Hback bound, then up to 3 further ordered cars.
/// Values are rounded to f32 (what the NN reads) and kept 1 mm / 0.1 mm/s inside the
/// bounds so that the rounding cannot leave the set; the exact check confirms each draw
/// (a failure would be re-drawn and counted in `proposals - accepted`).
pub struct DirectSampler {
    rng: Pcg64,
    consts: DlConstants,
    pub stats: SamplerStats,
}

impl DirectSampler {
    pub fn new(seed: u64, consts: DlConstants) -> Self {
        DirectSampler {
            rng: Pcg64::from_seed(seed),
            consts,
            stats: SamplerStats::default(),
        }
    }

    fn propose(&mut self) -> [f64; 25] {
        let c = self.consts;
        let margin_x = 1e-3;
        let v_top = c.v_max - 1e-4;
        let range = 200.0 - 2.0 * margin_x;
        let r = &mut self.rng;
        let vl = r.uniform(0.0, v_top);
        // Largest vf with vf^2/(2 Bmin) + L < range + vl^2/(2 Bmax).
        let vf_cap = (2.0 * c.b_min * (range - c.l - margin_x + vl * vl / (2.0 * c.b_max))).sqrt();
        let vf = r.uniform(0.0, vf_cap.min(v_top));
        let d_min =
            c.l.max(c.l + vf * vf / (2.0 * c.b_min) - vl * vl / (2.0 * c.b_max)) + margin_x;
        let d = r.uniform(d_min, range.max(d_min));
        let xf = 200.0 * r.uniform(0.0, 1.0);
        let mut obs = [0.0f64; 25];
        let f32v = |x: f64| x as f32 as f64;
        obs[0] = 1.0;
        obs[1] = f32v(xf / 200.0);
        obs[3] = f32v(vf / 80.0);
        obs[5] = 1.0;
        obs[6] = f32v(d / 200.0);
        obs[8] = f32v((vl - vf) / 80.0);
        let extra = (r.next_u64() % 4) as usize;
        let (mut x_prev, mut v_prev) = (xf + d, vl);
        for row in 2..2 + extra {
            let lo = x_prev + c.l + margin_x;
            let hi = xf + range;
            if lo >= hi || v_prev >= v_top {
                break;
            }
            let x = r.uniform(lo, hi);
            let v = r.uniform(v_prev, v_top);
            obs[row * 5] = 1.0;
            obs[row * 5 + 1] = f32v((x - xf) / 200.0);
            obs[row * 5 + 3] = f32v((v - vf) / 80.0);
            (x_prev, v_prev) = (x, v);
        }
        obs
    }

    /// The next observation inside the invariant (decided exactly).
    pub fn sample(&mut self) -> [f64; 25] {
        loop {
            let obs = self.propose();
            self.stats.proposals += 1;
            if check_observation(&self.consts, &obs).is_ok() {
                self.stats.accepted += 1;
                return obs;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hback_boundaries_are_exact() {
        let c = DlConstants::paper(5.0);
        // Equal speeds: Hback is xf + L < xl (strict) plus xf + L <= xl.
        assert!(!hback(&c, 0.0, 10.0, 5.0, 10.0));
        assert!(hback(&c, 0.0, 10.0, 5.0 + 1e-12, 10.0));
        assert!(hback(&c, 0.0, 0.0, 5.0 + f64::EPSILON * 8.0, 0.0));
        // Speed bounds.
        assert!(!hback(&c, 0.0, -1e-300, 100.0, 0.0));
        assert!(!hback(&c, 0.0, 40.00000000000001, 1000.0, 0.0));
        assert!(hback(&c, 0.0, 40.0, 1000.0, 40.0));
        assert!(!hback(&c, 0.0, f64::NAN, 1000.0, 0.0));
        // Bmin = 3: vf = 30 needs xl > 150 + 5 when the leader stands.
        let c3 = DlConstants::paper(3.0);
        assert!(!hback(&c3, 0.0, 30.0, 155.0, 0.0));
        assert!(hback(&c3, 0.0, 30.0, 155.000000001, 0.0));
    }

    #[test]
    fn direct_sampler_stays_inside() {
        for b_min in [3.0, 5.0] {
            let consts = DlConstants::paper(b_min);
            let mut s = DirectSampler::new(1, consts);
            for _ in 0..300 {
                let obs = s.sample();
                assert_eq!(check_observation(&consts, &obs), Ok(()));
                assert!(obs.iter().all(|v| (*v as f32) as f64 == *v), "f32 values");
            }
            assert_eq!(
                s.stats.proposals, s.stats.accepted,
                "no draw should need a retry"
            );
        }
    }

    #[test]
    fn check_observation_rejects_each_violation() {
        let c = DlConstants::paper(5.0);
        let mut ok = [0.0; 25];
        ok[0] = 1.0;
        ok[1] = 0.5;
        ok[3] = 0.25;
        ok[5] = 1.0;
        ok[6] = 0.2;
        ok[8] = 0.0;
        assert_eq!(check_observation(&c, &ok), Ok(()));
        let mut o = ok;
        o[6] = 0.02; // 4 m bumper distance: xf + L > xl
        assert_eq!(check_observation(&c, &o), Err(Rejection::Hback));
        let mut o = ok;
        o[10] = 1.0;
        o[11] = 0.21; // car 3 only 2 m ahead of the leader
        assert_eq!(check_observation(&c, &o), Err(Rejection::Ordering(10)));
        let mut o = ok;
        o[15] = 1.0;
        o[16] = 0.5;
        assert_eq!(
            check_observation(&c, &o),
            Err(Rejection::PresenceNotMonotone(15))
        );
        let mut o = ok;
        o[2] = 0.25;
        assert_eq!(check_observation(&c, &o), Err(Rejection::LaneOffset(2)));
        let mut o = ok;
        o[1] = -0.1;
        assert_eq!(check_observation(&c, &o), Err(Rejection::OutOfBox(1)));
    }
}
