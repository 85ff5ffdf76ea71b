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

impl Platform {
    const fn new(
        folder: &'static str,
        rust_target: &'static str,
        build_target: &'static str,
        host: (&'static str, &'static str),
        linker: Linker,
        format: Format,
    ) -> Platform {
        Platform {
            folder,
            rust_target,
            build_target,
            host,
            linker,
            format,
        }
    }
}

const GNU_X86_64: &str = "x86_64-unknown-linux-gnu";
const GNU_AARCH64: &str = "aarch64-unknown-linux-gnu";
const MSVC_X86_64: &str = "x86_64-pc-windows-msvc";
const DARWIN_X86_64: &str = "x86_64-apple-darwin";
const DARWIN_AARCH64: &str = "aarch64-apple-darwin";

pub const LINUX64: Platform = Platform::new(
    "linux64",
    GNU_X86_64,
    "x86_64-unknown-linux-gnu.2.17",
    ("linux", "x86_64"),
    Linker::Zig,
    Format::Elf,
);
pub const AARCH64_LINUX: Platform = Platform::new(
    "aarch64-linux",
    GNU_AARCH64,
    "aarch64-unknown-linux-gnu.2.17",
    ("linux", "aarch64"),
    Linker::Zig,
    Format::Elf,
);
pub const WIN64: Platform = Platform::new(
    "win64",
    MSVC_X86_64,
    MSVC_X86_64,
    ("windows", "x86_64"),
    Linker::Native,
    Format::Pe,
);
/// The Intel slice of `darwin64`.
pub const X86_64_DARWIN: Platform = Platform::new(
    "x86_64-darwin",
    DARWIN_X86_64,
    DARWIN_X86_64,
    ("macos", "x86_64"),
    Linker::Native,
    Format::MachO,
);
/// The Apple-silicon slice of `darwin64`.
pub const AARCH64_DARWIN: Platform = Platform::new(
    "aarch64-darwin",
    DARWIN_AARCH64,
    DARWIN_AARCH64,
    ("macos", "aarch64"),
    Linker::Native,
    Format::MachO,
);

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
}

