//! `documentation/licenses/` of the FMU: the licence texts of every crate
//! compiled into the library (this one included) and of the Rust standard
//! library, with an index of crate, version and SPDX expression.
//!
//! The crates are the library's normal dependency tree for the targets the
//! FMU ships (`cargo metadata --filter-platform`; no dev or build
//! dependencies, which are not linked in); the texts are the crates' own
//! licence files from their sources in the cargo registry.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Deserialize;

use crate::workspace;

/// Where the licence files go inside the FMU.
pub const LICENSES_DIR: &str = "documentation/licenses";
pub const INDEX_ENTRY: &str = "documentation/licenses/index.txt";

/// A crate compiled into the library.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Crate {
    pub name: String,
    pub version: String,
    /// The SPDX expression of its manifest (`license`), or a note when it
    /// names only a file.
    pub license: String,
    /// The folder of its `Cargo.toml`.
    pub dir: PathBuf,
    /// The manifest's `license-file`, relative to `dir`.
    pub license_file: Option<String>,
    /// `registry+...` for crates.io crates, `None` for path crates.
    pub source: Option<String>,
    /// Its normal dependencies, as `name@version`, sorted.
    pub dependencies: Vec<String>,
}

impl Crate {
    /// The crate's folder under `documentation/licenses/`.
    pub fn folder(&self) -> String {
        format!("{LICENSES_DIR}/{}-{}", self.name, self.version)
    }
}

#[derive(Deserialize)]
struct Metadata {
    packages: Vec<Package>,
    resolve: Resolve,
}

#[derive(Deserialize)]
struct Package {
    id: String,
    name: String,
    version: String,
    license: Option<String>,
    license_file: Option<String>,
    manifest_path: PathBuf,
    source: Option<String>,
}

#[derive(Deserialize)]
struct Resolve {
    nodes: Vec<Node>,
    root: Option<String>,
}

#[derive(Deserialize)]
struct Node {
    id: String,
    deps: Vec<NodeDep>,
}

#[derive(Deserialize)]
struct NodeDep {
    pkg: String,
    dep_kinds: Vec<DepKind>,
}

#[derive(Deserialize)]
struct DepKind {
    kind: Option<String>,
}

/// The crates of the `phhs` library for `rust_targets`, sorted by name and
/// version. The registry sources are fetched first, so their licence
/// files are there.
pub fn library_crates(rust_targets: &[&str]) -> Result<Vec<Crate>, String> {
    let mut fetch = workspace::cargo();
    fetch.args(["fetch", "--locked", "--quiet"]);
    for target in rust_targets {
        fetch.args(["--target", target]);
    }
    workspace::run_checked(&mut fetch, "cargo fetch")?;
    let mut command = workspace::cargo();
    command.args(["metadata", "--format-version", "1", "--locked"]);
    for target in rust_targets {
        command.args(["--filter-platform", target]);
    }
    let stdout = workspace::output_checked(&mut command, "cargo metadata")?;
    let metadata: Metadata = serde_json::from_slice(&stdout)
        .map_err(|err| format!("cannot read cargo metadata's output: {err}"))?;
    crates_of(&metadata, "phhs")
}

/// The normal-dependency closure of the package `root_name`, itself included.
fn crates_of(metadata: &Metadata, root_name: &str) -> Result<Vec<Crate>, String> {
    let packages: BTreeMap<&str, &Package> = metadata
        .packages
        .iter()
        .map(|p| (p.id.as_str(), p))
        .collect();
    let nodes: BTreeMap<&str, &Node> = metadata
        .resolve
        .nodes
        .iter()
        .map(|n| (n.id.as_str(), n))
        .collect();
    let root = metadata
        .packages
        .iter()
        .find(|p| p.name == root_name && p.source.is_none())
        .map(|p| p.id.as_str())
        .or(metadata.resolve.root.as_deref())
        .ok_or_else(|| format!("cargo metadata lists no package {root_name}"))?;
    let mut seen = BTreeSet::new();
    let mut stack = vec![root];
    while let Some(id) = stack.pop() {
        if !seen.insert(id) {
            continue;
        }
        let node = nodes
            .get(id)
            .ok_or_else(|| format!("cargo metadata has no resolve node for {id}"))?;
        for dep in &node.deps {
            if dep.dep_kinds.iter().any(|k| k.kind.is_none()) {
                stack.push(dep.pkg.as_str());
            }
        }
    }
    let name_at_version = |id: &str| {
        let p = packages[id];
        format!("{}@{}", p.name, p.version)
    };
    let mut crates: Vec<Crate> = seen
        .into_iter()
        .map(|id| {
            let p = packages[id];
            let mut dependencies: Vec<String> = nodes[id]
                .deps
                .iter()
                .filter(|d| d.dep_kinds.iter().any(|k| k.kind.is_none()))
                .map(|d| name_at_version(&d.pkg))
                .collect();
            dependencies.sort();
            Crate {
                name: p.name.clone(),
                version: p.version.clone(),
                license: p.license.clone().unwrap_or_else(|| match &p.license_file {
                    Some(file) => format!("see {file}"),
                    None => "unspecified".to_string(),
                }),
                dir: p
                    .manifest_path
                    .parent()
                    .map(Path::to_path_buf)
                    .unwrap_or_default(),
                license_file: p.license_file.clone(),
                source: p.source.clone(),
                dependencies,
            }
        })
        .collect();
    crates.sort();
    Ok(crates)
}

