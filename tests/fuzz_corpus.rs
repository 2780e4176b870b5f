//! The fuzz targets of `fuzz/` on stable Rust, without cargo-fuzz: every committed corpus file
//! (`fuzz/corpus/<target>/`) and every reproducer (`fuzz/regressions/<target>/`) runs through the
//! same body as `cargo fuzz run <target>` (`fuzz/fuzz_targets/common.rs`), then a bounded number
//! of inputs from a fixed-seed generator (mutations of the corpus files) for at most a few
//! seconds per target.
//!
//! A failing input is written to `target/fuzz-failures/<target>-<hash>` and named in the panic
//! message; replay one with `LAYERED_FUZZ_REPLAY=<file> cargo test --test fuzz_corpus replay --
//! --ignored --nocapture` (it prints the decoded material).
//!
//! A longer campaign with the same generator (not part of `cargo test`; SECURITY.md has the
//! figures of the last one), on every core, optionally under AddressSanitizer:
//!
//! ```sh
//! LAYERED_FUZZ_EXECS=10000000 nice -n 19 cargo test --test fuzz_corpus long -- --ignored --nocapture
//! ```
//!
//! `LAYERED_FUZZ_TARGET` (`descriptor`, `stack`, default both), `LAYERED_FUZZ_THREADS`
//! (default: the cores), `LAYERED_FUZZ_SEED` and `LAYERED_FUZZ_SECS` (a time cap per target)
//! tune it; it does not stop at a failure but saves every failing input and fails at the end.

#[path = "../fuzz/fuzz_targets/common.rs"]
mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Generated inputs per target, and the wall-clock cap on them.
const GENERATED: usize = 20_000;
const TIME: Duration = Duration::from_secs(4);

/// splitmix64: a fixed-seed generator, so a failure reproduces.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<_> = rd
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let d = std::fs::read(&p).unwrap();
            (p, d)
        })
        .collect();
    v.sort();
    v
}

