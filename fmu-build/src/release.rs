//! `cargo xtask release`: what a release pipeline attaches, in
//! `target/release-bundle/` (not `target/release/`, which is cargo's own
//! release-profile directory):
//!
//! - `phhs-<version>.fmu` and `phhs-<version>.fmu.sha256` (`sha256sum -c`);
//! - `phhs-<version>.cdx.json`, the CycloneDX SBOM of the crates in its
//!   libraries ([`crate::sbom`]), validated against the CycloneDX 1.5 schema;
//! - `cross-check/`, reference results of a UDDS run in the layout of the
//!   FMI cross-check repository, `fmus/2.0/cs/<platform>/phhs-fmu/<version>/
//!   PHHS/` with `PHHS.fmu`, `PHHS_in.csv`, `PHHS_ref.csv`, `PHHS_ref.opt`
//!   and `ReadMe.txt`, one folder per FMI 2.0 platform of the FMU, checked
//!   with fmpy's validator (`fmpy.cross_check.validate_vendor_repo`), and
//!   the same tree zipped as `phhs-<version>-cross-check.zip`.
//!
//! `--fmu FILE` bundles an FMU made elsewhere (the merged one of the release
//! workflow) instead of building this platform's.

use std::fs;
use std::path::{Path, PathBuf};

use crate::digest::sha256_hex;
use crate::licenses;
use crate::package::{self, Entry};
use crate::platform;
use crate::reference;
use crate::sbom;
use crate::workspace::{self, display};

/// The FMI 2.0 platform folders the cross-check repository knows.
const CROSS_CHECK_PLATFORMS: [&str; 6] =
    ["darwin64", "linux32", "linux64", "win32", "win64", "c-code"];
const EXPORTING_TOOL: &str = "phhs-fmu";
const CYCLE: &str = "data/cycles/udds.csv";

pub fn run(args: &[String]) -> Result<(), String> {
    let mut fmu: Option<PathBuf> = None;
    let mut out = workspace::target_dir().join("release-bundle");
    let mut args = args.iter();
    while let Some(arg) = args.next() {
        let mut value = || {
            args.next()
                .map(|v| workspace::root().join(v))
                .ok_or_else(|| format!("release: {arg} needs a value"))
        };
        match arg.as_str() {
            "--fmu" => fmu = Some(value()?),
            "--out" => out = value()?,
            other => return Err(format!("release: unknown option `{other}`")),
        }
    }
    let fmu = match fmu {
        Some(path) => path,
        None => package::build(false)?.path,
    };
    let bundle = write_bundle(&fmu, &out)?;
    println!("release bundle in {}:", display(&out));
    for file in bundle {
        println!("  {}", display(&file));
    }
    Ok(())
}

/// The value of `attribute` on the description's root element.
fn root_attribute(description: &str, attribute: &str) -> Result<String, String> {
    let root = description
        .split_once("<fmiModelDescription")
        .map(|(_, rest)| rest.split_once('>').map_or(rest, |(tag, _)| tag))
        .ok_or("the description has no fmiModelDescription element")?;
    let key = format!(" {attribute}=\"");
    root.split_once(&key)
        .and_then(|(_, rest)| rest.split_once('"'))
        .map(|(value, _)| value.to_string())
        .ok_or_else(|| format!("the description has no {attribute} attribute"))
}

