//! The platforms the FMU ships a library for: the `binaries/` folder name,
//! the Rust target, how the library is linked and where its debug info goes.
//!
//! FMI 2.0 names six folders (win32, win64, linux32, linux64, darwin32,
//! darwin64) and nothing for ARM. What FMI 2.0 importers do on ARM hosts:
//! fmpy 0.3.32 loads `binaries/darwin64` on Apple silicon as on Intel Macs
//! and `binaries/linux64` on aarch64 Linux as on x86_64 Linux (its
//! `fmpy.platform`; `fmpy.platform_tuple`, `aarch64-darwin` and
//! `aarch64-linux`, is for FMI 3.0); the FMI Library (FMIL) also picks
//! `linux64` for every 64-bit Linux. So macOS gets one universal `darwin64`
//! library holding both slices ([`crate::macho`]); aarch64 Linux gets
//! `binaries/aarch64-linux` (the FMI 3.0 tuple, read by tuple-aware
//! importers) in the multi-platform FMU, and a separate FMU with it in
//! `linux64` for the importers that only look there (`--rename` of the
//! merge, used by the release workflow).

/// How the library is linked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Linker {
    /// `cargo zigbuild` against an old glibc ([`Platform::build_target`]).
    Zig,
    /// The platform's own linker (MSVC's link.exe, Apple's ld).
    Native,
}

/// The binary format, which decides how debug info is split off.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// ELF: `objcopy --only-keep-debug`, then strip with a GNU debuglink.
    Elf,
    /// Mach-O: `dsymutil` into a `.dSYM` bundle, then `strip -x`.
    MachO,
    /// PE: link.exe already writes the debug info into a `.pdb`.
    Pe,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Platform {
    /// The folder under `binaries/` (and the artefact's name).
    pub folder: &'static str,
    /// The Rust target triple.
    pub rust_target: &'static str,
    /// The target given to the build (cargo-zigbuild's `TRIPLE.GLIBC`).
    pub build_target: &'static str,
    /// `std::env::consts::{OS, ARCH}` of a host that builds it natively.
    pub host: (&'static str, &'static str),
    pub linker: Linker,
    pub format: Format,
}

pub const LINUX64: Platform = Platform {
    folder: "linux64",
    rust_target: "x86_64-unknown-linux-gnu",
    build_target: "x86_64-unknown-linux-gnu.2.17",
    host: ("linux", "x86_64"),
    linker: Linker::Zig,
    format: Format::Elf,
};

pub const AARCH64_LINUX: Platform = Platform {
    folder: "aarch64-linux",
    rust_target: "aarch64-unknown-linux-gnu",
    build_target: "aarch64-unknown-linux-gnu.2.17",
    host: ("linux", "aarch64"),
    linker: Linker::Zig,
    format: Format::Elf,
};

pub const WIN64: Platform = Platform {
    folder: "win64",
    rust_target: "x86_64-pc-windows-msvc",
    build_target: "x86_64-pc-windows-msvc",
    host: ("windows", "x86_64"),
    linker: Linker::Native,
    format: Format::Pe,
};

/// The Intel slice of `darwin64`.
pub const X86_64_DARWIN: Platform = Platform {
    folder: "x86_64-darwin",
    rust_target: "x86_64-apple-darwin",
    build_target: "x86_64-apple-darwin",
    host: ("macos", "x86_64"),
    linker: Linker::Native,
    format: Format::MachO,
};

/// The Apple-silicon slice of `darwin64`.
pub const AARCH64_DARWIN: Platform = Platform {
    folder: "aarch64-darwin",
    rust_target: "aarch64-apple-darwin",
    build_target: "aarch64-apple-darwin",
    host: ("macos", "aarch64"),
    linker: Linker::Native,
    format: Format::MachO,
};

/// Every platform a release builds, one CI job each.
pub const ALL: [Platform; 5] = [LINUX64, AARCH64_LINUX, WIN64, X86_64_DARWIN, AARCH64_DARWIN];

/// The folder of the universal macOS library made from the two darwin slices.
pub const DARWIN64: &str = "darwin64";

impl Platform {
    /// The platform built on a host with these `std::env::consts` values.
    pub fn for_host(os: &str, arch: &str) -> Option<Platform> {
        ALL.into_iter().find(|p| p.host == (os, arch))
    }

    /// The platform of the machine the xtask runs on.
    pub fn host() -> Result<Platform, String> {
        let (os, arch) = (std::env::consts::OS, std::env::consts::ARCH);
        Platform::for_host(os, arch).ok_or_else(|| {
            format!(
                "no FMU platform for {arch} {os}; the library builds on {}",
                ALL.iter()
                    .map(|p| format!("{} {}", p.host.1, p.host.0))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
    }

    pub fn by_folder(folder: &str) -> Option<Platform> {
        ALL.into_iter().find(|p| p.folder == folder)
    }

    /// The file cargo writes for the cdylib.
    pub fn cargo_library_name(&self) -> &'static str {
        match self.format {
            Format::Elf => "libphhs.so",
            Format::MachO => "libphhs.dylib",
            Format::Pe => "phhs.dll",
        }
    }

    /// The file name in the FMU: `<modelIdentifier>` plus the extension.
    pub fn fmu_library_name(&self) -> &'static str {
        match self.format {
            Format::Elf => "phhs.so",
            Format::MachO => "phhs.dylib",
            Format::Pe => "phhs.dll",
        }
    }

    /// The debug file kept beside the stripped library.
    pub fn debug_name(&self) -> &'static str {
        match self.format {
            Format::Elf => "phhs.so.debug",
            Format::MachO => "phhs.dylib.dSYM",
            Format::Pe => "phhs.pdb",
        }
    }

    /// The library's path inside the FMU.
    pub fn binary_entry(&self) -> String {
        format!("binaries/{}/{}", self.folder, self.fmu_library_name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_host_builds_one_platform() {
        assert_eq!(Platform::for_host("linux", "x86_64"), Some(LINUX64));
        assert_eq!(Platform::for_host("linux", "aarch64"), Some(AARCH64_LINUX));
        assert_eq!(Platform::for_host("windows", "x86_64"), Some(WIN64));
        assert_eq!(Platform::for_host("macos", "x86_64"), Some(X86_64_DARWIN));
        assert_eq!(Platform::for_host("macos", "aarch64"), Some(AARCH64_DARWIN));
        assert_eq!(Platform::for_host("freebsd", "x86_64"), None);
        assert_eq!(Platform::for_host("windows", "x86"), None);
    }

    #[test]
    fn names_follow_the_fmi_rules() {
        assert_eq!(LINUX64.binary_entry(), "binaries/linux64/phhs.so");
        assert_eq!(WIN64.binary_entry(), "binaries/win64/phhs.dll");
        assert_eq!(AARCH64_LINUX.binary_entry(), "binaries/aarch64-linux/phhs.so");
        assert_eq!(X86_64_DARWIN.fmu_library_name(), "phhs.dylib");
        assert_eq!(WIN64.cargo_library_name(), "phhs.dll");
        assert_eq!(AARCH64_DARWIN.cargo_library_name(), "libphhs.dylib");
        assert_eq!(WIN64.debug_name(), "phhs.pdb");
        for platform in ALL {
            assert_eq!(Platform::by_folder(platform.folder), Some(platform));
            assert!(platform.build_target.starts_with(platform.rust_target));
            assert_eq!(platform.linker == Linker::Zig, platform.format == Format::Elf);
        }
    }
}
