//! `cargo xtask test`: every test of the project, in three phases:
//! 1. `cargo test --workspace` (debug),
//! 2. the release FMU build (`cargo xtask fmu`),
//! 3. the Python suites in `tests/python` against that FMU, in a venv at
//!    `target/venv` kept in step with `tests/python/requirements.txt`.
//!
//! Between 2 and 3 (not with `--quick`), the robustness checks that need
//! their own build: the panic test, valgrind memcheck and a short fuzz run;
//! then the release checks of the FMU ([`crate::release_checks`]).
//!
//! Each phase prints its result; pytest runs last so that its summary line is
//! the last line printed, which is what CI reads.

use std::fs;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::package;
use crate::release_checks;
use crate::workspace::{self, display};

/// Passed, failed and ignored test counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Counts {
    passed: u64,
    failed: u64,
    ignored: u64,
}

pub fn run(args: &[String]) -> Result<(), String> {
    let mut quick = false;
    for arg in args {
        match arg.as_str() {
            "--quick" => quick = true,
            "--release-checks" if args.len() == 1 => return release_checks_alone(),
            other => return Err(format!("test: unknown option `{other}`")),
        }
    }
    let mut failures: Vec<String> = Vec::new();

    let rust = rust_tests(quick);
    match &rust {
        Ok(counts) if counts.failed == 0 => println!(
            "[1/3] cargo test: ok ({} passed, {} ignored)",
            counts.passed, counts.ignored
        ),
        Ok(counts) => fail(
            &mut failures,
            format!(
                "[1/3] cargo test: FAILED ({} passed, {} failed)",
                counts.passed, counts.failed
            ),
        ),
        Err(message) => fail(
            &mut failures,
            format!("[1/3] cargo test: FAILED ({message})"),
        ),
    }

    let fmu = package::build(false);
    match &fmu {
        Ok(built) => println!(
            "[2/3] FMU build: ok ({}, {} bytes, sha256 {})",
            display(&built.path),
            built.size_bytes,
            built.sha256_hex
        ),
        Err(message) => fail(
            &mut failures,
            format!("[2/3] FMU build: FAILED ({message})"),
        ),
    }

    let python_dir = workspace::root().join("tests").join("python");
    if !quick {
        robustness(&mut failures);
        if let Ok(built) = &fmu {
            release_phase(built, &python_dir, &mut failures);
        }
    }

    let python_ok = if !has_python_tests(&python_dir) {
        println!(
            "[3/3] pytest: skipped: {} has no tests yet",
            display(&python_dir)
        );
        // With no pytest summary, close on the plain count line CI reads.
        if let Ok(counts) = rust {
            println!("rust: {} passed, {} failed", counts.passed, counts.failed);
        }
        true
    } else {
        match &fmu {
            Ok(built) => python_tests(&python_dir, &built.path),
            Err(_) => {
                println!("[3/3] pytest: not run, the FMU did not build");
                false
            }
        }
    };
    if failures.is_empty() && python_ok {
        Ok(())
    } else {
        // Every failure is already printed; exiting here keeps the pytest
        // summary as the last line.
        std::process::exit(1)
    }
}

/// The robustness checks that are not tests of the default build
/// (docs/guarantees.md): the panic test, which needs the `panic-hook`
/// feature, valgrind memcheck from the C host, and a short fuzz run.
fn robustness(failures: &mut Vec<String>) {
    let root = workspace::root();
    let mut panic_test = workspace::cargo();
    panic_test.args(["test", "--package", "phhs", "--features", "panic-hook"]);
    panic_test.args(["--test", "robust", "panic::"]);
    let mut fuzz = Command::new(root.join("scripts").join("fuzz.sh"));
    fuzz.arg("20");
    let checks = [
        ("panic safety (--features panic-hook)", panic_test),
        (
            "memcheck (scripts/memcheck.sh)",
            Command::new(root.join("scripts").join("memcheck.sh")),
        ),
        ("fuzz (scripts/fuzz.sh 20)", fuzz),
    ];
    for (what, mut command) in checks {
        println!("[robust] {what}");
        match command.current_dir(&root).status() {
            Ok(status) if status.success() => println!("[robust] {what}: ok"),
            Ok(status) => fail(failures, format!("[robust] {what}: FAILED ({status})")),
            Err(err) => fail(failures, format!("[robust] {what}: FAILED to start: {err}")),
        }
    }
}

/// `--release-checks`: the FMU build and the release checks alone.
fn release_checks_alone() -> Result<(), String> {
    let fmu = package::build(false)?;
    fmu.print();
    let mut failures = Vec::new();
    release_phase(
        &fmu,
        &workspace::root().join("tests").join("python"),
        &mut failures,
    );
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!("{} release checks failed", failures.len()))
    }
}

/// The release checks, with the Python suite's venv for fmpy.
fn release_phase(fmu: &package::BuiltFmu, python_dir: &Path, failures: &mut Vec<String>) {
    match prepare_venv(python_dir) {
        Ok(python) => release_checks::run(fmu, &python, failures),
        Err(message) => fail(
            failures,
            format!("[release] FAILED to set up the Python environment: {message}"),
        ),
    }
}

