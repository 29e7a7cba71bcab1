//! numpy's `SeedSequence` + `PCG64` + `Generator.uniform`, bit for bit.
//!
//! gymnasium's `reset(seed=s)` builds `Generator(PCG64(SeedSequence(s)))` (the same as
//! `np.random.default_rng(s)`), and highway-env draws every random number of a scene from it.
//! Reproducing the scene draw for draw therefore needs exactly this generator; the
//! constants and the order of operations follow numpy's C sources as summarised in
//! `shared/research/highway-env.md` §6.

const MASK32: u64 = 0xFFFF_FFFF;
const PCG_MULT: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

/// `SeedSequence(entropy).generate_state(n_words64, uint64)` with numpy's pool size 4.
pub fn seed_sequence_state(seed: u64, out: &mut [u64]) {
    const POOL: usize = 4;
    // The entropy is the integer's little-endian u32 words; 0 gives the single word 0.
    let mut entropy = [0u32; 2];
    let mut n_entropy = 0;
    let mut s = seed;
    loop {
        entropy[n_entropy] = (s & MASK32) as u32;
        n_entropy += 1;
        s >>= 32;
        if s == 0 {
            break;
        }
    }
    let mut hash_const: u32 = 0x43B0_D7E5;
    let mut hashmix = |value: u32| -> u32 {
        let mut v = value ^ hash_const;
        hash_const = hash_const.wrapping_mul(0x931E_8875);
        v = v.wrapping_mul(hash_const);
        v ^ (v >> 16)
    };
    let mix = |x: u32, y: u32| -> u32 {
        let r = 0xCA01_F9DDu32
            .wrapping_mul(x)
            .wrapping_sub(0x4973_F715u32.wrapping_mul(y));
        r ^ (r >> 16)
    };
    let mut pool = [0u32; POOL];
    for (i, slot) in pool.iter_mut().enumerate() {
        *slot = hashmix(if i < n_entropy { entropy[i] } else { 0 });
    }
    for src in 0..POOL {
        for dst in 0..POOL {
            if src != dst {
                let h = hashmix(pool[src]);
                pool[dst] = mix(pool[dst], h);
            }
        }
    }
    // A u64 seed has at most 2 words, so no entropy beyond the pool is ever mixed in.
    let mut h_b: u32 = 0x8B51_F9DD;
    let mut word = |i: usize| -> u32 {
        let mut v = pool[i % POOL] ^ h_b;
        h_b = h_b.wrapping_mul(0x58F3_8DED);
        v = v.wrapping_mul(h_b);
        v ^ (v >> 16)
    };
    for (k, o) in out.iter_mut().enumerate() {
        let lo = word(2 * k) as u64;
        let hi = word(2 * k + 1) as u64;
        *o = lo | (hi << 32);
    }
}

/// numpy's PCG64 (XSL-RR 128/64) bit generator.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
}

impl Pcg64 {
    /// `PCG64(SeedSequence(seed))`, i.e. what `np.random.default_rng(seed)` holds.
    pub fn from_seed(seed: u64) -> Self {
        let mut w = [0u64; 4];
        seed_sequence_state(seed, &mut w);
        let initstate = ((w[0] as u128) << 64) | w[1] as u128;
        let initseq = ((w[2] as u128) << 64) | w[3] as u128;
        let mut rng = Pcg64 {
            state: 0,
            inc: (initseq << 1) | 1,
        };
        rng.advance_state();
        rng.state = rng.state.wrapping_add(initstate);
        rng.advance_state();
        rng
    }

    /// The raw 128-bit state and increment (for comparison with numpy's `bit_generator.state`).
    pub fn state(&self) -> (u128, u128) {
        (self.state, self.inc)
    }

    #[inline]
    fn advance_state(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// Next 64-bit output, computed on the advanced state.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.advance_state();
        let hi = (self.state >> 64) as u64;
        let lo = self.state as u64;
        (hi ^ lo).rotate_right((hi >> 58) as u32)
    }

    /// numpy's `next_double`: 53 random bits scaled into [0, 1).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// `Generator.uniform(low, high)` for scalars: `low + (high - low) * next_double`.
    #[inline]
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.next_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_42_state_matches_numpy() {
        // Values from `np.random.default_rng(42).bit_generator.state` (research note §6).
        let rng = Pcg64::from_seed(42);
        assert_eq!(rng.state().0, 274674114334540486603088602300644985544u128);
        assert_eq!(rng.state().1, 332724090758049132448979897138935081983u128);
    }

    #[test]
    fn raw_outputs_match_numpy() {
        // `g = np.random.default_rng(s)`: state, inc, two `random_raw()` and one `uniform(0.9, 1.1)`
        // (numpy 2.4.6), covering 1-word, 2-word and all-ones seeds.
        let cases: [(u64, u128, u128, [u64; 2], f64); 5] = [
            (
                0,
                35399562948360463058890781895381311971,
                87136372517582989555478159403783844777,
                [11749869230777074271, 4976686463289251617],
                0.908194704787239,
            ),
            (
                1,
                207833532711051698738587646355624148094,
                194290289479364712180083596243593368443,
                [9441442522235856127, 17532960557476522086],
                0.9288319225439268,
            ),
            (
                42,
                274674114334540486603088602300644985544,
                332724090758049132448979897138935081983,
                [14276969152011380360, 8095878257575067585],
                1.0717195839822766,
            ),
            (
                (1 << 40) + 5,
                289036690534530382777399946608278691974,
                98755121493911270050649344586142809511,
                [87427594128977387, 6872972437549564694],
                1.017445885339554,
            ),
            (
                u64::MAX,
                294777589713777894971777624378622791088,
                73721096341569855656437781216719622637,
                [12544278110101001871, 15593249672699323225],
                0.901480616319852,
            ),
        ];
        for (seed, state, inc, raw, u) in cases {
            let mut g = Pcg64::from_seed(seed);
            assert_eq!(g.state(), (state, inc), "seed {seed}");
            assert_eq!([g.next_u64(), g.next_u64()], raw, "seed {seed}");
            assert_eq!(g.uniform(0.9, 1.1), u, "seed {seed}");
        }
    }

    #[test]
    fn different_seeds_give_different_streams() {
        let mut a = Pcg64::from_seed(0);
        let mut b = Pcg64::from_seed(1);
        assert_ne!(a.next_u64(), b.next_u64());
        let mut c = Pcg64::from_seed(1 << 40);
        let mut d = Pcg64::from_seed(1 << 8);
        assert_ne!(c.next_u64(), d.next_u64());
    }

    #[test]
    fn uniform_stays_in_range() {
        let mut r = Pcg64::from_seed(7);
        for _ in 0..10_000 {
            let u = r.uniform(0.9, 1.1);
            assert!((0.9..1.1).contains(&u));
        }
    }
}
