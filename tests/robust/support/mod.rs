//! What the robustness tests share: the raw FMI 2.0 ABI, a loader for the
//! FMU's shared library, an importer-side instance wrapper, the FMU's
//! variables as seen from outside, cycle drives, and a driver for random
//! call sequences (also the libFuzzer target's, `fuzz/`).

pub mod abi;
pub mod drive;
pub mod driver;
pub mod host;
pub mod instance;
pub mod vars;
