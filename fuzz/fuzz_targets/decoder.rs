//! Fuzz target: the framing decoder over arbitrary bytes fed in arbitrary chunks.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The invariants live in drivers' test support so the corpus replay test checks the same ones.
    drivers::test_support::check_decoder_invariants(data);
});
