//! Builds the FMU library of one platform, reproducibly, and splits its
//! debug info off: the FMU gets the stripped library, the debug info stays
//! beside it (`phhs.so.debug` linked by GNU debuglink and build id, a
//! `.dSYM` bundle, a `.pdb`).
//!
//! The build paths are remapped (`--remap-path-prefix` for the workspace,
//! the cargo home and the target directory) and the library is built in its
//! own target directory, `target/fmu/cargo-target`, so the flags do not
//! disturb other builds. The linux libraries are linked by zig against
//! glibc 2.17; zig compiles its libunwind (which replaces libgcc_s) with
//! debug info that names zig's sources and the working directory, so zig
//! reads its lib folder through `/proc/self/cwd/...` and `PWD` is
//! `/proc/self/cwd`: the same strings in every clone.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::elf;
use crate::platform::{Format, Linker, Platform};
use crate::tools;
use crate::workspace::{self, display};

/// A stripped library and its debug info.
pub struct Library {
    pub stripped: PathBuf,
    pub debug: PathBuf,
}

/// Builds `platform`'s library and writes the stripped library to
/// `out/binaries/<folder>/` and the debug info to `out/debug/`.
pub fn build(platform: &Platform, out: &Path) -> Result<Library, String> {
    let target_dir = workspace::fmu_dir().join("cargo-target");
    let built = compile(platform, &target_dir)?;
    let stripped = out
        .join("binaries")
        .join(platform.folder)
        .join(platform.fmu_library_name());
    let debug = out.join("debug").join(platform.debug_name());
    for dir in [stripped.parent(), debug.parent()].into_iter().flatten() {
        fs::create_dir_all(dir).map_err(|err| format!("cannot create {}: {err}", display(dir)))?;
    }
    split_debug_info(platform, &built, &stripped, &debug)?;
    if platform.format == Format::Elf {
        check_elf(&stripped, &debug)?;
    }
    Ok(Library { stripped, debug })
}

/// Runs the build; returns cargo's cdylib.
fn compile(platform: &Platform, target_dir: &Path) -> Result<PathBuf, String> {
    let mut flags = remap_flags(target_dir);
    flags.extend(link_flags(platform).iter().map(|f| f.to_string()));
    let mut command = match platform.linker {
        Linker::Zig => zig_command()?,
        Linker::Native => {
            let mut command = workspace::cargo();
            command.arg("build");
            command
        }
    };
    command
        .args(["--release", "--package", "phhs", "--lib", "--target"])
        .arg(platform.build_target)
        .arg("--target-dir")
        .arg(target_dir)
        .env_remove("RUSTFLAGS")
        .env("CARGO_ENCODED_RUSTFLAGS", flags.join("\x1f"));
    println!(
        "building the FMU library for {}: cargo {} --release --package phhs --lib --target {}",
        platform.folder,
        if platform.linker == Linker::Zig {
            "zigbuild"
        } else {
            "build"
        },
        platform.build_target
    );
    workspace::run_checked(&mut command, "the build of the FMU library")?;
    let library = target_dir
        .join(platform.rust_target)
        .join("release")
        .join(platform.cargo_library_name());
    if library.is_file() {
        Ok(library)
    } else {
        Err(format!("cargo did not produce {}", display(&library)))
    }
}

/// Linker flags that make the library reproducible and debuggable.
fn link_flags(platform: &Platform) -> &'static [&'static str] {
    match platform.format {
        // A build id derived from the contents ties the stripped library to
        // its debug file.
        Format::Elf => &["-Clink-arg=-Wl,--build-id=sha1"],
        // The C runtime linked in, so the DLL loads without the Visual C++
        // redistributable; no time stamp in the headers; the .pdb named
        // without its path.
        Format::Pe => &[
            "-Ctarget-feature=+crt-static",
            "-Clink-arg=/Brepro",
            "-Clink-arg=/PDBALTPATH:%_PDB%",
        ],
        Format::MachO => &[],
    }
}

