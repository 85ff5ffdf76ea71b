//! `cargo xtask fmu`: builds this platform's FMU, or (`--binary-only`) its
//! library alone, or (`--merge`) packs the libraries of several platforms
//! into one FMU.

use std::path::PathBuf;

use crate::merge::{self, Rename};
use crate::package;
use crate::platform::Platform;
use crate::workspace::{self, display};

pub fn run(args: &[String]) -> Result<(), String> {
    let mut write_description = false;
    let mut binary_only = false;
    let mut merge_dirs: Option<Vec<PathBuf>> = None;
    let mut out: Option<PathBuf> = None;
    let mut renames = Vec::new();
    let mut args = args.iter();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--write-description" => write_description = true,
            "--binary-only" => binary_only = true,
            "--merge" => merge_dirs = Some(Vec::new()),
            "--out" => out = Some(workspace::root().join(value(args.next(), "--out")?)),
            "--rename" => renames.push(Rename::parse(value(args.next(), "--rename")?)?),
            dir if !dir.starts_with("--") && merge_dirs.is_some() => {
                if let Some(dirs) = merge_dirs.as_mut() {
                    dirs.push(workspace::root().join(dir));
                }
            }
            other => return Err(format!("fmu: unknown option `{other}`")),
        }
    }
    if let Some(dirs) = merge_dirs {
        let out = out.unwrap_or_else(|| workspace::fmu_dir().join("merged").join("phhs.fmu"));
        return merge::run(&dirs, &renames, &out).map(|built| built.print());
    }
    if !renames.is_empty() {
        return Err("fmu: --rename belongs to --merge".into());
    }
    if binary_only {
        let platform = Platform::host()?;
        let out = out.unwrap_or_else(|| package::binary_dir(&platform));
        let artefact = package::build_binary(&platform, &out, write_description)?;
        println!("library: {}", display(&artefact.library.stripped));
        println!("debug:   {}", display(&artefact.library.debug));
        return Ok(());
    }
    if out.is_some() {
        return Err("fmu: --out belongs to --binary-only or --merge".into());
    }
    package::build(write_description)?.print();
    Ok(())
}

fn value<'a>(arg: Option<&'a String>, option: &str) -> Result<&'a str, String> {
    arg.map(String::as_str)
        .ok_or_else(|| format!("fmu: {option} needs a value"))
}
