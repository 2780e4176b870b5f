//! The pieces of the measuring tools that more than one target uses: the thread-CPU clock
//! (the `layered-bench` binary and the micro-benchmarks in `benches/`), the JSON material
//! loader (`layered-bench` and `case`) and the stability-sweep
//! definitions (the `layered-bench` binary, and the library's `tests/stability.rs`, which
//! includes `sweep_set.rs` by path; see there why).
//!
//! The binaries' own modules live beside `main.rs`; see `main.rs` for the map.

pub mod clock;
pub mod load;
pub mod sweep_set;

pub use sweep_set::dir;
