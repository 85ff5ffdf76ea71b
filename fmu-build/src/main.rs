//! `cargo xtask <command>`: packages the PHHS FMU, runs it on the drive
//! cycles and runs every test suite.

mod demo;
mod digest;
mod docs;
mod dp_cli;
mod elf;
mod fmu_command;
mod host;
mod library;
mod licenses;
mod macho;
mod merge;
mod model_xml;
mod package;
mod platform;
mod reference;
mod release;
mod release_checks;
mod report;
mod sbom;
mod sweep;
mod test_runner;
mod tools;
mod workspace;

use std::process::ExitCode;

const USAGE: &str = "\
usage: cargo xtask <command> [options]

commands:
  fmu [--write-description]   build target/fmu/phhs.fmu; fails if modelDescription/
                              modelDescription.xml differs from the generator, unless
                              --write-description rewrites it
      --binary-only [--out DIR]
                              build this platform's library only, into target/fmu/
                              binary/<platform>/ (one release job per platform)
      --merge DIR... [--out FILE] [--rename FROM=TO]
                              pack the libraries of several --binary-only folders into
                              one FMU (default target/fmu/merged/phhs.fmu)
  demo [--verbose]            build the FMU, load it through its FMI 2.0 ABI and run it
                              on UDDS and JP 10-15 with the fixed rule, dpSchedule and
                              dpPolicy, printing the comparison; fails if a run departs
                              from the optimiser's or its energy balance does not close
  test [--quick]              run every test: cargo test --workspace, the FMU build, the
                              robustness and release checks and the Python suites in
                              tests/python (--quick: Rust unit tests, the FMU build
                              and the Python suites only; --release-checks: the FMU
                              build and the release checks only)
  report [--quick]            build the FMU and regenerate the paper's results with it
                              (fmpy) in target/report/ (--out DIR elsewhere; --quick:
                              the short CI variant)
  release [--fmu FILE] [--out DIR]
                              build the FMU (or take FILE) and write the release bundle
                              to target/release-bundle/: phhs-<version>.fmu, its .sha256,
                              the CycloneDX SBOM, the cross-check reference results
  dp --cycle FILE [...]       the DP optimiser on a drive cycle (--help for its options);
     --bake | --check | --compare   write / verify data/tables/, compare strategies
  sweep --spec FILE --out DIR [--scheduler ADDRESS] [--workers N]
                              a design-space sweep of the FMU on Dask (a LocalCluster,
                              or the scheduler at ADDRESS): DIR/results.parquet and
                              DIR/report.html (see the README, Design sweeps)
  readme-table                print the variable table in Markdown, for README.md
  help                        print this text";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (command, rest) = match args.split_first() {
        Some((command, rest)) => (command.as_str(), rest),
        None => ("help", &[][..]),
    };
    let result = match command {
        "fmu" => fmu_command::run(rest),
        "demo" => demo::run(rest),
        "test" => test_runner::run(rest),
        "report" => report::run(rest),
        "release" => release::run(rest),
        "dp" => dp_cli::run(rest),
        "sweep" => sweep::run(rest),
        "readme-table" => docs::print_readme_table(rest),
        "help" | "--help" | "-h" => {
            println!("{USAGE}");
            Ok(())
        }
        other => Err(format!("unknown command `{other}`\n\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
