//! CPU-time clocks for profiling (wall time alone is meaningless on a shared, loaded machine).

/// CPU time (user + system) of the whole process so far, all threads, in seconds.
pub fn process_seconds() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return 0.0;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// CPU time of the calling thread so far, in seconds (a Z3 query runs on the calling thread, so
/// the difference around one is the solver's CPU time).
pub fn thread_seconds() -> f64 {
    // SAFETY: clock_gettime only writes the struct it is given.
    let mut ts: libc::timespec = unsafe { std::mem::zeroed() };
    if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    #[test]
    fn clocks_advance_with_work() {
        let (p0, t0) = (super::process_seconds(), super::thread_seconds());
        let mut x = 0u64;
        for i in 0..30_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        std::hint::black_box(x);
        assert!(super::thread_seconds() > t0);
        assert!(super::process_seconds() >= p0);
    }
}
