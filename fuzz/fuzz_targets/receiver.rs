//! Fuzz target: the acoustic receiver's line decoder over arbitrary bytes fed in arbitrary chunks.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The invariants live beside the codec so the corpus replay test checks the same ones.
    drivers::receiver::check_receiver_invariants(data);
});