/// Whether a file in a crate's root is one of its licence or notice texts.
fn is_license_file(name: &str) -> bool {
    let upper = name.to_ascii_uppercase();
    [
        "LICENSE",
        "LICENCE",
        "COPYING",
        "COPYRIGHT",
        "NOTICE",
        "UNLICENSE",
    ]
    .iter()
    .any(|prefix| upper.starts_with(prefix))
}

/// The licence files of `krate`: its `license-file` and every licence or
/// notice file in its root, sorted.
pub fn license_files(krate: &Crate) -> Result<Vec<PathBuf>, String> {
    let mut files = BTreeSet::new();
    if let Some(file) = &krate.license_file {
        files.insert(krate.dir.join(file));
    }
    let entries = fs::read_dir(&krate.dir)
        .map_err(|err| format!("cannot list {}: {err}", krate.dir.display()))?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if is_license_file(&name) && entry.path().is_file() {
            files.insert(entry.path());
        }
    }
    Ok(files.into_iter().collect())
}

/// One file of `documentation/licenses/`.
pub struct LicenseEntry {
    pub name: String,
    pub contents: Vec<u8>,
}

/// The files of `documentation/licenses/` for `crates`, index first; fails
/// naming every crate without a licence text.
pub fn entries(crates: &[Crate]) -> Result<Vec<LicenseEntry>, String> {
    let mut files = Vec::new();
    let mut missing = Vec::new();
    let mut rows = Vec::new();
    for krate in crates {
        let paths = license_files(krate)?;
        if paths.is_empty() {
            missing.push(format!(
                "{} {} ({})",
                krate.name,
                krate.version,
                krate.dir.display()
            ));
            continue;
        }
        let mut names = Vec::new();
        for path in paths {
            let file_name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let contents =
                fs::read(&path).map_err(|err| format!("cannot read {}: {err}", path.display()))?;
            names.push(file_name.clone());
            files.push(LicenseEntry {
                name: format!("{}/{file_name}", krate.folder()),
                contents,
            });
        }
        rows.push(IndexRow {
            name: krate.name.clone(),
            version: krate.version.clone(),
            license: krate.license.clone(),
            files: names.join(" "),
        });
    }
    if !missing.is_empty() {
        return Err(format!(
            "no licence file found for {}; the FMU cannot ship without their licence texts",
            missing.join(", ")
        ));
    }
    let (rust_row, rust_file) = rust_standard_library()?;
    rows.push(rust_row);
    files.push(rust_file);
    let mut all = vec![LicenseEntry {
        name: INDEX_ENTRY.to_string(),
        contents: index_text(&rows).into_bytes(),
    }];
    files.sort_by(|a, b| a.name.cmp(&b.name));
    all.extend(files);
    Ok(all)
}

struct IndexRow {
    name: String,
    version: String,
    license: String,
    files: String,
}

fn index_text(rows: &[IndexRow]) -> String {
    let width = |f: fn(&IndexRow) -> &str, title: &str| {
        rows.iter()
            .map(|r| f(r).len())
            .chain([title.len()])
            .max()
            .unwrap_or(0)
    };
    let widths = [
        width(|r| &r.name, "crate"),
        width(|r| &r.version, "version"),
        width(|r| &r.license, "license (SPDX)"),
    ];
    let line = |cells: [&str; 4]| {
        format!(
            "{:<a$}  {:<b$}  {:<c$}  {}\n",
            cells[0],
            cells[1],
            cells[2],
            cells[3],
            a = widths[0],
            b = widths[1],
            c = widths[2]
        )
        .trim_end()
        .to_string()
            + "\n"
    };
    let mut text = String::from(
        "Licences of the code compiled into the PHHS FMU's libraries.\n\
         Each crate's own licence files are in the folder <crate>-<version>/ beside\n\
         this index. The libraries link dynamically to the operating system's own\n\
         libraries only (the C library on Linux, libSystem on macOS, the system DLLs\n\
         on Windows, where the C runtime is linked in).\n\n",
    );
    text += &line(["crate", "version", "license (SPDX)", "files"]);
    for row in rows {
        text += &line([&row.name, &row.version, &row.license, &row.files]);
    }
    text
}

