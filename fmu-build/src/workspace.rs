//! Paths of the workspace and helpers to run the tools it is built with.

use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::digest::sha256_hex;

/// Names another copy of the workspace for the xtask to build instead of
/// its own (the reproducibility check builds a copy at another path).
pub const ROOT_OVERRIDE_VAR: &str = "PHHS_WORKSPACE_ROOT";

/// The workspace root (the `phhs` package), one level above this crate, or
/// the copy named by [`ROOT_OVERRIDE_VAR`].
pub fn root() -> PathBuf {
    match std::env::var_os(ROOT_OVERRIDE_VAR) {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => Path::new(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .expect("fmu-build lives inside the workspace")
            .to_path_buf(),
    }
}

/// `target/` of the workspace, honouring `CARGO_TARGET_DIR`.
pub fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) if !dir.is_empty() => root().join(dir),
        _ => root().join("target"),
    }
}

/// `target/fmu/`, where the FMU and everything made for it go.
pub fn fmu_dir() -> PathBuf {
    target_dir().join("fmu")
}

/// `target/tools/`, where the build tools the xtask installs on first use
/// live (zig, cargo-zigbuild, actionlint).
pub fn tools_dir() -> PathBuf {
    target_dir().join("tools")
}

/// The cargo that runs this xtask, so nested builds use the same toolchain.
pub fn cargo() -> Command {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut command = Command::new(cargo);
    command.current_dir(root());
    command
}

/// Runs `command`, streaming its output; fails with `what` if it fails.
pub fn run_checked(command: &mut Command, what: &str) -> Result<(), String> {
    let status = command
        .status()
        .map_err(|err| format!("{what}: cannot start {}: {err}", program(command)))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{what} failed ({status})"))
    }
}

/// Runs `command` and returns what it printed on stdout; fails with `what`
/// and its stderr if it fails.
pub fn output_checked(command: &mut Command, what: &str) -> Result<Vec<u8>, String> {
    let output = command
        .output()
        .map_err(|err| format!("{what}: cannot start {}: {err}", program(command)))?;
    if output.status.success() {
        Ok(output.stdout)
    } else {
        Err(format!(
            "{what} failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        ))
    }
}

fn program(command: &Command) -> String {
    command.get_program().to_string_lossy().into_owned()
}

/// `path` relative to the workspace root when it lies inside it.
pub fn display(path: &Path) -> String {
    path.strip_prefix(root())
        .unwrap_or(path)
        .display()
        .to_string()
}

/// Joins arguments for a log line.
pub fn shell_words<I, S>(words: I) -> String
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    words
        .into_iter()
        .map(|w| w.as_ref().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Creates `target/venv` if missing and installs `requirements` into it
/// when they changed since the last install recorded in `stamp_name`;
/// returns the venv's python. Progress lines start with `prefix`.
pub fn python_venv(
    requirements: &[PathBuf],
    stamp_name: &str,
    prefix: &str,
) -> Result<PathBuf, String> {
    python_venv_at(&target_dir().join("venv"), requirements, stamp_name, prefix)
}

/// [`python_venv`] for the venv at `venv`.
pub fn python_venv_at(
    venv: &Path,
    requirements: &[PathBuf],
    stamp_name: &str,
    prefix: &str,
) -> Result<PathBuf, String> {
    let mut fingerprint = Vec::new();
    for file in requirements {
        let bytes =
            fs::read(file).map_err(|err| format!("cannot read {}: {err}", display(file)))?;
        fingerprint.extend_from_slice(display(file).as_bytes());
        fingerprint.extend_from_slice(&bytes);
    }
    let python = venv.join("bin").join("python");
    if !python.is_file() {
        println!("{prefix} creating the Python venv {}", display(venv));
        let mut command = Command::new("python3");
        command.args(["-m", "venv"]).arg(venv);
        run_checked(&mut command, "python3 -m venv (is python3-venv installed?)")?;
    }
    let stamp = venv.join(stamp_name);
    let wanted = sha256_hex(&fingerprint);
    if fs::read_to_string(&stamp).ok().as_deref() != Some(wanted.as_str()) {
        let mut command = Command::new(&python);
        command.args(["-m", "pip", "install", "--disable-pip-version-check", "-q"]);
        for file in requirements {
            println!("{prefix} installing {}", display(file));
            command.arg("-r").arg(file);
        }
        run_checked(&mut command, "pip install")?;
        fs::write(&stamp, &wanted)
            .map_err(|err| format!("cannot write {}: {err}", stamp.display()))?;
    }
    Ok(python)
}
