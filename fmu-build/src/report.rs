//! `cargo xtask report`: regenerates the paper's results with the FMU.
//!
//! Builds `target/fmu/phhs.fmu` as `cargo xtask fmu` does, solves the DP on
//! both baked cycles for every objective (`cargo xtask dp --json`, into
//! `target/report/dp/`), keeps the Python environment `target/venv` in step
//! with the report's requirements, and runs `scripts/report/make_report.py`,
//! which co-simulates the FMU with fmpy and writes `target/report/index.md`,
//! `index.html`, `results.json` and the figures. See docs/report.md.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use phhs::model::objective::Objective;
use phhs::model::Cycle;

use crate::workspace::{self, display, shell_words};
use crate::{dp_cli, package};

const USAGE: &str = "usage: cargo xtask report [--quick] [--out DIR]";

/// The report's own requirements and the Python suite's, installed together
/// so that one venv serves both.
const REQUIREMENT_FILES: [&str; 2] = [
    "scripts/report/requirements.txt",
    "tests/python/requirements.txt",
];

/// Marks which requirement files the venv was last brought in step with.
const STAMP_NAME: &str = "report-requirements.sha256";

struct Options {
    quick: bool,
    out: PathBuf,
}

fn parse(args: &[String]) -> Result<Options, String> {
    let mut options = Options {
        quick: false,
        out: workspace::target_dir().join("report"),
    };
    let mut args = args.iter();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--quick" => options.quick = true,
            "--out" => {
                let dir = args
                    .next()
                    .ok_or_else(|| format!("report: --out needs a directory\n{USAGE}"))?;
                options.out = workspace::root().join(dir);
            }
            other => return Err(format!("report: unknown option `{other}`\n{USAGE}")),
        }
    }
    Ok(options)
}

pub fn run(args: &[String]) -> Result<(), String> {
    let options = parse(args)?;
    let fmu = package::build(false)?;
    fmu.print();
    let dp_results = solve_dp(&options.out.join("dp"))?;
    let python = prepare_venv()?;
    let script = workspace::root().join("scripts/report/make_report.py");
    let mut command = Command::new(&python);
    command
        .arg(&script)
        .arg("--fmu")
        .arg(&fmu.path)
        .arg("--out")
        .arg(&options.out)
        .current_dir(workspace::root())
        .env("MPLBACKEND", "Agg")
        .env("PYTHONDONTWRITEBYTECODE", "1");
    if options.quick {
        command.arg("--quick");
    }
    for path in &dp_results {
        command.arg("--dp-json").arg(path);
    }
    println!(
        "report: {} {}",
        display(&python),
        shell_words(command.get_args().map(|a| display(Path::new(a))))
    );
    workspace::run_checked(&mut command, "make_report.py")?;
    println!("report: {}", display(&options.out.join("index.md")));
    Ok(())
}

/// Solves the DP on every baked cycle for every objective, writing one
/// `cargo xtask dp --json` result per pair into `dir`; returns their paths.
fn solve_dp(dir: &Path) -> Result<Vec<PathBuf>, String> {
    fs::create_dir_all(dir).map_err(|err| format!("cannot create {}: {err}", dir.display()))?;
    let mut paths = Vec::new();
    for cycle in Cycle::ALL {
        let csv = workspace::root()
            .join("data/cycles")
            .join(format!("{}.csv", cycle.name()));
        for objective in Objective::ALL {
            let json = dir.join(format!("{}-{}.json", cycle.name(), objective.name()));
            let args: Vec<String> = vec![
                "--cycle".into(),
                csv.display().to_string(),
                "--objective".into(),
                objective.name().into(),
                "--json".into(),
                json.display().to_string(),
            ];
            println!("report: cargo xtask dp {}", shell_words(&args));
            dp_cli::run(&args)?;
            paths.push(json);
        }
    }
    Ok(paths)
}

/// The shared venv with the report's requirements and, when present, the
/// Python suite's; returns its python.
fn prepare_venv() -> Result<PathBuf, String> {
    let root = workspace::root();
    let files: Vec<PathBuf> = REQUIREMENT_FILES
        .iter()
        .map(|name| root.join(name))
        // The Python suite's file is optional for the report.
        .filter(|path| path.is_file() || !path.starts_with(root.join("tests")))
        .collect();
    workspace::python_venv(&files, STAMP_NAME, "report:")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(words: &[&str]) -> Vec<String> {
        words.iter().map(|w| w.to_string()).collect()
    }

    #[test]
    fn options_parse() {
        let quick = parse(&args(&["--quick", "--out", "target/r"])).unwrap();
        assert!(quick.quick);
        assert!(quick.out.ends_with("target/r"));
        let full = parse(&[]).unwrap();
        assert!(!full.quick);
        assert!(full.out.ends_with("report"));
        assert!(parse(&args(&["--out"])).is_err());
        assert!(parse(&args(&["--fast"])).is_err());
    }
}