/// Writes the bundle of `fmu` into `out`; returns the files written.
pub fn write_bundle(fmu: &Path, out: &Path) -> Result<Vec<PathBuf>, String> {
    let bytes = fs::read(fmu).map_err(|err| format!("cannot read {}: {err}", display(fmu)))?;
    let files = package::archive_files(&bytes).map_err(|err| format!("{}: {err}", display(fmu)))?;
    let description = files
        .iter()
        .find(|(name, _)| name == package::DESCRIPTION_ENTRY)
        .map(|(_, contents)| String::from_utf8_lossy(contents).into_owned())
        .ok_or_else(|| format!("{} has no {}", display(fmu), package::DESCRIPTION_ENTRY))?;
    let version = root_attribute(&description, "version")?;
    let model_name = root_attribute(&description, "modelName")?;
    if out.exists() {
        fs::remove_dir_all(out).map_err(|err| format!("cannot clear {}: {err}", display(out)))?;
    }
    fs::create_dir_all(out).map_err(|err| format!("cannot create {}: {err}", display(out)))?;
    let fmu_name = format!("phhs-{version}.fmu");
    let fmu_sha256 = sha256_hex(&bytes);
    let mut written = Vec::new();
    let mut write = |name: &str, contents: &[u8]| -> Result<PathBuf, String> {
        let path = out.join(name);
        fs::write(&path, contents)
            .map_err(|err| format!("cannot write {}: {err}", display(&path)))?;
        written.push(path.clone());
        Ok(path)
    };
    write(&fmu_name, &bytes)?;
    write(
        &format!("{fmu_name}.sha256"),
        format!("{fmu_sha256}  {fmu_name}\n").as_bytes(),
    )?;

    let mut targets = Vec::new();
    for (name, contents) in files
        .iter()
        .filter(|(name, _)| name.starts_with("binaries/"))
    {
        let found = platform::rust_targets_of(contents).map_err(|err| format!("{name}: {err}"))?;
        targets.extend(found);
    }
    targets.sort_unstable();
    targets.dedup();
    let crates = licenses::library_crates(&targets)?;
    let lock = fs::read_to_string(workspace::root().join("Cargo.lock"))
        .map_err(|err| format!("cannot read Cargo.lock: {err}"))?;
    let subject = sbom::Subject {
        version: &version,
        fmu_file: &fmu_name,
        fmu_sha256: &fmu_sha256,
        rust_version: &licenses::rust_version()?,
    };
    let bom = sbom::cyclonedx(&subject, &crates, &sbom::lock_checksums(&lock));
    let bom_text = serde_json::to_string_pretty(&bom).map_err(|err| err.to_string())? + "\n";
    let sbom_path = write(&format!("phhs-{version}.cdx.json"), bom_text.as_bytes())?;
    let python = reference::python()?;
    let mut validate = reference::command(&python, "validate-sbom");
    validate.arg("--sbom").arg(&sbom_path);
    workspace::run_checked(&mut validate, "the SBOM's schema validation")?;

    let cross_check = out.join("cross-check");
    let platforms: Vec<&str> = CROSS_CHECK_PLATFORMS
        .into_iter()
        .filter(|p| {
            files
                .iter()
                .any(|(name, _)| name.starts_with(&format!("binaries/{p}/")))
        })
        .collect();
    write_cross_check(
        &python,
        fmu,
        &cross_check,
        &platforms,
        &version,
        &model_name,
    )?;
    let archive = zip_tree(&cross_check)?;
    write(&format!("phhs-{version}-cross-check.zip"), &archive)?;
    written.push(cross_check);
    Ok(written)
}

/// The cross-check tree for `platforms`: the reference run on this host's
/// platform, copied to the others, then validated.
fn write_cross_check(
    python: &Path,
    fmu: &Path,
    root: &Path,
    platforms: &[&str],
    version: &str,
    model_name: &str,
) -> Result<(), String> {
    let host = package::fmi2_folder(&platform::Platform::host()?);
    if !platforms.contains(&host) {
        return Err(format!(
            "the FMU has no {host} library, so this machine cannot compute its reference results"
        ));
    }
    let folder = |platform: &str| {
        root.join("fmus/2.0/cs")
            .join(platform)
            .join(EXPORTING_TOOL)
            .join(version)
            .join(model_name)
    };
    let first = folder(host);
    fs::create_dir_all(&first)
        .map_err(|err| format!("cannot create {}: {err}", display(&first)))?;
    let mut command = reference::command(python, "write");
    command
        .arg("--fmu")
        .arg(fmu)
        .arg("--cycle")
        .arg(workspace::root().join(CYCLE))
        .arg("--dir")
        .arg(&first);
    workspace::run_checked(
        &mut command,
        "the reference run (scripts/release/reference.py)",
    )?;
    let fmu_copy = first.join(format!("{model_name}.fmu"));
    fs::copy(fmu, &fmu_copy).map_err(|err| format!("cannot copy the FMU: {err}"))?;
    let readme = read_me(model_name, version, host, platforms);
    fs::write(first.join("ReadMe.txt"), readme)
        .map_err(|err| format!("cannot write ReadMe.txt: {err}"))?;
    for platform in platforms.iter().filter(|p| **p != host) {
        let dir = folder(platform);
        fs::create_dir_all(&dir)
            .map_err(|err| format!("cannot create {}: {err}", display(&dir)))?;
        for entry in fs::read_dir(&first)
            .map_err(|err| err.to_string())?
            .flatten()
        {
            fs::copy(entry.path(), dir.join(entry.file_name()))
                .map_err(|err| format!("cannot copy {}: {err}", display(&entry.path())))?;
        }
    }
    let mut validate = reference::command(python, "validate-repo");
    validate
        .arg("--repo")
        .arg(root)
        .arg("--fmus")
        .arg(platforms.len().to_string());
    workspace::run_checked(&mut validate, "the cross-check validation (fmpy)")
}

