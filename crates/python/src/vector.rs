//! N environments stepped across threads into preallocated flat buffers, with gymnasium's
//! NEXT_STEP autoreset: the step after an episode ends resets that environment (its action is
//! ignored; reward 0, not terminated, not truncated, the reset observation), so that every
//! step returns N rows without Python per environment.
//!
//! Each environment depends only on its own seed, so the trajectories are the same for every
//! thread count. Seeding as gymnasium's vector environments: `reset(seed)` seeds environment
//! `i` with `seed + i`; an autoreset continues the environment's stream (`Single::reset(None)`).

use crate::single::Single;
use crate::spin_pool::SpinPool;
use crate::GlueError;
use highway::EnvConfig;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The output rows of one step, one entry (or 25 for `obs`) per environment.
pub struct Buffers<'a> {
    pub obs: &'a mut [f32],
    pub reward: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    /// `info["speed"]`: the ego's speed after the step (or the reset).
    pub speed: &'a mut [f64],
    /// `info["crashed"]`.
    pub crashed: &'a mut [bool],
    /// NEXT_STEP: whether this step reset the environment (its action was ignored).
    /// Same-step: whether the environment was reset right after this step ended its episode.
    pub reset: &'a mut [bool],
    /// Same-step only: the last observation of an episode that this step ended (the `obs` row
    /// then holds the next episode's first observation), as SB3's `terminal_observation`.
    pub final_obs: &'a mut [f32],
}

impl<'a> Buffers<'a> {
    /// The rows of the first `k` environments and those of the rest.
    fn split_at(self, k: usize) -> (Buffers<'a>, Buffers<'a>) {
        let (obs, obs1) = self.obs.split_at_mut(25 * k);
        let (reward, reward1) = self.reward.split_at_mut(k);
        let (terminated, terminated1) = self.terminated.split_at_mut(k);
        let (truncated, truncated1) = self.truncated.split_at_mut(k);
        let (speed, speed1) = self.speed.split_at_mut(k);
        let (crashed, crashed1) = self.crashed.split_at_mut(k);
        let (reset, reset1) = self.reset.split_at_mut(k);
        let (final_obs, final_obs1) = self.final_obs.split_at_mut(25 * k);
        (
            Buffers {
                obs,
                reward,
                terminated,
                truncated,
                speed,
                crashed,
                reset,
                final_obs,
            },
            Buffers {
                obs: obs1,
                reward: reward1,
                terminated: terminated1,
                truncated: truncated1,
                speed: speed1,
                crashed: crashed1,
                reset: reset1,
                final_obs: final_obs1,
            },
        )
    }
}

struct Slot {
    env: Single,
    /// The previous step ended the episode: the next step resets.
    needs_reset: bool,
}

/// Which threads help the calling one step the environments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Workers {
    /// [`SpinPool`]: helpers that spin between calls (the default; see its module for why).
    Spin,
    /// A rayon pool: the reference the spinning helpers are checked against.
    Rayon,
}

enum Pool {
    Spin(SpinPool),
    Rayon(rayon::ThreadPool),
}

pub struct VectorEnv {
    slots: Vec<Slot>,
    /// The worker threads besides the calling one (`None` for one thread: the caller steps
    /// every environment).
    pool: Option<Pool>,
    threads: usize,
    n_actions: usize,
    is_reset: bool,
    /// SB3's autoreset instead of gymnasium's NEXT_STEP (see [`Buffers::final_obs`]).
    same_step: bool,
}

impl VectorEnv {
    /// `num_envs` copies of `cfg`, stepped on `threads` threads (0: one per core).
    pub fn new(cfg: &EnvConfig, num_envs: usize, threads: usize) -> Result<Self, GlueError> {
        Self::with_workers(cfg, num_envs, threads, Workers::Spin)
    }

