//! Where the FMU's shared library of this build is, for every test, bench
//! and example that loads it the way an importer does.

use std::env::consts::{DLL_PREFIX, DLL_SUFFIX};
use std::path::PathBuf;

/// The cdylib under test: `PHHS_LIBRARY` if set (for instance the binary
/// unpacked from the packaged FMU), else the crate's own cdylib in
/// `target/<profile>/deps/`, found from the running test, bench or example
/// executable, so that it follows `CARGO_TARGET_DIR` and the profile. rustc
/// writes it there in the same invocation as the rlib the executable links,
/// so it is never stale and has the same features; the copy cargo uplifts
/// to `target/<profile>/` is refreshed only by `cargo build`.
pub fn library_path() -> PathBuf {
    if let Some(path) = std::env::var_os("PHHS_LIBRARY") {
        return PathBuf::from(path);
    }
    let exe = std::env::current_exe().expect("the executable has a path");
    let dir = exe.parent().expect("executable directory");
    // Tests and benches run from `deps/`, examples from `examples/`.
    let profile = if dir.ends_with("deps") || dir.ends_with("examples") {
        dir.parent().expect("profile directory")
    } else {
        dir
    };
    let path = profile
        .join("deps")
        .join(format!("{DLL_PREFIX}phhs{DLL_SUFFIX}"));
    assert!(
        path.exists(),
        "{} not found for {}",
        path.display(),
        exe.display()
    );
    path
}
