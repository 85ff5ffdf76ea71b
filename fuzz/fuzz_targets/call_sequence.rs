//! Random FMI call sequences: the fuzzer's bytes are decoded into calls by
//! the same driver and judged by the same oracle as the proptest suite
//! (`tests/robust/support/driver/`); any broken invariant is a crash.
#![no_main]

mod linked;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Err(problem) = linked::robust::driver::run_program(&linked::API, data) {
        panic!("{problem}");
    }
});
