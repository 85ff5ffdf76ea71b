//! The release phase of `cargo xtask test`: checks of the FMU that
//! `cargo xtask fmu` built, as a release ships it.
//!
//! - baseline: its linux64 library needs glibc <= 2.17 and the C library
//!   alone, is stripped, and its build id and debuglink match
//!   `target/fmu/phhs.so.debug`; the FMU is at most 2 MB;
//! - licences: every crate of `cargo tree -e normal` for the target has its
//!   licence text and an index line in `documentation/licenses/`;
//! - C host: tests/c_host/host.c runs whole cycles on the shipped library;
//! - plain build: fmpy's results with the zig-linked library equal those
//!   with the plain `cargo build --release` one, bit for bit;
//! - workflows: actionlint finds nothing in `.github/workflows/`;
//! - release: `cargo xtask release` writes the bundle, fmpy's cross-check
//!   validator accepts it and its SBOM lists every crate of the tree;
//! - reproducible: a copy of the workspace at another path builds the same
//!   FMU and debug file, byte for byte, and neither holds a build path;
//! - merge: `fmu --merge` of the linux64 artefact and the copy's (placed as
//!   aarch64-linux) gives an FMU fmpy validates and runs; an artefact of
//!   another GUID or description is refused; `--rename` makes the
//!   linux64-only variant.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::digest::sha256_hex;
use crate::library;
use crate::licenses;
use crate::merge::{self, Rename};
use crate::package::{self, BuiltFmu};
use crate::platform::{self, Platform};
use crate::reference;
use crate::release;
use crate::tools;
use crate::workspace::{self, display};

/// The largest FMU a release may ship.
pub const MAX_FMU_BYTES: u64 = 2_000_000;

/// A check: its summary line, or what is wrong.
type Check<'a> = &'a dyn Fn() -> Result<String, String>;

/// Runs every check; each failure is printed and pushed onto `failures`.
pub fn run(fmu: &BuiltFmu, python: &Path, failures: &mut Vec<String>) {
    let checks: [(&str, Check); 8] = [
        ("baseline", &|| baseline(fmu)),
        ("licences", &|| licence_texts(&fmu.path)),
        ("C host", &|| c_host(&fmu.path)),
        ("plain build", &|| plain_build(&fmu.path, python)),
        ("workflows", &workflows),
        ("release", &|| release_bundle(&fmu.path)),
        ("reproducible", &|| reproducible(fmu)),
        ("merge", &|| merged(&fmu.path, python)),
    ];
    for (name, check) in checks {
        println!("[release] {name}");
        match check() {
            Ok(summary) => println!("[release] {name}: ok ({summary})"),
            Err(message) => {
                let line = format!("[release] {name}: FAILED ({message})");
                println!("{line}");
                failures.push(line);
            }
        }
    }
}

/// The library at `entry` of the FMU at `fmu`.
fn fmu_file(fmu: &Path, entry: &str) -> Result<Vec<u8>, String> {
    let bytes = library::read_file(fmu)?;
    package::archive_files(&bytes)?
        .into_iter()
        .find(|(name, _)| name == entry)
        .map(|(_, contents)| contents)
        .ok_or_else(|| format!("{} has no {entry}", display(fmu)))
}

fn baseline(fmu: &BuiltFmu) -> Result<String, String> {
    let library = fmu_file(&fmu.path, package::BINARY_ENTRY)?;
    let debug_path = workspace::fmu_dir().join(platform::LINUX64.debug_name());
    let debug = library::read_file(&debug_path)?;
    let problems = library::elf_problems(&library, &debug)?;
    if !problems.is_empty() {
        return Err(problems.join("; "));
    }
    if fmu.size_bytes > MAX_FMU_BYTES {
        return Err(format!(
            "the FMU has {} bytes, more than {MAX_FMU_BYTES}",
            fmu.size_bytes
        ));
    }
    let info = crate::elf::read(&library)?;
    let (major, minor) = crate::elf::highest_glibc(&info.version_needs).unwrap_or((0, 0));
    Ok(format!(
        "library {} bytes, debug file {} bytes, FMU {} bytes; highest GLIBC_{major}.{minor}; needs {}",
        library.len(),
        debug.len(),
        fmu.size_bytes,
        info.needed.join(" ")
    ))
}

