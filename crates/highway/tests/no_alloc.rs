//! `step` must not allocate (a training loop calls it millions of times).

use highway::config::{ActionConfig, EnvConfig, Integrator, Physics, SpecConfig};
use highway::HighwayEnv;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    // Per thread, so allocations of the test harness's other threads do not count.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_does_not_allocate() {
    let configs = [
        EnvConfig::probe(15),
        EnvConfig {
            action: ActionConfig::Meta {
                target_speeds: vec![0.0, 10.0, 20.0, 30.0, 40.0],
                lateral: true,
            },
            vehicles_count: 20,
            ..EnvConfig::highway_fast_v0()
        },
        EnvConfig {
            physics: Physics::Spec(SpecConfig::paper(3.0, Integrator::Exact)),
            ..EnvConfig::probe(15)
        },
    ];
    for cfg in configs {
        let mut env = HighwayEnv::new(cfg).unwrap();
        let n = env.n_actions();
        env.reset(1);
        env.step(0).unwrap();
        let before = allocations();
        let mut episodes = 0;
        let mut in_steps = 0;
        for k in 0..2000usize {
            let b = allocations();
            let r = env.step((k * 7 + k / 3) % n).unwrap();
            in_steps += allocations() - b;
            if r.terminated || r.truncated {
                env.reset(k as u64);
                episodes += 1;
            }
        }
        let after = allocations();
        assert_eq!(in_steps, 0, "allocations inside step");
        assert_eq!(
            after - before,
            0,
            "allocations during {episodes} episodes (resets included)"
        );
    }
}