/// What the toolchain's rustc prints for `arg`.
fn ask_rustc(arg: &str) -> Result<String, String> {
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let output = Command::new(&rustc)
        .arg(arg)
        .current_dir(workspace::root())
        .output()
        .map_err(|err| format!("cannot run rustc {arg}: {err}"))?;
    Ok(String::from_utf8_lossy(&output.stdout).trim().to_string())
}

/// The version of the rustc that builds the library (`1.95.0`).
pub fn rust_version() -> Result<String, String> {
    let version = ask_rustc("--version")?;
    Ok(version
        .split_whitespace()
        .nth(1)
        .unwrap_or("unknown")
        .to_string())
}

/// The Rust standard library's copyright notices, from the toolchain that
/// builds the FMU (`share/doc/rust/COPYRIGHT-library.html`, part of rustc).
fn rust_standard_library() -> Result<(IndexRow, LicenseEntry), String> {
    let version = rust_version()?;
    let sysroot = PathBuf::from(ask_rustc("--print=sysroot")?);
    let file = sysroot.join("share/doc/rust/COPYRIGHT-library.html");
    let contents = fs::read(&file).map_err(|err| {
        format!(
            "cannot read the Rust standard library's notices {}: {err}",
            file.display()
        )
    })?;
    let folder = format!("{LICENSES_DIR}/rust-std-{version}");
    Ok((
        IndexRow {
            name: "Rust standard library".into(),
            version: version.clone(),
            license: "MIT OR Apache-2.0 (with the notices of its dependencies)".into(),
            files: "COPYRIGHT-library.html".into(),
        },
        LicenseEntry {
            name: format!("{folder}/COPYRIGHT-library.html"),
            contents,
        },
    ))
}

/// The crates of `crates` that have no licence text among `entry_names` or
/// no line in `index`: the FMU's licence check.
pub fn crates_without_license(
    crates: &[(String, String)],
    entry_names: &[String],
    index: &str,
) -> Vec<String> {
    crates
        .iter()
        .filter(|(name, version)| {
            let folder = format!("{LICENSES_DIR}/{name}-{version}/");
            let has_text = entry_names
                .iter()
                .any(|e| e.starts_with(&folder) && e.len() > folder.len());
            let listed = index.lines().any(|line| {
                let mut cells = line.split_whitespace();
                cells.next() == Some(name.as_str()) && cells.next() == Some(version.as_str())
            });
            !(has_text && listed)
        })
        .map(|(name, version)| format!("{name} {version}"))
        .collect()
}