/// `name version` of every crate `cargo tree` shows in the library's normal
/// dependency tree: an account independent of `cargo metadata`.
fn cargo_tree_crates(rust_target: &str) -> Result<Vec<(String, String)>, String> {
    let mut command = workspace::cargo();
    command
        .args([
            "tree", "--locked", "-e", "normal", "-p", "phhs", "--prefix", "none",
        ])
        .args(["--format", "{p}", "--target", rust_target]);
    let stdout = workspace::output_checked(&mut command, "cargo tree")?;
    let mut crates: Vec<(String, String)> = String::from_utf8_lossy(&stdout)
        .lines()
        .filter_map(|line| {
            let mut words = line.split_whitespace();
            let name = words.next()?;
            let version = words.next()?.strip_prefix('v')?;
            Some((name.to_string(), version.to_string()))
        })
        .collect();
    crates.sort();
    crates.dedup();
    Ok(crates)
}

fn licence_check(fmu: &Path, rust_targets: &[&str]) -> Result<usize, String> {
    let files = package::archive_files(&library::read_file(fmu)?)?;
    let names: Vec<String> = files.iter().map(|(name, _)| name.clone()).collect();
    let index = files
        .iter()
        .find(|(name, _)| name == licenses::INDEX_ENTRY)
        .map(|(_, contents)| String::from_utf8_lossy(contents).into_owned())
        .ok_or_else(|| format!("no {}", licenses::INDEX_ENTRY))?;
    let mut crates = Vec::new();
    for target in rust_targets {
        crates.extend(cargo_tree_crates(target)?);
    }
    crates.sort();
    crates.dedup();
    let missing = licenses::crates_without_license(&crates, &names, &index);
    if missing.is_empty() {
        Ok(crates.len())
    } else {
        Err(format!(
            "no licence text or index line for {}",
            missing.join(", ")
        ))
    }
}

fn licence_texts(fmu: &Path) -> Result<String, String> {
    let count = licence_check(fmu, &[platform::LINUX64.rust_target])?;
    let files = package::archive_files(&library::read_file(fmu)?)?;
    let texts = files
        .iter()
        .filter(|(name, _)| {
            name.starts_with(licenses::LICENSES_DIR) && name != licenses::INDEX_ENTRY
        })
        .count();
    Ok(format!(
        "{count} crates and the Rust standard library, {texts} licence files"
    ))
}

