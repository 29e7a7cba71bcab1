//! Uniform experience replay: a ring buffer of transitions, sampled with replacement (as
//! Stable-Baselines3's `ReplayBuffer.sample`).

use highway::rng::Pcg64;

/// One environment transition. `terminated` is the environment's own end (a crash): only it
/// stops bootstrapping; a time-limit truncation still bootstraps from `next_obs`, as SB3 does
/// with `handle_timeout_termination`.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    pub obs: [f32; 25],
    pub action: u32,
    pub reward: f32,
    pub next_obs: [f32; 25],
    pub terminated: bool,
}

/// A sampled minibatch in row-major arrays, ready to become tensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Batch {
    pub obs: Vec<f32>,
    pub actions: Vec<u32>,
    pub rewards: Vec<f32>,
    pub next_obs: Vec<f32>,
    /// 1.0 where the transition terminated, else 0.0.
    pub dones: Vec<f32>,
}

impl Batch {
    pub fn len(&self) -> usize {
        self.actions.len()
    }
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

pub struct ReplayBuffer {
    capacity: usize,
    items: Vec<Transition>,
    /// Where the next push goes once the buffer is full (the oldest transition).
    next: usize,
}

/// A uniform index in `0..n` (n > 0) by the multiply-shift method; its bias, at most n / 2^64,
/// is irrelevant for sampling.
pub fn uniform_index(rng: &mut Pcg64, n: usize) -> usize {
    ((rng.next_u64() as u128 * n as u128) >> 64) as usize
}

impl ReplayBuffer {
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        ReplayBuffer {
            capacity,
            items: Vec::with_capacity(capacity.min(1 << 20)),
            next: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Adds a transition, overwriting the oldest one when full.
    pub fn push(&mut self, t: Transition) {
        if self.items.len() < self.capacity {
            self.items.push(t);
        } else {
            self.items[self.next] = t;
            self.next = (self.next + 1) % self.capacity;
        }
    }

    /// The stored transition at slot `i` (slot order, not age order).
    pub fn get(&self, i: usize) -> &Transition {
        &self.items[i]
    }

    /// `batch_size` transitions drawn uniformly with replacement. Panics on an empty buffer.
    pub fn sample(&self, batch_size: usize, rng: &mut Pcg64) -> Batch {
        assert!(!self.items.is_empty(), "sampling an empty replay buffer");
        let mut b = Batch {
            obs: Vec::with_capacity(batch_size * 25),
            actions: Vec::with_capacity(batch_size),
            rewards: Vec::with_capacity(batch_size),
            next_obs: Vec::with_capacity(batch_size * 25),
            dones: Vec::with_capacity(batch_size),
        };
        for _ in 0..batch_size {
            let t = &self.items[uniform_index(rng, self.items.len())];
            b.obs.extend_from_slice(&t.obs);
            b.actions.push(t.action);
            b.rewards.push(t.reward);
            b.next_obs.extend_from_slice(&t.next_obs);
            b.dones.push(if t.terminated { 1.0 } else { 0.0 });
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tr(k: u32) -> Transition {
        Transition {
            obs: [k as f32; 25],
            action: k % 3,
            reward: k as f32,
            next_obs: [k as f32 + 0.5; 25],
            terminated: k.is_multiple_of(2),
        }
    }

    proptest! {
        /// After any number of pushes the buffer holds exactly the newest `capacity` ones.
        #[test]
        fn keeps_the_newest(capacity in 1usize..40, pushes in 0u32..200) {
            let mut b = ReplayBuffer::new(capacity);
            for k in 0..pushes {
                b.push(tr(k));
            }
            prop_assert_eq!(b.len(), (pushes as usize).min(capacity));
            let mut held: Vec<u32> = (0..b.len()).map(|i| b.get(i).reward as u32).collect();
            held.sort_unstable();
            let want: Vec<u32> = (pushes.saturating_sub(capacity as u32)..pushes).collect();
            prop_assert_eq!(held, want);
        }
    }

    #[test]
    fn samples_are_stored_transitions_with_matching_fields() {
        let mut b = ReplayBuffer::new(10);
        for k in 0..25 {
            b.push(tr(k));
        }
        let mut rng = Pcg64::from_seed(3);
        let s = b.sample(64, &mut rng);
        assert_eq!(s.len(), 64);
        assert_eq!(s.obs.len(), 64 * 25);
        for i in 0..64 {
            let k = s.rewards[i] as u32;
            assert!((15..25).contains(&k), "sampled an evicted transition {k}");
            assert_eq!(s.actions[i], k % 3);
            assert_eq!(s.dones[i], if k.is_multiple_of(2) { 1.0 } else { 0.0 });
            assert!(s.obs[i * 25..(i + 1) * 25].iter().all(|&v| v == k as f32));
            assert!(s.next_obs[i * 25..(i + 1) * 25]
                .iter()
                .all(|&v| v == k as f32 + 0.5));
        }
    }

    #[test]
    fn sampling_is_roughly_uniform_and_seeded() {
        let mut b = ReplayBuffer::new(8);
        for k in 0..8 {
            b.push(tr(k));
        }
        let mut rng = Pcg64::from_seed(11);
        let mut counts = [0u32; 8];
        let s = b.sample(80_000, &mut rng);
        for r in &s.rewards {
            counts[*r as usize] += 1;
        }
        // Each slot expects 10,000 draws (sd about 94): a 6-sigma band.
        for c in counts {
            assert!((9_430..=10_570).contains(&c), "{counts:?}");
        }
        let again = b.sample(80_000, &mut Pcg64::from_seed(11));
        assert_eq!(s, again);
    }
}