/// Prints a failed phase at once and remembers it for the exit status.
fn fail(failures: &mut Vec<String>, message: String) {
    println!("{message}");
    failures.push(message);
}

/// Runs the Rust tests, echoing their output and adding up the counts of
/// every `test result:` line.
fn rust_tests(quick: bool) -> Result<Counts, String> {
    let mut command = workspace::cargo();
    command.args(["test", "--workspace", "--no-fail-fast"]);
    if quick {
        command.arg("--lib");
    }
    println!("[1/3] cargo {}", workspace::shell_words(command.get_args()));
    let mut child = command
        .stdout(Stdio::piped())
        .spawn()
        .map_err(|err| format!("cannot start cargo: {err}"))?;
    let stdout = child.stdout.take().expect("stdout is piped");
    let mut total = Counts::default();
    let mut summaries = 0;
    for line in BufReader::new(stdout).lines() {
        let line = line.map_err(|err| format!("cannot read cargo's output: {err}"))?;
        println!("{line}");
        if let Some(counts) = parse_test_result(&line) {
            total.passed += counts.passed;
            total.failed += counts.failed;
            total.ignored += counts.ignored;
            summaries += 1;
        }
    }
    let status = child.wait().map_err(|err| format!("cargo test: {err}"))?;
    if summaries == 0 && !status.success() {
        return Err(format!(
            "the tests did not build ({status}); see the errors above"
        ));
    }
    if summaries == 0 {
        return Err("cargo test ran no test binary".to_string());
    }
    if !status.success() && total.failed == 0 {
        return Err(format!("cargo test failed to build or run ({status})"));
    }
    Ok(total)
}

/// Parses libtest's `test result: ok. 12 passed; 0 failed; 1 ignored; ...`.
fn parse_test_result(line: &str) -> Option<Counts> {
    let rest = line.trim().strip_prefix("test result: ")?;
    let (_, counts) = rest.split_once(". ")?;
    let mut result = Counts::default();
    for part in counts.split(';') {
        let mut words = part.split_whitespace();
        let (Some(number), Some(label)) = (words.next(), words.next()) else {
            continue;
        };
        let Ok(number) = number.parse::<u64>() else {
            continue;
        };
        match label {
            "passed" => result.passed = number,
            "failed" => result.failed = number,
            "ignored" => result.ignored = number,
            _ => {}
        }
    }
    Some(result)
}

/// Whether `dir` holds any pytest module (`test_*.py` or `*_test.py`).
fn has_python_tests(dir: &Path) -> bool {
    let Ok(entries) = fs::read_dir(dir) else {
        return false;
    };
    entries.flatten().any(|entry| {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            name != "__pycache__" && has_python_tests(&path)
        } else {
            name.ends_with(".py") && (name.starts_with("test_") || name.ends_with("_test.py"))
        }
    })
}

/// Prepares the venv and runs pytest; its output, summary last, goes straight
/// to the terminal.
fn python_tests(python_dir: &Path, fmu: &Path) -> bool {
    let python = match prepare_venv(python_dir) {
        Ok(python) => python,
        Err(message) => {
            println!("[3/3] pytest: FAILED to set up the Python environment: {message}");
            return false;
        }
    };
    let fmu = std::path::absolute(fmu).unwrap_or_else(|_| fmu.to_path_buf());
    println!(
        "[3/3] pytest {} -q (PHHS_FMU={})",
        display(python_dir),
        fmu.display()
    );
    let status = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(python_dir)
        .current_dir(workspace::root())
        .env("PHHS_FMU", &fmu)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .status();
    match status {
        Ok(status) => status.success(),
        Err(err) => {
            println!("[3/3] pytest: FAILED to start {}: {err}", python.display());
            false
        }
    }
}

/// The shared venv with the Python suite's pinned requirements; returns its
/// python.
fn prepare_venv(python_dir: &Path) -> Result<PathBuf, String> {
    let requirements = python_dir.join("requirements.txt");
    workspace::python_venv(&[requirements], "requirements.sha256", "[3/3]")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn libtest_summaries_are_counted() {
        let ok = parse_test_result("test result: ok. 12 passed; 0 failed; 3 ignored; 0 measured; 0 filtered out; finished in 0.01s");
        assert_eq!(
            ok,
            Some(Counts {
                passed: 12,
                failed: 0,
                ignored: 3
            })
        );
        let failed = parse_test_result(
            "test result: FAILED. 4 passed; 2 failed; 0 ignored; 0 measured; 0 filtered out",
        );
        assert_eq!(failed.map(|c| (c.passed, c.failed)), Some((4, 2)));
        assert_eq!(parse_test_result("running 3 tests"), None);
    }

    #[test]
    fn pytest_modules_are_found_in_subdirectories() {
        let dir = std::env::temp_dir().join(format!("phhs-pytests-{}", std::process::id()));
        let nested = dir.join("suite");
        fs::create_dir_all(&nested).unwrap();
        fs::write(dir.join("requirements.txt"), "fmpy\n").unwrap();
        fs::write(dir.join("conftest.py"), "").unwrap();
        assert!(!has_python_tests(&dir));
        fs::write(nested.join("test_fmu.py"), "def test_x(): pass\n").unwrap();
        assert!(has_python_tests(&dir));
        fs::remove_dir_all(&dir).unwrap();
    }
}