fn c_host(fmu: &Path) -> Result<String, String> {
    let dir = workspace::fmu_dir().join("c-host");
    fs::create_dir_all(&dir).map_err(|err| format!("cannot create {}: {err}", display(&dir)))?;
    let library = dir.join("phhs.so");
    fs::write(&library, fmu_file(fmu, package::BINARY_ENTRY)?).map_err(|err| err.to_string())?;
    let host = dir.join("host");
    let root = workspace::root();
    let mut compile = Command::new("gcc");
    compile
        .args(["-std=c11", "-O1", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&host)
        .arg(root.join("tests/c_host/host.c"))
        .args(["-ldl", "-lm"]);
    workspace::run_checked(&mut compile, "gcc tests/c_host/host.c")?;
    let description = root.join(package::DESCRIPTION_PATH);
    let mut run = Command::new(&host);
    run.arg(&library)
        .arg(phhs::description::guid())
        .arg(root.join("data/cycles"))
        .args(["200", "--dp-cycles", "3", "--reloads", "2"])
        .arg(&description);
    workspace::run_checked(&mut run, "the C host on the FMU's library")?;
    Ok("whole cycles in every mode, 200 instantiate/free cycles, 2 reloads".into())
}

/// The plain build's library: `target/release/libphhs.so`, which
/// scripts/memcheck.sh also builds.
fn plain_build(fmu: &Path, python: &Path) -> Result<String, String> {
    let mut build = workspace::cargo();
    build.args([
        "build",
        "--quiet",
        "--release",
        "--lib",
        "--package",
        "phhs",
    ]);
    workspace::run_checked(&mut build, "cargo build --release --lib")?;
    let plain = workspace::target_dir().join("release").join("libphhs.so");
    let mut compare = reference::command(python, "compare");
    compare.arg("--fmu").arg(fmu).arg("--library").arg(&plain);
    workspace::run_checked(
        &mut compare,
        "the comparison of the zig and the plain build",
    )?;
    Ok(format!(
        "UDDS through fmpy with {} and with the FMU's library",
        display(&plain)
    ))
}

/// The copy of the workspace the reproducibility check builds.
fn copy_dir() -> PathBuf {
    workspace::fmu_dir()
        .join("reproducibility")
        .join("a-copy-of-the-workspace-at-a-longer-path")
}

/// Copies the files git knows (tracked, and new ones not ignored) to `to`,
/// and shares the installed zig and cargo-zigbuild with it.
fn copy_workspace(to: &Path) -> Result<(), String> {
    let root = workspace::root();
    let output = Command::new("git")
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .current_dir(&root)
        .output()
        .map_err(|err| format!("cannot run git ls-files: {err}"))?;
    if !output.status.success() {
        return Err("git ls-files failed: the check needs a git checkout".into());
    }
    if to.exists() {
        fs::remove_dir_all(to).map_err(|err| format!("cannot clear {}: {err}", display(to)))?;
    }
    for name in output.stdout.split(|&b| b == 0).filter(|n| !n.is_empty()) {
        let name = String::from_utf8_lossy(name).into_owned();
        let from = root.join(&name);
        if !from.is_file() {
            continue; // deleted in the working tree
        }
        let dest = to.join(&name);
        if let Some(dir) = dest.parent() {
            fs::create_dir_all(dir)
                .map_err(|err| format!("cannot create {}: {err}", display(dir)))?;
        }
        fs::copy(&from, &dest).map_err(|err| format!("cannot copy {name}: {err}"))?;
    }
    // The installed tools are shared; zig's cache is not, so the copy
    // compiles zig's libunwind and libc stubs itself.
    let tools = to.join("target").join("tools");
    fs::create_dir_all(&tools).map_err(|err| err.to_string())?;
    for shared in ["bin", "zig"] {
        #[cfg(unix)]
        std::os::unix::fs::symlink(workspace::tools_dir().join(shared), tools.join(shared))
            .map_err(|err| format!("cannot share target/tools/{shared} with the copy: {err}"))?;
    }
    Ok(())
}

/// Build paths that must not be in a shipped library or its debug file.
fn build_paths(copy: &Path) -> Vec<String> {
    let mut paths = vec![
        workspace::root().display().to_string(),
        copy.display().to_string(),
        workspace::tools_dir().display().to_string(),
    ];
    if let Some(home) = library::cargo_home() {
        paths.push(home.display().to_string());
    }
    paths
}

fn contains(haystack: &[u8], needle: &str) -> bool {
    haystack
        .windows(needle.len())
        .any(|w| w == needle.as_bytes())
}

fn reproducible(fmu: &BuiltFmu) -> Result<String, String> {
    let copy = copy_dir();
    copy_workspace(&copy)?;
    let exe = std::env::current_exe().map_err(|err| err.to_string())?;
    let mut build = Command::new(exe);
    build
        .arg("fmu")
        .current_dir(&copy)
        .env(workspace::ROOT_OVERRIDE_VAR, &copy)
        .env_remove("CARGO_TARGET_DIR");
    workspace::run_checked(&mut build, "the FMU build in the copy")?;
    let theirs = library::read_file(&copy.join("target/fmu/phhs.fmu"))?;
    let our_debug = library::read_file(&workspace::fmu_dir().join("phhs.so.debug"))?;
    let their_debug = library::read_file(&copy.join("target/fmu/phhs.so.debug"))?;
    if sha256_hex(&theirs) != fmu.sha256_hex {
        return Err(format!(
            "the copy at {} built an FMU with sha256 {}, this one has {}",
            display(&copy),
            sha256_hex(&theirs),
            fmu.sha256_hex
        ));
    }
    if our_debug != their_debug {
        return Err("the debug files of the two builds differ".into());
    }
    let library = fmu_file(&fmu.path, package::BINARY_ENTRY)?;
    for path in build_paths(&copy) {
        for (what, bytes) in [("library", &library), ("debug file", &our_debug)] {
            if contains(bytes, &path) {
                return Err(format!("the {what} holds the build path {path}"));
            }
        }
    }
    // The workspace as the compilation directory, the crate sources under
    // the cargo home: both remapped.
    for remapped in ["/phhs\0", "/cargo/registry/src/"] {
        if !contains(&our_debug, remapped) {
            return Err(format!(
                "the debug file lacks the remapped path {remapped:?}"
            ));
        }
    }
    Ok(format!(
        "sha256 {} from {} too; no build path inside",
        fmu.sha256_hex,
        display(&copy)
    ))
}

/// An artefact folder made from `from` under `to`, its library placed as
/// platform `platform`, its description passed through `edit`.
fn artefact_copy(
    from: &Path,
    to: &Path,
    platform: &Platform,
    edit: impl Fn(String) -> String,
) -> Result<PathBuf, String> {
    let source = merge::read_artefact(from)?;
    let _ = fs::remove_dir_all(to);
    let binaries = to.join("binaries").join(platform.folder);
    fs::create_dir_all(&binaries).map_err(|err| err.to_string())?;
    fs::write(binaries.join(platform.fmu_library_name()), &source.library)
        .map_err(|err| err.to_string())?;
    fs::write(
        to.join(package::DESCRIPTION_ENTRY),
        edit(source.description),
    )
    .map_err(|err| err.to_string())?;
    Ok(to.to_path_buf())
}

fn merged(fmu: &Path, python: &Path) -> Result<String, String> {
    let ours = package::binary_dir(&platform::LINUX64);
    let copy_artefact = copy_dir().join("target/fmu/binary/linux64");
    let work = workspace::fmu_dir().join("merge-check");
    let second = artefact_copy(
        &copy_artefact,
        &work.join("aarch64-linux"),
        &platform::AARCH64_LINUX,
        |d| d,
    )?;
    let out = work.join("phhs.fmu");
    let built = merge::run(&[ours.clone(), second.clone()], &[], &out)?;
    let files = package::archive_files(&library::read_file(&out)?)?;
    for entry in ["binaries/linux64/phhs.so", "binaries/aarch64-linux/phhs.so"] {
        if !files.iter().any(|(name, _)| name == entry) {
            return Err(format!("the merged FMU has no {entry}"));
        }
    }
    if fmu_file(&out, package::BINARY_ENTRY)? != fmu_file(fmu, package::BINARY_ENTRY)? {
        return Err("the merged FMU's linux64 library is not the one built".into());
    }
    let crates = licence_check(
        &out,
        &[
            platform::LINUX64.rust_target,
            platform::AARCH64_LINUX.rust_target,
        ],
    )?;
    let reference = reference_dir();
    let mut validate = reference::command(python, "validate-fmu");
    validate
        .arg("--fmu")
        .arg(&out)
        .args(["--platform", "linux64"]);
    workspace::run_checked(&mut validate, "fmpy.validate_fmu of the merged FMU")?;
    let mut check = reference::command(python, "check");
    check.arg("--fmu").arg(&out).arg("--dir").arg(&reference);
    workspace::run_checked(&mut check, "the UDDS run of the merged FMU")?;
    let variant = work.join("phhs-aarch64-linux.fmu");
    let rename = Rename::parse("aarch64-linux=linux64")?;
    merge::run(std::slice::from_ref(&second), &[rename], &variant)?;
    let variant_files = package::archive_files(&library::read_file(&variant)?)?;
    let variant_binaries: Vec<&str> = variant_files
        .iter()
        .map(|(name, _)| name.as_str())
        .filter(|name| name.starts_with("binaries/"))
        .collect();
    if variant_binaries != ["binaries/linux64/phhs.so"] {
        return Err(format!("--rename gave {variant_binaries:?}"));
    }
    // The GUID's first group zeroed; the description text changed (the
    // GUID hashes the interface, not the description attribute).
    let guid = phhs::description::guid();
    let other_guid = guid.replace(&guid[1..9], "00000000");
    let refusals: [(&str, &dyn Fn(String) -> String); 2] = [
        ("another GUID", &|d: String| d.replace(guid, &other_guid)),
        ("another description", &|d: String| {
            d.replace("description=\"Parallel", "description=\"A parallel")
        }),
    ];
    for (what, edit) in refusals {
        let stale = artefact_copy(&ours, &work.join("stale"), &platform::WIN64, edit)?;
        match merge::run(&[ours.clone(), stale], &[], &work.join("refused.fmu")) {
            Err(message) if message.contains("another interface") => {}
            Err(message) => {
                return Err(format!(
                    "an artefact of {what} was refused for another reason: {message}"
                ))
            }
            Ok(_) => return Err(format!("an artefact of {what} was merged")),
        }
    }
    Ok(format!(
        "linux64 + aarch64-linux, {} bytes, {crates} crates licensed; variant with --rename; other GUID and description refused",
        built.size_bytes
    ))
}

/// Where the release check writes the bundle.
fn bundle_dir() -> PathBuf {
    workspace::target_dir().join("release-bundle")
}

/// The reference results of the bundle (written by the release check first).
fn reference_dir() -> PathBuf {
    bundle_dir().join(format!(
        "cross-check/fmus/2.0/cs/linux64/phhs-fmu/{}/PHHS",
        env!("CARGO_PKG_VERSION")
    ))
}

fn workflows() -> Result<String, String> {
    let actionlint = tools::actionlint()?;
    let dir = workspace::root().join(".github/workflows");
    let mut files: Vec<PathBuf> = fs::read_dir(&dir)
        .map_err(|err| format!("cannot list {}: {err}", display(&dir)))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "yml" || e == "yaml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("no workflow in {}", display(&dir)));
    }
    let mut command = Command::new(actionlint);
    command.args(&files).current_dir(workspace::root());
    workspace::run_checked(&mut command, "actionlint")?;
    Ok(files
        .iter()
        .map(|f| display(f))
        .collect::<Vec<_>>()
        .join(", "))
}

