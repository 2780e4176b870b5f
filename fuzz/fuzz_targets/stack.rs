//! cargo fuzz target (b): arbitrary valid stacks (up to 16 layers, extreme but legal values,
//! fuzz-chosen textures and normal maps) with arbitrary directions and seeds through
//! eval/eval_ex/sample/pdf. The body is `common::stack` (shared with tests/fuzz_corpus.rs).
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::stack(data));
