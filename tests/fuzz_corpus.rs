//! The fuzz targets of `fuzz/` on stable Rust, without cargo-fuzz: every committed corpus file
//! (`fuzz/corpus/<target>/`) and every reproducer (`fuzz/regressions/<target>/`) runs through the
//! same body as `cargo fuzz run <target>` (`fuzz/fuzz_targets/common.rs`), then a bounded number
//! of inputs from a fixed-seed generator (mutations of the corpus files) for at most a few
//! seconds per target.
//!
//! A failing input is written to `target/fuzz-failures/<target>-<hash>` and named in the panic
//! message; replay one with `LAYERED_FUZZ_REPLAY=<file> cargo test --test fuzz_corpus replay --
//! --ignored --nocapture` (it prints the decoded material).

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

#[test]
fn stack_target_corpus_and_generated() {
    campaign("stack", common::stack, usize::MAX, 0x5EED_0002);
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