fn hash(data: &[u8]) -> u64 {
    // FNV-1a
    data.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ *b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Reported bugs in src/ (by the assertion message of the target body), tolerated here so that
/// the suite passes until they are fixed; `cargo fuzz run` stays strict. Their reproducers are
/// `fuzz/regressions/<target>/known-*`.
const KNOWN_BUGS: &[&str] = &[];

/// Runs `body` on `data`; on a panic saves the input and fails naming it, unless the panic is
/// a known bug (then returns true).
fn run_one(target: &str, body: fn(&[u8]), data: &[u8], origin: &str) -> bool {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let r = std::panic::catch_unwind(|| body(data));
    std::panic::set_hook(hook);
    if let Err(e) = r {
        let dir = root().join("target").join("fuzz-failures");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{target}-{:016x}", hash(data)));
        std::fs::write(&path, data).unwrap();
        let msg = e
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        if KNOWN_BUGS.iter().any(|k| msg.contains(k)) {
            return true;
        }
        panic!(
            "fuzz target {target} failed on {origin} (saved as {}): {msg}",
            path.display()
        );
    }
    false
}

/// One mutation of `data`, in the spirit of libFuzzer's: byte flips and sets, 4-byte words set
/// to interesting f32/u32 values (aligned to the material's fields from `align_from`), inserts,
/// erases and truncations.
fn mutate(g: &mut Gen, data: &mut Vec<u8>, align_from: usize) {
    if data.is_empty() {
        data.push(g.next() as u8);
    }
    match g.below(8) {
        0 => {
            let i = g.below(data.len());
            data[i] ^= 1 << g.below(8);
        }
        1 => {
            let i = g.below(data.len());
            data[i] = g.next() as u8;
        }
        2..=4 => {
            let words = (data.len().saturating_sub(align_from)) / 4;
            let at = if words > 0 && g.below(4) != 0 {
                align_from + 4 * g.below(words)
            } else {
                g.below(data.len())
            };
            let v = match g.below(3) {
                0 => common::INTERESTING[g.below(32)].to_bits(),
                1 => [0, 1, 2, 3, 4, 5, 16, 64, 65, u32::MAX, 0x8000_0000][g.below(11)],
                _ => g.next() as u32,
            };
            for (k, b) in v.to_le_bytes().iter().enumerate() {
                if let Some(d) = data.get_mut(at + k) {
                    *d = *b;
                }
            }
        }
        5 => {
            let i = g.below(data.len() + 1);
            for _ in 0..1 + g.below(8) {
                data.insert(i, g.next() as u8);
            }
        }
        6 => {
            let i = g.below(data.len());
            let n = (1 + g.below(8)).min(data.len() - i);
            data.drain(i..i + n);
        }
        _ => {
            let n = g.below(data.len() + 1);
            data.truncate(n.max(1));
        }
    }
}

fn campaign(target: &str, body: fn(&[u8]), align_from: usize, seed: u64) {
    let corpus = files(&root().join("fuzz/corpus").join(target));
    assert!(
        corpus.len() >= 8,
        "fuzz/corpus/{target} has {} files",
        corpus.len()
    );
    let regressions = files(&root().join("fuzz/regressions").join(target));
    let mut known = 0;
    for (path, data) in corpus.iter().chain(&regressions) {
        let hit = run_one(target, body, data, &path.display().to_string());
        let name = path.file_name().unwrap().to_string_lossy();
        if name.starts_with("known-") && !hit {
            eprintln!("{target}: {name} no longer fails: the bug is fixed, rename the file");
        }
        known += hit as usize;
    }
    let start = Instant::now();
    let mut g = Gen(seed);
    let mut n = 0;
    while n < GENERATED && start.elapsed() < TIME {
        let mut data = corpus[g.below(corpus.len())].1.clone();
        for _ in 0..1 + g.below(6) {
            mutate(&mut g, &mut data, align_from);
        }
        known += run_one(target, body, &data, &format!("generated input #{n}")) as usize;
        n += 1;
    }
    eprintln!(
        "{target}: {} corpus files, {} reproducers, {n} generated inputs in {:.1} s; \
         {known} inputs hit a known bug",
        corpus.len(),
        regressions.len(),
        start.elapsed().as_secs_f64()
    );
    assert!(n >= 200, "only {n} generated inputs ran");
}

#[test]
fn descriptor_target_corpus_and_generated() {
    campaign(
        "descriptor",
        common::descriptor,
        common::DESCRIPTOR_HEADER,
        0x5EED_0001,
    );
}

/// The `descriptor` corpus is raw `LayeredMaterial` bytes, so a change of the struct's layout
/// (a new field, a moved default) silently turns it into inputs that validation refuses and
/// the campaign stops reaching the hot calls (after the fields added since campaign 2, and
/// texture ids from 1, it validated 7 of 64 files and ran 100x faster). Most of the corpus
/// must describe valid materials: when this fails, re-lay the corpus files for the new layout
/// (SECURITY.md, campaign 3).
#[test]
fn descriptor_corpus_matches_the_layout() {
    use layered::ffi::layered_validate;
    use layered::LayeredStatus;
    let corpus = files(&root().join("fuzz/corpus/descriptor"));
    let valid = corpus
        .iter()
        .filter(|(_, d)| {
            let texels = common::Texels::default();
            let rest = &d[common::DESCRIPTOR_HEADER.min(d.len())..];
            let m = common::material_from_bytes(rest, d.first().copied().unwrap_or(0), &texels);
            unsafe { layered_validate(&m, std::ptr::null_mut()) == LayeredStatus::Ok }
        })
        .count();
    assert!(
        2 * valid >= corpus.len(),
        "only {valid} of {} descriptor corpus files validate: the corpus no longer matches \
         LayeredMaterial's layout",
        corpus.len()
    );
}

#[test]
fn stack_target_corpus_and_generated() {
    campaign("stack", common::stack, usize::MAX, 0x5EED_0002);
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// One campaign input: a stacked mutation of a corpus file, or (one in eight) random bytes,
/// which every `stack` input decodes to a legal stack and `descriptor` to a raw descriptor.
fn generate(g: &mut Gen, corpus: &[(PathBuf, Vec<u8>)], align_from: usize) -> Vec<u8> {
    if g.below(8) == 0 {
        let max = if g.below(4) == 0 { 11_000 } else { 400 };
        let n = 1 + g.below(max);
        return (0..n).map(|_| g.next() as u8).collect();
    }
    let mut data = corpus[g.below(corpus.len())].1.clone();
    for _ in 0..1 + g.below(6) {
        mutate(g, &mut data, align_from);
    }
    data
}

/// Runs `execs` generated inputs of `target` on `threads` threads (own seeds), saving failures
/// under `target/fuzz-failures/`; returns (executions, distinct failure messages).
fn long_campaign(
    target: &str,
    body: fn(&[u8]),
    align_from: usize,
    execs: u64,
    threads: u64,
    seed: u64,
    secs: u64,
) -> (u64, Vec<String>) {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Mutex;
    let corpus = files(&root().join("fuzz/corpus").join(target));
    let regressions = files(&root().join("fuzz/regressions").join(target));
    let done = AtomicU64::new(0);
    let failures = Mutex::new(Vec::<String>::new());
    let start = Instant::now();
    let deadline = Duration::from_secs(secs);
    let run = |data: &[u8]| {
        if let Err(e) = std::panic::catch_unwind(|| body(data)) {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            let dir = root().join("target").join("fuzz-failures");
            std::fs::create_dir_all(&dir).unwrap();
            let path = dir.join(format!("{target}-{:016x}", hash(data)));
            std::fs::write(&path, data).unwrap();
            let mut f = failures.lock().unwrap();
            // One line per distinct message head (the values after a colon vary).
            let head: String = msg.split(':').next().unwrap_or("").to_string();
            if !f.iter().any(|m| m.starts_with(&head)) {
                f.push(format!("{msg} (first: {})", path.display()));
            }
        }
    };
    for (_, data) in corpus.iter().chain(&regressions) {
        run(data);
    }
    let per_thread = execs.div_ceil(threads);
    std::thread::scope(|s| {
        for t in 0..threads {
            let (run, done, corpus) = (&run, &done, &corpus);
            s.spawn(move || {
                let mut g = Gen(seed ^ (t + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                for i in 0..per_thread {
                    if i % 4096 == 0 && start.elapsed() > deadline {
                        break;
                    }
                    let data = generate(&mut g, corpus, align_from);
                    run(&data);
                    let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                    if n % 1_000_000 == 0 {
                        eprintln!(
                            "{target}: {n} executions, {:.0} s",
                            start.elapsed().as_secs_f64()
                        );
                    }
                }
            });
        }
    });
    let n = done.load(Ordering::Relaxed);
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "{target}: {n} generated executions (+{} corpus/regression files) in {secs:.0} s \
         ({:.0}/s) on {threads} threads",
        corpus.len() + regressions.len(),
        n as f64 / secs
    );
    (n, failures.into_inner().unwrap())
}

/// The long campaign (see the module doc); ignored by `cargo test`.
#[test]
#[ignore]
fn long() {
    let execs = env_u64("LAYERED_FUZZ_EXECS", 1_000_000);
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get() as u64);
    let threads = env_u64("LAYERED_FUZZ_THREADS", cores).max(1);
    let seed = env_u64("LAYERED_FUZZ_SEED", 0xCA4_0001);
    let secs = env_u64("LAYERED_FUZZ_SECS", u64::MAX / 4);
    let which = std::env::var("LAYERED_FUZZ_TARGET").unwrap_or_default();
    std::panic::set_hook(Box::new(|_| {}));
    let mut bad = Vec::new();
    for (name, body, align) in [
        (
            "descriptor",
            common::descriptor as fn(&[u8]),
            common::DESCRIPTOR_HEADER,
        ),
        ("stack", common::stack as fn(&[u8]), usize::MAX),
    ] {
        if !which.is_empty() && which != name {
            continue;
        }
        let (_, f) = long_campaign(name, body, align, execs, threads, seed, secs);
        bad.extend(f.into_iter().map(|m| format!("{name}: {m}")));
    }
    let _ = std::panic::take_hook();
    assert!(bad.is_empty(), "findings:\n{}", bad.join("\n"));
}

/// Prints the decoded input named by `LAYERED_FUZZ_REPLAY` and runs it (both targets).
#[test]
#[ignore]
fn replay() {
    let Some(path) = std::env::var_os("LAYERED_FUZZ_REPLAY") else {
        return;
    };
    let data = std::fs::read(&path).unwrap();
    let input = common::decode_stack(&data);
    let m = &input.material;
    println!("as a `stack` input: {} layers", m.num_layers);
    println!(
        "exterior_ior {:e} estimator {} flags {} textures {}",
        m.exterior_ior,
        m.estimator,
        m.flags,
        m.texture_fn.is_some()
    );
    for l in &m.layers[..m.num_layers as usize] {
        println!("  {l:?}");
    }
    if m.texture_fn.is_some() {
        println!("  texels {:?}", input.texels.values);
    }
    println!("  point {:?}", input.point);
    for (wi, wo, seed) in &input.queries {
        println!("  query wi {wi:?} wo {wo:?} seed {seed}");
    }
    let body = if path.to_string_lossy().contains("descriptor") {
        common::descriptor
    } else {
        common::stack
    };
    body(&data);
}
