//! Worker threads for the batch calls: a few rayon pools kept between calls, keyed by thread
//! count. Building one spawns its threads, which costs more than a small batch itself
//! (`cargo bench -p layered-bench --bench batch`: a 16-row eval batch took 28 us on a kept
//! 2-thread pool and 87 us with a pool built for the call). These pools are the library's only global state;
//! results never depend on them.

use std::sync::{Arc, Mutex, OnceLock};

use rayon::{ThreadPool, ThreadPoolBuilder};

/// The most worker threads a batch call uses; larger `threads` arguments are taken as this.
pub const LAYERED_MAX_THREADS: u32 = 256;

/// Pools kept at once; the least recently built is dropped first.
const KEEP: usize = 4;

struct Cache {
    /// The process the pools were built in: after a `fork` their threads do not exist in the
    /// child, so a child builds its own instead of waiting forever on the parent's.
    pid: u32,
    pools: Vec<(usize, Arc<ThreadPool>)>,
}

static CACHE: Mutex<Cache> = Mutex::new(Cache {
    pid: 0,
    pools: Vec::new(),
});

/// The number of threads a batch call runs on: 0 means every core, 1 the calling thread.
pub fn effective(threads: u32) -> usize {
    // Asked once: the answer reads cgroup files, which costs more than a small batch.
    static CORES: OnceLock<usize> = OnceLock::new();
    match threads {
        0 => *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        n => n as usize,
    }
    .min(LAYERED_MAX_THREADS as usize)
}

/// A pool of `threads` workers (see `effective`), or None when the work belongs on the
/// calling thread: one thread asked for, or no pool could be built (the rows then run
/// serially, with the same results).
pub fn get(threads: u32) -> Option<Arc<ThreadPool>> {
    let n = effective(threads);
    if n <= 1 {
        return None;
    }
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    let pid = std::process::id();
    if cache.pid != pid {
        // Dropping a forked copy would signal threads that are not there: leak it instead.
        std::mem::forget(std::mem::take(&mut cache.pools));
        cache.pid = pid;
    }
    if let Some((_, p)) = cache.pools.iter().find(|(k, _)| *k == n) {
        return Some(p.clone());
    }
    let pool = ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("layered-{i}"))
        .build()
        .ok()?;
    let pool = Arc::new(pool);
    if cache.pools.len() == KEEP {
        // A call still running on it holds its own Arc; the threads end after it.
        cache.pools.remove(0);
    }
    cache.pools.push((n, pool.clone()));
    Some(pool)
}