    /// [`VectorEnv::new`] with a choice of helper threads.
    pub fn with_workers(
        cfg: &EnvConfig,
        num_envs: usize,
        threads: usize,
        workers: Workers,
    ) -> Result<Self, GlueError> {
        if num_envs == 0 {
            return Err(GlueError::value("num_envs must be at least 1"));
        }
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads
        }
        .min(num_envs);
        let cannot = |e: &dyn std::fmt::Display| {
            GlueError::runtime(format!("cannot start worker threads: {e}"))
        };
        let pool = match workers {
            _ if threads <= 1 => None,
            Workers::Spin => Some(Pool::Spin(
                SpinPool::new(threads - 1).map_err(|e| cannot(&e))?,
            )),
            Workers::Rayon => Some(Pool::Rayon(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads - 1)
                    .build()
                    .map_err(|e| cannot(&e))?,
            )),
        };
        let slots = (0..num_envs)
            .map(|_| {
                Ok(Slot {
                    env: Single::new(cfg.clone())?,
                    needs_reset: false,
                })
            })
            .collect::<Result<Vec<_>, GlueError>>()?;
        let n_actions = slots[0].env.n_actions();
        Ok(VectorEnv {
            slots,
            pool,
            threads,
            n_actions,
            is_reset: false,
            same_step: false,
        })
    }

    /// Resets an environment in the step that ends its episode (SB3's `VecEnv` semantics)
    /// instead of in the next one (gymnasium's NEXT_STEP, the default).
    pub fn set_same_step_autoreset(&mut self, on: bool) {
        self.same_step = on;
    }

    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }
    pub fn threads(&self) -> usize {
        self.threads
    }
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// Resets every environment: with `seeds` (one per environment) or without (a first reset
    /// without seeds draws one base seed from the operating system and seeds `base + i`).
    pub fn reset(&mut self, seeds: Option<&[u64]>, obs: &mut [f32]) -> Result<(), GlueError> {
        let n = self.slots.len();
        if obs.len() != n * 25 {
            return Err(GlueError::value(format!(
                "observation buffer has {} values, need {}",
                obs.len(),
                n * 25
            )));
        }
        let owned: Vec<Option<u64>> = match seeds {
            Some(s) if s.len() != n => {
                return Err(GlueError::value(format!(
                    "expected {n} seeds (one per environment), got {}",
                    s.len()
                )))
            }
            Some(s) => s.iter().map(|&x| Some(x)).collect(),
            None if !self.is_reset => {
                let base = crate::single::entropy_seed();
                (0..n as u64).map(|i| Some(base.wrapping_add(i))).collect()
            }
            None => vec![None; n],
        };
        for ((slot, seed), row) in self.slots.iter_mut().zip(owned).zip(obs.chunks_mut(25)) {
            row.copy_from_slice(&slot.env.reset(seed, None)?);
            slot.needs_reset = false;
        }
        self.is_reset = true;
        Ok(())
    }

    /// One step of every environment. Actions are checked before any environment moves, so an
    /// error leaves the state as it was.
    pub fn step(&mut self, actions: &[i64], out: Buffers) -> Result<(), GlueError> {
        let n = self.slots.len();
        if !self.is_reset {
            return Err(GlueError::value(highway::EnvError::NotReset.to_string()));
        }
        if actions.len() != n {
            return Err(GlueError::value(format!(
                "expected {n} actions (one per environment), got {}",
                actions.len()
            )));
        }
        let lens = [
            out.reward.len(),
            out.terminated.len(),
            out.truncated.len(),
            out.speed.len(),
            out.crashed.len(),
            out.reset.len(),
        ];
        if out.obs.len() != 25 * n || out.final_obs.len() != 25 * n || lens.iter().any(|&l| l != n)
        {
            return Err(GlueError::value("output buffers do not match num_envs"));
        }
        for (i, &a) in actions.iter().enumerate() {
            if a < 0 || a as u64 >= self.n_actions as u64 {
                return Err(GlueError::value(format!(
                    "environment {i}: {}",
                    crate::single::action_index(
                        &crate::single::ActionValue::Int(a as i128),
                        self.n_actions
                    )
                    .unwrap_err()
                )));
            }
        }
        // Work items of a few environments each, several per thread, taken in turn by whichever
        // thread is free (the calling thread included), so that a thread the operating system
        // holds back, or a worker still waking up, has its share taken by the others instead
        // of delaying the whole step.
        let chunk = n.div_ceil(4 * self.threads).max(4);
        let mut work = Vec::with_capacity(n.div_ceil(chunk));
        let (mut slots, mut acts, mut rest) = (&mut self.slots[..], actions, out);
        while !slots.is_empty() {
            let k = chunk.min(slots.len());
            let (s0, s1) = slots.split_at_mut(k);
            let (a0, a1) = acts.split_at(k);
            let (b0, b1) = rest.split_at(k);
            work.push(Mutex::new(Some(Chunk {
                slots: s0,
                actions: a0,
                out: b0,
            })));
            (slots, acts, rest) = (s1, a1, b1);
        }
        let same_step = self.same_step;
        let next = AtomicUsize::new(0);
        let first_error: Mutex<Option<(usize, GlueError)>> = Mutex::new(None);
        // Takes chunks until none is left; the first error (by chunk index) is kept, so the
        // error reported does not depend on the timing.
        let take_chunks = || loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(cell) = work.get(i) else { break };
            let Some(c) = cell.lock().expect("a chunk lock").take() else {
                continue;
            };
            if let Err(e) = c.step(same_step) {
                let mut first = first_error.lock().expect("the error lock");
                if first.as_ref().is_none_or(|(j, _)| i < *j) {
                    *first = Some((i, e));
                }
            }
        };
        match &self.pool {
            Some(Pool::Spin(pool)) => pool.run(&take_chunks),
            Some(Pool::Rayon(pool)) => pool.in_place_scope(|scope| {
                for _ in 0..pool.current_num_threads() {
                    scope.spawn(|_| take_chunks());
                }
                take_chunks();
            }),
            None => take_chunks(),
        }
        match first_error.into_inner().expect("the error lock") {
            Some((_, e)) => Err(e),
            None => Ok(()),
        }
    }
}