fn release_bundle(fmu: &Path) -> Result<String, String> {
    let files = release::write_bundle(fmu, &bundle_dir())?;
    let sbom_path = files
        .iter()
        .find(|f| f.to_string_lossy().ends_with(".cdx.json"))
        .ok_or("no SBOM written")?;
    let sbom: serde_json::Value = serde_json::from_slice(&library::read_file(sbom_path)?)
        .map_err(|err| format!("the SBOM is not JSON: {err}"))?;
    let listed: Vec<(String, String)> = sbom["components"]
        .as_array()
        .map(|components| {
            components
                .iter()
                .filter_map(|c| {
                    Some((
                        c["name"].as_str()?.to_string(),
                        c["version"].as_str()?.to_string(),
                    ))
                })
                .collect()
        })
        .unwrap_or_default();
    let tree = cargo_tree_crates(platform::LINUX64.rust_target)?;
    let absent: Vec<String> = tree
        .iter()
        .filter(|(name, _)| name != "phhs")
        .filter(|c| !listed.contains(c))
        .map(|(n, v)| format!("{n} {v}"))
        .collect();
    if !absent.is_empty() {
        return Err(format!("the SBOM lacks {}", absent.join(", ")));
    }
    Ok(format!(
        "{} files in {}, SBOM of {} components",
        files.len(),
        display(&bundle_dir()),
        listed.len()
    ))
}
