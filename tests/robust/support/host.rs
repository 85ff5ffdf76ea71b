//! Loads the FMU's shared library the way an importer does (`dlopen` and a
//! symbol lookup per function), independent of the crate's own Rust API.

use std::sync::OnceLock;

use libloading::Library;

use super::abi::Api;

#[path = "../../common/library.rs"]
mod library;
pub use library::library_path;

/// Resolves all 34 functions, or lists the ones that are missing.
pub fn load_api(lib: &Library) -> Result<Api, String> {
    let lookup = |name: &str| {
        let mut c_name = name.as_bytes().to_vec();
        c_name.push(0);
        // SAFETY: only the address is taken; `Api::resolve` gives it the
        // type of the function of that name.
        unsafe { lib.get::<*const ()>(&c_name) }.ok().map(|s| *s)
    };
    // SAFETY: the addresses are the library's exports of those names, and
    // the FMU exports each with the signature of the standard.
    unsafe { Api::resolve(lookup) }
}

/// The library, loaded once per test process and kept loaded: the function
/// pointers in the returned table stay valid for the life of the process.
pub fn api() -> &'static Api {
    static LOADED: OnceLock<(Library, Api)> = OnceLock::new();
    let (_, api) = LOADED.get_or_init(|| {
        let path = library_path();
        // SAFETY: loading the FMU runs no initialisers with preconditions;
        // this is what every importer does.
        let lib = unsafe { Library::new(&path) }
            .unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
        let api = load_api(&lib).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        (lib, api)
    });
    api
}
