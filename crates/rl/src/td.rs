//! The DQN temporal-difference target `y = r + gamma * (1 - done) * max_a' Q_target(s', a')`.

/// `next_q` holds the target network's Q-values row by row (`n_actions` per transition).
pub fn td_targets(
    rewards: &[f32],
    dones: &[f32],
    next_q: &[f32],
    n_actions: usize,
    gamma: f32,
) -> Vec<f32> {
    assert_eq!(rewards.len(), dones.len());
    assert_eq!(next_q.len(), rewards.len() * n_actions);
    rewards
        .iter()
        .zip(dones)
        .zip(next_q.chunks_exact(n_actions))
        .map(|((&r, &d), q)| {
            let best = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            r + gamma * (1.0 - d) * best
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_example() {
        // Transition 1: r = 0.5, not done, max Q' = 2.0: 0.5 + 0.9 * 2.0 = 2.3.
        // Transition 2: r = 1.0, done: the bootstrap term vanishes: 1.0.
        // Transition 3: r = -0.25, not done, Q' all negative, max = -0.5: -0.25 - 0.45 = -0.7.
        let y = td_targets(
            &[0.5, 1.0, -0.25],
            &[0.0, 1.0, 0.0],
            &[1.0, 2.0, -3.0, 10.0, 10.0, 10.0, -1.0, -0.5, -2.0],
            3,
            0.9,
        );
        let want = [2.3f32, 1.0, -0.7];
        for (a, b) in y.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{y:?}");
        }
        // gamma = 0.8 (the case-study scripts' value): 0.5 + 0.8 * 2.0 = 2.1.
        let y = td_targets(&[0.5], &[0.0], &[1.0, 2.0, -3.0], 3, 0.8);
        assert!((y[0] - 2.1).abs() < 1e-6);
    }
}