/// Prints the crate list, for `cargo xtask fmu` and the release summary.
pub fn describe(crates: &[Crate]) -> String {
    format!(
        "{} crates ({}) and the Rust standard library",
        crates.len(),
        crates
            .iter()
            .map(|c| format!("{} {}", c.name, c.version))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metadata(json: &str) -> Metadata {
        serde_json::from_str(json).unwrap()
    }

    const SAMPLE: &str = r#"{
      "packages": [
        {"id": "root", "name": "phhs", "version": "0.1.0", "license": "MIT OR Apache-2.0",
         "license_file": null, "manifest_path": "/w/Cargo.toml", "source": null},
        {"id": "a", "name": "sha2", "version": "0.10.9", "license": "MIT OR Apache-2.0",
         "license_file": null, "manifest_path": "/r/sha2/Cargo.toml", "source": "registry+x"},
        {"id": "b", "name": "digest", "version": "0.10.7", "license": null,
         "license_file": "LICENSE.txt", "manifest_path": "/r/digest/Cargo.toml", "source": "registry+x"},
        {"id": "c", "name": "version_check", "version": "0.9.5", "license": "MIT",
         "license_file": null, "manifest_path": "/r/vc/Cargo.toml", "source": "registry+x"},
        {"id": "d", "name": "proptest", "version": "1.0.0", "license": "MIT",
         "license_file": null, "manifest_path": "/r/pt/Cargo.toml", "source": "registry+x"}
      ],
      "resolve": {"root": null, "nodes": [
        {"id": "root", "deps": [
          {"pkg": "a", "dep_kinds": [{"kind": null}]},
          {"pkg": "d", "dep_kinds": [{"kind": "dev"}]}]},
        {"id": "a", "deps": [
          {"pkg": "b", "dep_kinds": [{"kind": null}]},
          {"pkg": "c", "dep_kinds": [{"kind": "build"}]}]},
        {"id": "b", "deps": []},
        {"id": "c", "deps": []},
        {"id": "d", "deps": []}
      ]}
    }"#;

    #[test]
    fn only_normal_dependencies_are_in_the_library() {
        let crates = crates_of(&metadata(SAMPLE), "phhs").unwrap();
        let names: Vec<&str> = crates.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["digest", "phhs", "sha2"]);
        assert_eq!(crates[1].dependencies, ["sha2@0.10.9"]);
        assert_eq!(crates[2].dependencies, ["digest@0.10.7"]);
        let digest = &crates[0];
        assert_eq!(digest.license, "see LICENSE.txt");
        assert_eq!(digest.license_file.as_deref(), Some("LICENSE.txt"));
        assert_eq!(digest.dir, Path::new("/r/digest"));
        assert_eq!(digest.folder(), "documentation/licenses/digest-0.10.7");
    }

    #[test]
    fn licence_and_notice_files_are_recognised() {
        for name in [
            "LICENSE",
            "LICENSE-MIT",
            "license.txt",
            "LICENCE",
            "COPYING",
            "NOTICE",
            "UNLICENSE",
            "COPYRIGHT",
        ] {
            assert!(is_license_file(name), "{name}");
        }
        for name in ["README.md", "Cargo.toml", "src"] {
            assert!(!is_license_file(name), "{name}");
        }
    }

    #[test]
    fn a_crate_without_a_licence_file_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("phhs-licenses-{}", std::process::id()));
        let with = dir.join("with");
        let without = dir.join("without");
        fs::create_dir_all(&with).unwrap();
        fs::create_dir_all(&without).unwrap();
        fs::write(with.join("LICENSE-MIT"), "MIT text").unwrap();
        fs::write(without.join("README.md"), "no licence").unwrap();
        let krate = |name: &str, dir: &Path| Crate {
            name: name.into(),
            version: "1.0.0".into(),
            license: "MIT".into(),
            dir: dir.to_path_buf(),
            license_file: None,
            source: None,
            dependencies: Vec::new(),
        };
        assert_eq!(
            license_files(&krate("with", &with)).unwrap(),
            [with.join("LICENSE-MIT")]
        );
        let err = match entries(&[krate("with", &with), krate("bare", &without)]) {
            Err(err) => err,
            Ok(_) => panic!("a crate without licence text must be refused"),
        };
        assert!(err.contains("bare 1.0.0"), "{err}");
        assert!(!err.contains("with 1.0.0"), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_check_needs_a_text_and_an_index_line() {
        let crates = vec![
            ("sha2".to_string(), "0.10.9".to_string()),
            ("digest".to_string(), "0.10.7".to_string()),
            ("cfg-if".to_string(), "1.0.5".to_string()),
        ];
        let entries = vec![
            format!("{LICENSES_DIR}/sha2-0.10.9/LICENSE-MIT"),
            format!("{LICENSES_DIR}/digest-0.10.7/LICENSE-MIT"),
        ];
        let index = "crate  version  license\nsha2  0.10.9  MIT OR Apache-2.0  LICENSE-MIT\ncfg-if  1.0.5  MIT\n";
        assert_eq!(
            crates_without_license(&crates, &entries, index),
            ["digest 0.10.7", "cfg-if 1.0.5"]
        );
    }

    #[test]
    fn the_index_lines_up_its_columns() {
        let rows = [
            IndexRow {
                name: "sha2".into(),
                version: "0.10.9".into(),
                license: "MIT OR Apache-2.0".into(),
                files: "LICENSE-MIT".into(),
            },
            IndexRow {
                name: "generic-array".into(),
                version: "0.14.7".into(),
                license: "MIT".into(),
                files: "LICENSE".into(),
            },
        ];
        let text = index_text(&rows);
        let table: Vec<&str> = text
            .lines()
            .skip_while(|l| !l.starts_with("crate"))
            .collect();
        assert_eq!(table.len(), 3);
        let column = table[0].find("version").unwrap();
        assert_eq!(table[1].find("0.10.9"), Some(column));
        assert_eq!(table[2].find("0.14.7"), Some(column));
    }
}
