//! The exploration schedule: SB3's `get_linear_fn(start, end, fraction)` on the training
//! progress `t / total`.

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearEpsilon {
    pub start: f64,
    pub end: f64,
    /// Fraction of the run over which epsilon falls from `start` to `end`.
    pub fraction: f64,
    pub total_steps: u64,
}

impl LinearEpsilon {
    /// Epsilon after `t` environment steps.
    pub fn value(&self, t: u64) -> f64 {
        let progress = t as f64 / self.total_steps as f64;
        if progress > self.fraction {
            self.end
        } else {
            self.start + progress * (self.end - self.start) / self.fraction
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_schedule() {
        let s = LinearEpsilon {
            start: 1.0,
            end: 0.05,
            fraction: 0.3,
            total_steps: 40_000,
        };
        assert_eq!(s.value(0), 1.0);
        // Half way through the 12,000 decay steps: (1 + 0.05) / 2.
        assert!((s.value(6_000) - 0.525).abs() < 1e-12);
        assert!((s.value(12_000) - 0.05).abs() < 1e-12);
        assert_eq!(s.value(12_001), 0.05);
        assert_eq!(s.value(40_000), 0.05);
        // Monotone non-increasing.
        let mut prev = f64::INFINITY;
        for t in (0..=40_000).step_by(97) {
            let v = s.value(t);
            assert!(v <= prev && (0.05..=1.0).contains(&v));
            prev = v;
        }
    }
}
