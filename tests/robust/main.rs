//! The robustness tests: the FMU's shared library driven through its C ABI
//! the way careless, hostile and busy importers drive it. One test crate, so
//! that the support code is compiled once; each module is one concern (run
//! one with `cargo test --test robust <module>::`).

mod support;

mod bad_input;
mod call_matrix;
mod long_run;
mod null_component;
#[cfg(feature = "panic-hook")]
mod panic;
mod random_sequences;
mod state;
mod threads;