/// `cargo-zigbuild zigbuild` with the pinned zig, its caches in
/// `target/tools/` and the paths zig writes into debug info made the same
/// in every clone.
fn zig_command() -> Result<Command, String> {
    let zig = tools::zig()?;
    let tools_dir = workspace::tools_dir();
    let lib_link = tools_dir.join("zig-lib");
    point_symlink(&lib_link, &zig.lib_dir)?;
    let path = std::env::var_os("PATH").unwrap_or_default();
    let mut paths = vec![zig.bin_dir.clone()];
    paths.extend(std::env::split_paths(&path));
    let path = std::env::join_paths(paths).map_err(|err| format!("cannot extend PATH: {err}"))?;
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut command = Command::new(&zig.cargo_zigbuild);
    command
        .current_dir(workspace::root())
        .arg("zigbuild")
        .env("PATH", path)
        .env("CARGO", cargo)
        .env("CARGO_ZIGBUILD_PYTHON_PATH", &zig.python)
        .env("CARGO_ZIGBUILD_CACHE_DIR", tools_dir.join("zigbuild"))
        .env("ZIG_GLOBAL_CACHE_DIR", tools_dir.join("zig-cache"))
        .env("ZIG_LOCAL_CACHE_DIR", tools_dir.join("zig-cache"))
        .env("ZIG_LIB_DIR", cwd_relative(&workspace::root(), &lib_link))
        // clang names its working directory after PWD when PWD is that
        // directory: zig's libunwind gets "/proc/self/cwd" as its comp_dir.
        .env("PWD", "/proc/self/cwd");
    Ok(command)
}

/// `path` spelled through `/proc/self/cwd` when it lies inside `root` (the
/// linker's working directory), so that the spelling does not depend on
/// where the clone is; else `path` itself.
fn cwd_relative(root: &Path, path: &Path) -> PathBuf {
    match path.strip_prefix(root) {
        Ok(relative) => Path::new("/proc/self/cwd").join(relative),
        Err(_) => path.to_path_buf(),
    }
}

#[cfg(unix)]
fn point_symlink(link: &Path, target: &Path) -> Result<(), String> {
    if fs::read_link(link).ok().as_deref() == Some(target) {
        return Ok(());
    }
    let _ = fs::remove_file(link);
    std::os::unix::fs::symlink(target, link).map_err(|err| {
        format!(
            "cannot link {} to {}: {err}",
            display(link),
            target.display()
        )
    })
}

#[cfg(not(unix))]
fn point_symlink(_link: &Path, _target: &Path) -> Result<(), String> {
    Err("the zig build runs on Linux only".into())
}

/// `--remap-path-prefix` flags for the workspace, the cargo home (crate
/// sources) and the target directory; the last matching prefix wins, so the
/// more specific target directory comes after the workspace.
fn remap_flags(target_dir: &Path) -> Vec<String> {
    let mut prefixes = vec![(workspace::root(), "/phhs".to_string())];
    if let Some(home) = cargo_home() {
        prefixes.push((home, "/cargo".to_string()));
    }
    prefixes.push((target_dir.to_path_buf(), "/phhs-target".to_string()));
    prefixes
        .into_iter()
        .map(|(from, to)| format!("--remap-path-prefix={}={to}", from.display()))
        .collect()
}

pub fn cargo_home() -> Option<PathBuf> {
    match std::env::var_os("CARGO_HOME") {
        Some(home) if !home.is_empty() => Some(PathBuf::from(home)),
        _ => std::env::var_os("HOME").map(|home| PathBuf::from(home).join(".cargo")),
    }
}

/// Writes the stripped library to `stripped` and the debug info to `debug`.
fn split_debug_info(
    platform: &Platform,
    built: &Path,
    stripped: &Path,
    debug: &Path,
) -> Result<(), String> {
    match platform.format {
        Format::Elf => {
            let objcopy = std::env::var_os("OBJCOPY").unwrap_or_else(|| "objcopy".into());
            let mut keep = Command::new(&objcopy);
            keep.arg("--only-keep-debug").arg(built).arg(debug);
            workspace::run_checked(&mut keep, "objcopy --only-keep-debug (binutils)")?;
            let mut strip = Command::new(&objcopy);
            strip
                .arg("--strip-unneeded")
                .arg(format!("--add-gnu-debuglink={}", debug.display()))
                .arg(built)
                .arg(stripped);
            workspace::run_checked(&mut strip, "objcopy --strip-unneeded (binutils)")
        }
        Format::MachO => {
            let _ = fs::remove_dir_all(debug);
            let mut dsym = Command::new("dsymutil");
            dsym.arg(built).arg("-o").arg(debug);
            workspace::run_checked(&mut dsym, "dsymutil")?;
            let mut strip = Command::new("strip");
            strip.arg("-x").arg("-o").arg(stripped).arg(built);
            workspace::run_checked(&mut strip, "strip -x")?;
            // Stripping invalidates the linker's ad-hoc signature, which
            // Apple silicon requires: sign again.
            let mut sign = Command::new("codesign");
            sign.args(["--force", "--sign", "-"]).arg(stripped);
            workspace::run_checked(&mut sign, "codesign")
        }
        Format::Pe => {
            copy(built, stripped)?;
            copy(&built.with_file_name("phhs.pdb"), debug)
        }
    }
}

