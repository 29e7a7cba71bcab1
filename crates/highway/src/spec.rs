//! The ABZ-spec physics (what the dL model assumes): speeds clamped exactly to [0, V] inside
//! the sub-step, constant acceleration per sub-step, and either the closed-form integrator
//! or explicit Euler.
//!
//! Floats enter here as the simulation state, like in highway-env; nothing safety-relevant
//! is concluded from them (the dL invariant is checked exactly in [`crate::invariant`]).

use crate::config::Integrator;

/// Motion of one car over `[0, h]` with constant commanded acceleration `a`, speed clamped
/// to `[0, v_max]` at the exact time the bound is reached. `v` must lie in `[0, v_max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub x: f64,
    pub v: f64,
    pub a: f64,
    pub v_max: f64,
}

impl Segment {
    /// Time at which the speed reaches its clamp (`f64::INFINITY` if never).
    #[inline]
    pub fn clamp_time(&self) -> f64 {
        if self.a < 0.0 {
            self.v / -self.a
        } else if self.a > 0.0 {
            (self.v_max - self.v) / self.a
        } else {
            f64::INFINITY
        }
    }

    /// Exact position at time `t >= 0`.
    #[inline]
    pub fn position(&self, t: f64) -> f64 {
        let tc = self.clamp_time();
        if t <= tc {
            self.x + self.v * t + 0.5 * self.a * t * t
        } else {
            let v_end = if self.a < 0.0 { 0.0 } else { self.v_max };
            self.x + self.v * tc + 0.5 * self.a * tc * tc + v_end * (t - tc)
        }
    }

    /// Exact speed at time `t >= 0`, clamped to `[0, v_max]`.
    #[inline]
    pub fn speed(&self, t: f64) -> f64 {
        (self.v + self.a * t).clamp(0.0, self.v_max)
    }
}

/// One sub-step of length `h`: returns the new (x, v).
#[inline]
pub fn integrate(seg: &Segment, h: f64, integrator: Integrator) -> (f64, f64) {
    match integrator {
        Integrator::Exact => (seg.position(h), seg.speed(h)),
        Integrator::Euler => (seg.x + seg.v * h, seg.speed(h)),
    }
}

/// Smallest bumper gap `x_front(t) - x_rear(t) - length` over `t in [0, h]`.
///
/// For the exact integrator the trajectories are piecewise quadratic (one break each, at
/// the clamp time), so the minimum is at an end point, a break, or where the relative
/// speed vanishes inside a piece. Euler positions are linear in t inside a sub-step, so
/// the end points suffice.
pub fn min_gap(
    rear: &Segment,
    front: &Segment,
    h: f64,
    length: f64,
    integrator: Integrator,
) -> f64 {
    let end = {
        let (xr, _) = integrate(rear, h, integrator);
        let (xf, _) = integrate(front, h, integrator);
        xf - xr - length
    };
    let start = front.x - rear.x - length;
    let mut best = start.min(end);
    if integrator == Integrator::Euler {
        return best;
    }
    let gap = |t: f64| front.position(t) - rear.position(t) - length;
    let (tr, tf) = (rear.clamp_time(), front.clamp_time());
    let mut breaks = [0.0, tr.min(h), tf.min(h), h];
    breaks.sort_by(f64::total_cmp);
    for w in breaks.windows(2) {
        let (ta, tb) = (w[0], w[1]);
        if tb <= ta {
            continue;
        }
        best = best.min(gap(tb));
        let mid = 0.5 * (ta + tb);
        let acc = |s: &Segment, t: f64| if t < s.clamp_time() { s.a } else { 0.0 };
        let rel_acc = acc(front, mid) - acc(rear, mid);
        if rel_acc != 0.0 {
            let rel_v = front.speed(ta) - rear.speed(ta);
            let t0 = ta - rel_v / rel_acc;
            if t0 > ta && t0 < tb {
                best = best.min(gap(t0));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn braking_stops_exactly() {
        let s = Segment {
            x: 0.0,
            v: 7.0,
            a: -5.0,
            v_max: 40.0,
        };
        let (x, v) = integrate(&s, 2.0, Integrator::Exact);
        assert_eq!(v, 0.0);
        assert!((x - 49.0 / 10.0).abs() < 1e-12);
    }

    #[test]
    fn min_gap_sees_inside_the_substep() {
        // The rear car closes in, then the front car pulls away: the minimum is inside.
        let rear = Segment {
            x: 0.0,
            v: 20.0,
            a: 0.0,
            v_max: 40.0,
        };
        let front = Segment {
            x: 6.0,
            v: 10.0,
            a: 20.0,
            v_max: 40.0,
        };
        // rel speed zero at t = 0.5: gap = 1 - 10*0.5 + 10*0.25 = -1.5
        let g = min_gap(&rear, &front, 1.0, 5.0, Integrator::Exact);
        assert!((g + 1.5).abs() < 1e-12, "{g}");
        // Euler moves both cars with their old speeds: 6 + 10 - 20 - 5 at the end.
        let ge = min_gap(&rear, &front, 1.0, 5.0, Integrator::Euler);
        assert_eq!(ge, -9.0);
    }
}
