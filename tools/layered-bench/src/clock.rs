//! CPU time of the calling thread (`CLOCK_THREAD_CPUTIME_ID`): unlike wall time it does not
//! count the time other processes hold the core, and the measuring machine may be shared.

/// CPU seconds consumed by the calling thread, where the platform has such a clock (64-bit
/// Linux here); `None` elsewhere.
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
pub fn thread_cpu_seconds() -> Option<f64> {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec (64-bit Linux layout).
    let ok = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
    ok.then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}

/// CPU seconds consumed by the calling thread, where the platform has such a clock (64-bit
/// Linux here); `None` elsewhere.
#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
pub fn thread_cpu_seconds() -> Option<f64> {
    None
}

/// Thread CPU seconds, or wall seconds since the first call where the clock is missing.
/// Only differences of two readings mean anything.
pub fn cpu_now() -> f64 {
    thread_cpu_seconds().unwrap_or_else(wall_now)
}

/// Wall seconds since the first call.
pub fn wall_now() -> f64 {
    use std::sync::OnceLock;
    use std::time::Instant;
    static T0: OnceLock<Instant> = OnceLock::new();
    T0.get_or_init(Instant::now).elapsed().as_secs_f64()
}