fn read_me(model_name: &str, version: &str, host: &str, platforms: &[&str]) -> String {
    format!(
        "{model_name} {version}: a parallel hydraulic hybrid system (pump/motor, gas accumulator,\n\
         two-ratio torque coupler, clutch) as an FMI 2.0 Co-Simulation FMU, exported by phhs-fmu.\n\n\
         Experiment: the US EPA UDDS drive cycle (data/cycles/udds.csv of the project), 1369 s.\n\
         {model_name}_in.csv holds the inputs vehicle.speed and vehicle.torqueDemand of each 1 s\n\
         stage (the mean speed and the backward road-load torque of the 3600 kg default vehicle),\n\
         held constant over the stage: every stage has a row at its start and one at its end.\n\
         control.displacementCommand and control.ratioCommand keep their start values; every\n\
         parameter keeps its default (control.mode = fixed, the paper's rule without DP).\n\
         Communication step 1 s ({model_name}_ref.opt); the FMU integrates exactly within a step, so\n\
         the results do not depend on the step size.\n\n\
         {model_name}_ref.csv: the outputs at every communication point, computed with fmpy\n\
         {fmpy} on {host}. Platforms in this FMU: {platforms}. The release workflow runs the same\n\
         experiment with this FMU on each of them and compares with this file.\n",
        fmpy = "0.3.32",
        platforms = platforms.join(", "),
    )
}

/// The files under `dir`, zipped in sorted order with fixed metadata.
fn zip_tree(dir: &Path) -> Result<Vec<u8>, String> {
    let mut files = Vec::new();
    collect_files(dir, dir, &mut files)?;
    files.sort();
    let contents = files
        .iter()
        .map(|(_, path)| {
            fs::read(path).map_err(|err| format!("cannot read {}: {err}", display(path)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let entries: Vec<Entry> = files
        .iter()
        .zip(&contents)
        .map(|((name, _), bytes)| Entry::file(name, bytes))
        .collect();
    package::pack(&entries)
}

fn collect_files(
    root: &Path,
    dir: &Path,
    files: &mut Vec<(String, PathBuf)>,
) -> Result<(), String> {
    for entry in fs::read_dir(dir)
        .map_err(|err| format!("cannot list {}: {err}", display(dir)))?
        .flatten()
    {
        let path = entry.path();
        if path.is_dir() {
            collect_files(root, &path, files)?;
        } else {
            let name = path
                .strip_prefix(root)
                .unwrap_or(&path)
                .to_string_lossy()
                .replace('\\', "/");
            files.push((name, path));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn root_attributes_are_read_from_the_root_element_only() {
        let xml = "<?xml version=\"1.0\"?>\n<fmiModelDescription fmiVersion=\"2.0\" modelName=\"PHHS\" version=\"0.1.0\">\n<Unit version=\"9\"/>";
        assert_eq!(root_attribute(xml, "version").unwrap(), "0.1.0");
        assert_eq!(root_attribute(xml, "modelName").unwrap(), "PHHS");
        assert!(root_attribute(xml, "guid").is_err());
    }

    #[test]
    fn the_read_me_names_the_experiment_and_the_platforms() {
        let text = read_me("PHHS", "0.1.0", "linux64", &["linux64", "win64"]);
        assert!(text.contains("UDDS"));
        assert!(text.contains("PHHS_ref.csv"));
        assert!(text.contains("Platforms in this FMU: linux64, win64."));
    }
}