fn copy(from: &Path, to: &Path) -> Result<(), String> {
    fs::copy(from, to)
        .map(|_| ())
        .map_err(|err| format!("cannot copy {} to {}: {err}", display(from), display(to)))
}

/// A stripped linux library must load on glibc 2.17 with the C library
/// alone, carry no debug info and point at its debug file.
pub fn check_elf(stripped: &Path, debug: &Path) -> Result<(), String> {
    let library = read_file(stripped)?;
    let debug_bytes = read_file(debug)?;
    let problems = elf_problems(&library, &debug_bytes)?;
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{}:\n  {}",
            display(stripped),
            problems.join("\n  ")
        ))
    }
}

/// Everything wrong with a stripped linux library and its debug file.
pub fn elf_problems(library: &[u8], debug: &[u8]) -> Result<Vec<String>, String> {
    let info = elf::read(library)?;
    let debug_info = elf::read(debug).map_err(|err| format!("the debug file: {err}"))?;
    let mut problems = elf::baseline_problems(&info);
    if !info.debug_sections.is_empty() {
        problems.push(format!("still carries {}", info.debug_sections.join(", ")));
    }
    if debug_info.debug_sections.is_empty() {
        problems.push("the debug file holds no debug sections".into());
    }
    match (&info.build_id, &debug_info.build_id) {
        (Some(a), Some(b)) if a == b => {}
        (a, b) => problems.push(format!(
            "the build ids of the library ({a:?}) and the debug file ({b:?}) differ"
        )),
    }
    match &info.debuglink {
        Some((_, crc)) if *crc == elf::gnu_debuglink_crc(debug) => {}
        Some(_) => problems.push("the debuglink CRC does not match the debug file".into()),
        None => problems.push("no .gnu_debuglink".into()),
    }
    Ok(problems)
}

pub fn read_file(path: &Path) -> Result<Vec<u8>, String> {
    fs::read(path).map_err(|err| format!("cannot read {}: {err}", display(path)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_inside_the_workspace_go_through_the_working_directory() {
        assert_eq!(
            cwd_relative(
                Path::new("/w/clone"),
                Path::new("/w/clone/target/tools/zig-lib")
            ),
            Path::new("/proc/self/cwd/target/tools/zig-lib")
        );
        assert_eq!(
            cwd_relative(Path::new("/w/clone"), Path::new("/elsewhere/zig-lib")),
            Path::new("/elsewhere/zig-lib")
        );
    }

    #[test]
    fn each_format_gets_its_linker_flags() {
        use crate::platform::{AARCH64_DARWIN, AARCH64_LINUX, LINUX64, WIN64};
        for platform in [LINUX64, AARCH64_LINUX] {
            assert_eq!(link_flags(&platform), ["-Clink-arg=-Wl,--build-id=sha1"]);
        }
        let windows = link_flags(&WIN64);
        assert!(windows.contains(&"-Ctarget-feature=+crt-static"));
        assert!(windows.contains(&"-Clink-arg=/Brepro"));
        assert!(link_flags(&AARCH64_DARWIN).is_empty());
    }

    #[test]
    fn the_target_directory_is_remapped_after_the_workspace() {
        let target = workspace::fmu_dir().join("cargo-target");
        let flags = remap_flags(&target);
        assert!(flags[0].ends_with("=/phhs"), "{flags:?}");
        assert!(
            flags.last().unwrap().ends_with("=/phhs-target"),
            "{flags:?}"
        );
        assert!(flags.iter().all(|f| f.starts_with("--remap-path-prefix=")));
    }
}
