//! cargo fuzz target (a): arbitrary bytes as a `LayeredMaterial` through `layered_validate`,
//! then eval/eval_ex/sample/pdf. The body is `common::descriptor` (shared with
//! tests/fuzz_corpus.rs).
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::descriptor(data));
