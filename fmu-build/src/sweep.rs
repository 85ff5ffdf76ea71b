//! `cargo xtask sweep`: a design-space sweep of the FMU on Dask.
//!
//! Builds `target/fmu/phhs.fmu` as `cargo xtask fmu` does (the FMU of a spec
//! that names none), keeps the Python environment `target/venv` in step with
//! `scripts/sweep/requirements.txt`, and runs the package `scripts/sweep`
//! (`python -m sweep`) in this process's place, which does the rest: the
//! spec's checks, the cluster, `DIR/results.parquet` and `DIR/report.html`.
//! See README.md, "Design sweeps".

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::package;
use crate::workspace::{self, display, shell_words};

const USAGE: &str = "usage: cargo xtask sweep --spec FILE --out DIR [--scheduler ADDRESS] [--workers N] [-- OPTIONS of python -m sweep]";

const REQUIREMENTS: &str = "scripts/sweep/requirements.txt";

/// Marks which requirements the venv was last brought in step with.
const STAMP_NAME: &str = "sweep-requirements.sha256";

#[derive(Debug, PartialEq)]
struct Options {
    spec: PathBuf,
    out: PathBuf,
    scheduler: Option<String>,
    workers: Option<u32>,
    /// Passed on to `python -m sweep` as they are.
    extra: Vec<String>,
}

fn parse(args: &[String]) -> Result<Options, String> {
    let mut spec = None;
    let mut out = None;
    let mut scheduler = None;
    let mut workers = None;
    let mut args = args.iter();
    while let Some(arg) = args.next() {
        let mut value = |what: &str| {
            args.next()
                .cloned()
                .ok_or_else(|| format!("sweep: {arg} needs {what}\n{USAGE}"))
        };
        match arg.as_str() {
            "--spec" => spec = Some(PathBuf::from(value("a file")?)),
            "--out" => out = Some(PathBuf::from(value("a directory")?)),
            "--scheduler" => scheduler = Some(value("an address")?),
            "--workers" => {
                let text = value("a number")?;
                let count =
                    text.parse::<u32>().ok().filter(|&n| n > 0).ok_or_else(|| {
                        format!("sweep: --workers needs a number >= 1, got `{text}`")
                    })?;
                workers = Some(count);
            }
            "--" => break,
            other => return Err(format!("sweep: unknown option `{other}`\n{USAGE}")),
        }
    }
    Ok(Options {
        spec: spec.ok_or_else(|| format!("sweep: --spec is required\n{USAGE}"))?,
        out: out.ok_or_else(|| format!("sweep: --out is required\n{USAGE}"))?,
        scheduler,
        workers,
        extra: args.cloned().collect(),
    })
}

/// `path` made absolute against the directory the command was started in.
fn absolute(path: &Path) -> Result<PathBuf, String> {
    std::path::absolute(path).map_err(|err| format!("sweep: {}: {err}", path.display()))
}

pub fn run(args: &[String]) -> Result<(), String> {
    let options = parse(args)?;
    let spec = absolute(&options.spec)?;
    let out = absolute(&options.out)?;
    let fmu = package::build(false)?;
    fmu.print();
    let python = workspace::python_venv(
        &[workspace::root().join(REQUIREMENTS)],
        STAMP_NAME,
        "sweep:",
    )?;
    let scripts = workspace::root().join("scripts");
    let mut python_path = OsString::from(&scripts);
    if let Some(existing) = std::env::var_os("PYTHONPATH").filter(|p| !p.is_empty()) {
        python_path.push(":");
        python_path.push(existing);
    }
    let mut command = Command::new(&python);
    command
        .args(["-m", "sweep", "--spec"])
        .arg(&spec)
        .arg("--out")
        .arg(&out)
        .arg("--fmu")
        .arg(&fmu.path)
        .current_dir(workspace::root())
        .env("PYTHONPATH", python_path)
        .env("MPLBACKEND", "Agg")
        .env("PYTHONDONTWRITEBYTECODE", "1");
    if let Some(scheduler) = &options.scheduler {
        command.arg("--scheduler").arg(scheduler);
    }
    if let Some(workers) = options.workers {
        command.arg("--workers").arg(workers.to_string());
    }
    command.args(&options.extra);
    println!(
        "sweep: {} {}",
        display(&python),
        shell_words(command.get_args().map(|a| display(Path::new(a))))
    );
    // The sweep takes this process's place, so that Ctrl-C reaches it alone and it
    // exits (130) once the rows done are written, with the shell waiting for it.
    let err = command.exec();
    Err(format!("cannot start {}: {err}", python.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(words: &[&str]) -> Vec<String> {
        words.iter().map(|w| w.to_string()).collect()
    }

    #[test]
    fn options_parse() {
        let full = parse(&args(&[
            "--spec",
            "s.toml",
            "--out",
            "d",
            "--scheduler",
            "tcp://10.0.0.1:8786",
            "--workers",
            "4",
            "--",
            "--serial",
        ]))
        .unwrap();
        assert_eq!(
            full,
            Options {
                spec: "s.toml".into(),
                out: "d".into(),
                scheduler: Some("tcp://10.0.0.1:8786".into()),
                workers: Some(4),
                extra: vec!["--serial".into()],
            }
        );
        let local = parse(&args(&["--out", "d", "--spec", "s.toml"])).unwrap();
        assert_eq!((local.scheduler, local.workers), (None, None));
        assert!(parse(&args(&["--spec", "s.toml"])).is_err());
        assert!(parse(&args(&["--out", "d"])).is_err());
        assert!(parse(&args(&["--spec", "s", "--out", "d", "--workers", "0"])).is_err());
        assert!(parse(&args(&["--spec", "s", "--out", "d", "--workers"])).is_err());
        assert!(parse(&args(&["--spec", "s", "--out", "d", "--fast"])).is_err());
    }
}