/// The Rust targets whose code a library holds, read from its headers: an
/// ELF's `e_machine`, a Mach-O file's CPU types (two in a universal one), a
/// PE file's machine.
pub fn rust_targets_of(library: &[u8]) -> Result<Vec<&'static str>, String> {
    let u16_le = |at: usize| {
        library
            .get(at..at + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
    };
    if library.starts_with(b"\x7fELF") {
        return match u16_le(0x12) {
            Some(0x3e) => Ok(vec![LINUX64.rust_target]),
            Some(0xb7) => Ok(vec![AARCH64_LINUX.rust_target]),
            machine => Err(format!("an ELF library for machine {machine:?}")),
        };
    }
    if library.starts_with(b"MZ") {
        let pe = library
            .get(0x3c..0x40)
            .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize);
        return match pe.and_then(|at| Some((library.get(at..at + 4)?, u16_le(at + 4)?))) {
            Some((b"PE\0\0", 0x8664)) => Ok(vec![WIN64.rust_target]),
            _ => Err("a PE library for another machine".into()),
        };
    }
    let cpus = match crate::macho::slices(library) {
        Ok(slices) => slices.into_iter().map(|(cpu, _)| cpu).collect(),
        Err(_) => vec![crate::macho::thin_cpu(library)?.0],
    };
    cpus.into_iter()
        .map(|cpu| match cpu {
            crate::macho::CPU_TYPE_X86_64 => Ok(X86_64_DARWIN.rust_target),
            crate::macho::CPU_TYPE_ARM64 => Ok(AARCH64_DARWIN.rust_target),
            other => Err(format!("a Mach-O slice for CPU type {other:#x}")),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `#[no_mangle]` functions of the library's sources, as (name, the
    /// line that declares it).
    fn exported_functions(dir: &std::path::Path, found: &mut Vec<(String, String)>) {
        for entry in std::fs::read_dir(dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                exported_functions(&path, found);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let mut lines = text.lines();
            while let Some(line) = lines.next() {
                if line.trim() != "#[no_mangle]" {
                    continue;
                }
                let declaration = lines.next().unwrap_or_default().trim().to_string();
                let name = declaration
                    .split("fn ")
                    .nth(1)
                    .and_then(|rest| rest.split('(').next())
                    .unwrap_or_default()
                    .to_string();
                found.push((name, declaration));
            }
        }
    }

    /// On Windows a DLL exports `extern "C"` functions under their plain
    /// names (cdecl, the convention of fmi2FunctionTypes.h; the only one on
    /// x86_64), where `extern "system"` or `"stdcall"` would decorate them
    /// on 32-bit targets. The exports are read from the sources here, since
    /// no Windows target can be built on this machine; the release
    /// workflow's C host resolves every one by name in the DLL itself.
    #[test]
    fn exported_functions_are_plain_c_functions() {
        let mut found = Vec::new();
        exported_functions(&crate::workspace::root().join("src"), &mut found);
        assert_eq!(
            found.len(),
            34,
            "the 34 FMI 2.0 common and co-simulation functions: {found:#?}"
        );
        for (name, declaration) in &found {
            assert!(name.starts_with("fmi2"), "{declaration}");
            assert!(
                declaration.starts_with("pub unsafe extern \"C\" fn ")
                    || declaration.starts_with("pub extern \"C\" fn "),
                "{declaration}"
            );
        }
        let mut names: Vec<&String> = found.iter().map(|(name, _)| name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 34, "each name once");
    }

    #[test]
    fn the_headers_tell_the_targets() {
        let mut elf = b"\x7fELF\x02\x01\x01".to_vec();
        elf.resize(0x14, 0);
        elf[0x12] = 0x3e;
        assert_eq!(rust_targets_of(&elf).unwrap(), [LINUX64.rust_target]);
        elf[0x12] = 0xb7;
        assert_eq!(rust_targets_of(&elf).unwrap(), [AARCH64_LINUX.rust_target]);
        let mut pe = b"MZ".to_vec();
        pe.resize(0x80, 0);
        pe[0x3c] = 0x40;
        pe[0x40..0x44].copy_from_slice(b"PE\0\0");
        pe[0x44..0x46].copy_from_slice(&0x8664u16.to_le_bytes());
        assert_eq!(rust_targets_of(&pe).unwrap(), [WIN64.rust_target]);
        use crate::macho::{testing::thin, universal, CPU_TYPE_ARM64, CPU_TYPE_X86_64};
        let intel = thin(CPU_TYPE_X86_64, b"x");
        let arm = thin(CPU_TYPE_ARM64, b"a");
        assert_eq!(rust_targets_of(&arm).unwrap(), [AARCH64_DARWIN.rust_target]);
        assert_eq!(
            rust_targets_of(&universal(&[&intel, &arm]).unwrap()).unwrap(),
            [X86_64_DARWIN.rust_target, AARCH64_DARWIN.rust_target]
        );
        assert!(rust_targets_of(b"#!/bin/sh").is_err());
    }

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
        assert_eq!(LINUX64.fmu_library_name(), "phhs.so");
        assert_eq!(WIN64.fmu_library_name(), "phhs.dll");
        assert_eq!(X86_64_DARWIN.fmu_library_name(), "phhs.dylib");
        assert_eq!(WIN64.cargo_library_name(), "phhs.dll");
        assert_eq!(AARCH64_DARWIN.cargo_library_name(), "libphhs.dylib");
        assert_eq!(WIN64.debug_name(), "phhs.pdb");
        for platform in ALL {
            assert_eq!(Platform::by_folder(platform.folder), Some(platform));
            assert!(platform.build_target.starts_with(platform.rust_target));
            assert_eq!(
                platform.linker == Linker::Zig,
                platform.format == Format::Elf
            );
        }
    }
}