/// A few consecutive environments and their rows of the output buffers.
struct Chunk<'a> {
    slots: &'a mut [Slot],
    actions: &'a [i64],
    out: Buffers<'a>,
}

impl Chunk<'_> {
    /// Steps (or, after an episode's end, resets) each environment of the chunk.
    fn step(self, same_step: bool) -> Result<(), GlueError> {
        let Buffers {
            obs: o,
            reward: r,
            terminated: t,
            truncated: u,
            speed: v,
            crashed: c,
            reset: z,
            final_obs: f,
        } = self.out;
        for (i, slot) in self.slots.iter_mut().enumerate() {
            let row = &mut o[25 * i..25 * i + 25];
            if slot.needs_reset {
                row.copy_from_slice(&slot.env.reset(None, None)?);
                r[i] = 0.0;
                t[i] = false;
                u[i] = false;
                let ego = slot.env.env().cars()[0];
                v[i] = ego.v;
                c[i] = ego.crashed;
                z[i] = true;
                slot.needs_reset = false;
            } else {
                let res = slot.env.step(self.actions[i] as usize)?;
                row.copy_from_slice(&res.obs);
                r[i] = res.reward;
                t[i] = res.terminated;
                u[i] = res.truncated;
                v[i] = res.info.speed;
                c[i] = res.info.crashed;
                z[i] = false;
                slot.needs_reset = res.terminated || res.truncated;
                if same_step && slot.needs_reset {
                    f[25 * i..25 * i + 25].copy_from_slice(&res.obs);
                    row.copy_from_slice(&slot.env.reset(None, None)?);
                    z[i] = true;
                    slot.needs_reset = false;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Out {
        obs: Vec<f32>,
        reward: Vec<f64>,
        term: Vec<bool>,
        trunc: Vec<bool>,
        speed: Vec<f64>,
        crashed: Vec<bool>,
        reset: Vec<bool>,
        fin: Vec<f32>,
    }

    impl Out {
        fn new(n: usize) -> Self {
            Out {
                obs: vec![0.0; 25 * n],
                reward: vec![0.0; n],
                term: vec![false; n],
                trunc: vec![false; n],
                speed: vec![0.0; n],
                crashed: vec![false; n],
                reset: vec![false; n],
                fin: vec![0.0; 25 * n],
            }
        }
        fn buffers(&mut self) -> Buffers<'_> {
            Buffers {
                obs: &mut self.obs,
                reward: &mut self.reward,
                terminated: &mut self.term,
                truncated: &mut self.trunc,
                speed: &mut self.speed,
                crashed: &mut self.crashed,
                reset: &mut self.reset,
                final_obs: &mut self.fin,
            }
        }
    }

    fn short() -> EnvConfig {
        let mut c = EnvConfig::probe(15);
        c.duration = 5.0;
        c
    }

    /// The vector env equals N single environments stepped one by one, autoreset included,
    /// for 1, 2 and 3 threads, with spinning helpers and with rayon's.
    #[test]
    fn vector_equals_single_envs_for_every_thread_count() {
        let n = 5;
        let steps = 40;
        let action = |t: usize, i: usize| ((t * 7 + i * 3) % 3) as i64;
        // The reference: single environments with NEXT_STEP autoreset done by hand.
        let mut singles: Vec<Single> = (0..n).map(|_| Single::new(short()).unwrap()).collect();
        let mut want = Vec::new();
        let mut done = vec![false; n];
        let mut first = Vec::new();
        for (i, s) in singles.iter_mut().enumerate() {
            first.extend_from_slice(&s.reset(Some(10 + i as u64), None).unwrap());
        }
        for t in 0..steps {
            let mut row = Vec::new();
            for (i, s) in singles.iter_mut().enumerate() {
                if done[i] {
                    let o = s.reset(None, None).unwrap();
                    row.push((o, 0.0, false, false, true));
                    done[i] = false;
                } else {
                    let r = s.step(action(t, i) as usize).unwrap();
                    done[i] = r.terminated || r.truncated;
                    row.push((r.obs, r.reward, r.terminated, r.truncated, false));
                }
            }
            want.push(row);
        }
        assert!(
            want.iter().flatten().any(|r| r.4),
            "the run must include autoresets"
        );
        let runs = [1, 2, 3].map(|t| [(t, Workers::Spin), (t, Workers::Rayon)]);
        for (threads, workers) in runs.into_iter().flatten() {
            let mut v = VectorEnv::with_workers(&short(), n, threads, workers).unwrap();
            let mut out = Out::new(n);
            let seeds: Vec<u64> = (10..10 + n as u64).collect();
            v.reset(Some(&seeds), &mut out.obs).unwrap();
            assert_eq!(out.obs, first);
            for (t, row) in want.iter().enumerate() {
                let acts: Vec<i64> = (0..n).map(|i| action(t, i)).collect();
                v.step(&acts, out.buffers()).unwrap();
                for (i, w) in row.iter().enumerate() {
                    let at = format!("{workers:?}, {threads} threads, t {t} env {i}");
                    assert_eq!(&out.obs[25 * i..25 * i + 25], &w.0[..], "{at}");
                    assert_eq!(out.reward[i].to_bits(), w.1.to_bits());
                    assert_eq!((out.term[i], out.trunc[i], out.reset[i]), (w.2, w.3, w.4));
                }
            }
        }
    }

    #[test]
    fn bad_actions_move_nothing() {
        let mut v = VectorEnv::new(&short(), 2, 1).unwrap();
        let mut out = Out::new(2);
        let e = v.step(&[0, 0], out.buffers()).unwrap_err();
        assert_eq!(e.message, "step called before reset");
        v.reset(Some(&[1, 2]), &mut out.obs).unwrap();
        let before = out.obs.clone();
        let e = v.step(&[0, 3], out.buffers()).unwrap_err();
        assert_eq!(
            e.message,
            "environment 1: action 3 out of range: this action space has 3 actions (0..3)"
        );
        assert_eq!(out.obs, before);
        assert!(v.step(&[0], out.buffers()).is_err());
        assert!(VectorEnv::new(&short(), 0, 1).is_err());
    }

    /// Same-step autoreset (SB3): the step that ends an episode returns the next episode's first
    /// observation and keeps the last one in `final_obs`; the trajectories are the NEXT_STEP
    /// ones with the reset steps left out.
    #[test]
    fn same_step_autoreset_skips_the_reset_steps() {
        let n = 3;
        let mut next = VectorEnv::new(&short(), n, 2).unwrap();
        let mut same = VectorEnv::new(&short(), n, 2).unwrap();
        same.set_same_step_autoreset(true);
        let (mut a, mut b) = (Out::new(n), Out::new(n));
        next.reset(Some(&[4, 5, 6]), &mut a.obs).unwrap();
        same.reset(Some(&[4, 5, 6]), &mut b.obs).unwrap();
        let mut ended = 0;
        for _ in 0..12 {
            next.step(&[2, 2, 2], a.buffers()).unwrap();
            same.step(&[2, 2, 2], b.buffers()).unwrap();
            for i in 0..n {
                if b.reset[i] {
                    ended += 1;
                    assert!(b.term[i] || b.trunc[i]);
                    assert_eq!(&b.fin[25 * i..25 * i + 25], &a.obs[25 * i..25 * i + 25]);
                }
            }
            // Let NEXT_STEP catch up with its reset step where the same-step env reset.
            let catch_up: Vec<bool> = (0..n).map(|i| b.reset[i]).collect();
            if catch_up.iter().any(|&c| c) {
                next.step(&[2, 2, 2], a.buffers()).unwrap();
                for (i, _) in catch_up.iter().enumerate().filter(|(_, &c)| c) {
                    assert!(a.reset[i]);
                    assert_eq!(&a.obs[25 * i..25 * i + 25], &b.obs[25 * i..25 * i + 25]);
                }
                break;
            }
        }
        assert!(
            ended > 0,
            "an episode must end within 12 steps (duration 5 s)"
        );
    }
}
