//! `scripts/release/reference.py` (fmpy runs of the FMU: the reference
//! results, their checks, fmpy's validators) from the test suite's venv.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::workspace;

/// The test venv's python (fmpy, numpy), set up as for the test suite.
pub fn python() -> Result<PathBuf, String> {
    let requirements = workspace::root().join("tests/python/requirements.txt");
    workspace::python_venv(&[requirements], "requirements.sha256", "release:")
}

pub fn command(python: &Path, subcommand: &str) -> Command {
    let mut command = Command::new(python);
    command
        .arg(workspace::root().join("scripts/release/reference.py"))
        .arg(subcommand)
        .current_dir(workspace::root())
        .env("PYTHONDONTWRITEBYTECODE", "1");
    command
}
