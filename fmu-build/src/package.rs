//! Builds the library of this platform and packs `target/fmu/phhs.fmu`
//! (`cargo xtask fmu`), or stops at the library ([`build_binary`], one CI
//! job per platform); the primitives to pack and read FMU archives.
//!
//! The FMU holds the stripped library (its debug info stays in
//! `target/fmu/`, [`crate::library`]), the description, the documentation
//! page and the licence texts of everything compiled into the library
//! ([`crate::licenses`]). The archive is reproducible: the library is built
//! with the build paths remapped, and the zip has a fixed entry order,
//! timestamp, permissions and compression level, so two builds of one
//! commit are byte-identical, also from clones in different directories.

use std::fs;
use std::io::{Cursor, Read, Write};
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

use crate::digest::sha256_hex;
use crate::docs;
use crate::elf;
use crate::library;
use crate::licenses;
use crate::platform::{Format, Platform};
use crate::workspace::{self, display};

/// Where the committed description lives, relative to the workspace root.
pub const DESCRIPTION_PATH: &str = "modelDescription/modelDescription.xml";
/// Path of the linux64 library inside the FMU (what the demo loads).
pub const BINARY_ENTRY: &str = "binaries/linux64/phhs.so";
pub const DESCRIPTION_ENTRY: &str = "modelDescription.xml";
pub const DOCUMENTATION_ENTRY: &str = "documentation/index.html";

/// Deflate level of every entry (flate2's best; levels above 9 switch to
/// zopfli, which is far slower for no benefit here).
const DEFLATE_LEVEL: i64 = 9;
const FILE_MODE: u32 = 0o644;
const LIBRARY_MODE: u32 = 0o755;

/// A packed FMU and its fingerprint.
pub struct BuiltFmu {
    pub path: PathBuf,
    pub size_bytes: u64,
    pub sha256_hex: String,
}

impl BuiltFmu {
    pub fn print(&self) {
        println!("FMU:    {}", self.path.display());
        println!("size:   {} bytes", self.size_bytes);
        println!("sha256: {}", self.sha256_hex);
    }
}

/// `target/fmu/binary/<folder>/`, where `--binary-only` writes.
pub fn binary_dir(platform: &Platform) -> PathBuf {
    workspace::fmu_dir().join("binary").join(platform.folder)
}

/// One platform's build: the description it was built with, the stripped
/// library under `binaries/<folder>/` and the debug info under `debug/`.
pub struct Artefact {
    pub dir: PathBuf,
    pub library: library::Library,
}

/// Builds this platform's library into the artefact folder `out`.
pub fn build_binary(
    platform: &Platform,
    out: &Path,
    write_description: bool,
) -> Result<Artefact, String> {
    let description = phhs::description::model_description_xml();
    // Checked before the long build, so drift is reported at once.
    sync_description(&workspace::root(), &description, write_description)?;
    if out.exists() {
        fs::remove_dir_all(out).map_err(|err| format!("cannot clear {}: {err}", display(out)))?;
    }
    fs::create_dir_all(out).map_err(|err| format!("cannot create {}: {err}", display(out)))?;
    fs::write(out.join(DESCRIPTION_ENTRY), &description)
        .map_err(|err| format!("cannot write the description into {}: {err}", display(out)))?;
    let library = library::build(platform, out)?;
    Ok(Artefact {
        dir: out.to_path_buf(),
        library,
    })
}

/// Builds this platform's library, checks (or rewrites) the committed
/// description and packs `target/fmu/phhs.fmu`, with the library in the
/// folder FMI 2.0 importers on this platform look in; the debug info is
/// copied beside it (`target/fmu/phhs.so.debug` on Linux).
pub fn build(write_description: bool) -> Result<BuiltFmu, String> {
    let platform = Platform::host()?;
    let artefact = build_binary(&platform, &binary_dir(&platform), write_description)?;
    let library = &artefact.library;
    let debug_copy = workspace::fmu_dir().join(platform.debug_name());
    copy_path(&library.debug, &debug_copy)?;
    let description = read_description(&artefact.dir)?;
    let binary = fs::read(&library.stripped)
        .map_err(|err| format!("cannot read {}: {err}", display(&library.stripped)))?;
    let entry = format!(
        "binaries/{}/{}",
        fmi2_folder(&platform),
        platform.fmu_library_name()
    );
    let crates = licenses::library_crates(&[platform.rust_target])?;
    let license_files = licenses::entries(&crates)?;
    let archive = pack_fmu(&description, &[(entry, binary.clone())], &license_files)?;
    let path = workspace::fmu_dir().join("phhs.fmu");
    write_atomically(&path, &archive)?;
    println!(
        "library: {} bytes (stripped), {}",
        binary.len(),
        display(&library.stripped)
    );
    println!(
        "debug:   {} bytes, {}",
        path_size(&debug_copy),
        display(&debug_copy)
    );
    if platform.format == Format::Elf {
        print_elf_needs(&binary)?;
    }
    println!("licences: {}", licenses::describe(&crates));
    Ok(BuiltFmu {
        path,
        size_bytes: archive.len() as u64,
        sha256_hex: sha256_hex(&archive),
    })
}

/// The FMI 2.0 folder of a one-platform FMU: where FMI 2.0 importers on
/// that platform look (fmpy's `fmpy.platform`: linux64 and darwin64 on ARM
/// hosts too).
pub fn fmi2_folder(platform: &Platform) -> &'static str {
    match platform.format {
        Format::Elf => "linux64",
        Format::MachO => crate::platform::DARWIN64,
        Format::Pe => "win64",
    }
}

fn print_elf_needs(library: &[u8]) -> Result<(), String> {
    let info = elf::read(library)?;
    let glibc = elf::highest_glibc(&info.version_needs)
        .map_or("none".to_string(), |(major, minor)| {
            format!("GLIBC_{major}.{minor}")
        });
    println!("needs:   {} (highest {glibc})", info.needed.join(", "));
    Ok(())
}

pub fn read_description(dir: &Path) -> Result<String, String> {
    let path = dir.join(DESCRIPTION_ENTRY);
    fs::read_to_string(&path).map_err(|err| format!("cannot read {}: {err}", display(&path)))
}

/// Packs an FMU: the description, the libraries (sorted by entry name), the
/// documentation page and the licence files, in that order.
pub fn pack_fmu(
    description: &str,
    libraries: &[(String, Vec<u8>)],
    license_files: &[licenses::LicenseEntry],
) -> Result<Vec<u8>, String> {
    let documentation = docs::index_html();
    let mut libraries: Vec<&(String, Vec<u8>)> = libraries.iter().collect();
    libraries.sort_by(|a, b| a.0.cmp(&b.0));
    let mut entries = vec![Entry::file(DESCRIPTION_ENTRY, description.as_bytes())];
    entries.extend(
        libraries
            .iter()
            .map(|(name, bytes)| Entry::library(name, bytes)),
    );
    entries.push(Entry::file(DOCUMENTATION_ENTRY, documentation.as_bytes()));
    entries.extend(
        license_files
            .iter()
            .map(|file| Entry::file(&file.name, &file.contents)),
    );
    pack(&entries)
}

fn path_size(path: &Path) -> u64 {
    if path.is_dir() {
        fs::read_dir(path)
            .map(|entries| entries.flatten().map(|e| path_size(&e.path())).sum())
            .unwrap_or(0)
    } else {
        fs::metadata(path).map(|m| m.len()).unwrap_or(0)
    }
}

/// Copies a file or a folder (a `.dSYM` bundle) to `to`, replacing it.
fn copy_path(from: &Path, to: &Path) -> Result<(), String> {
    if from.is_dir() {
        let _ = fs::remove_dir_all(to);
        fs::create_dir_all(to).map_err(|err| format!("cannot create {}: {err}", display(to)))?;
        let entries =
            fs::read_dir(from).map_err(|err| format!("cannot list {}: {err}", display(from)))?;
        for entry in entries.flatten() {
            copy_path(&entry.path(), &to.join(entry.file_name()))?;
        }
        Ok(())
    } else {
        fs::copy(from, to)
            .map(|_| ())
            .map_err(|err| format!("cannot copy {} to {}: {err}", display(from), display(to)))
    }
}

/// Compares the committed description with the generated one, or rewrites it.
pub fn sync_description(root: &Path, generated: &str, write: bool) -> Result<(), String> {
    let path = root.join(DESCRIPTION_PATH);
    let committed = fs::read_to_string(&path).ok();
    if committed.as_deref() == Some(generated) {
        return Ok(());
    }
    if write {
        if let Some(dir) = path.parent() {
            fs::create_dir_all(dir)
                .map_err(|err| format!("cannot create {}: {err}", dir.display()))?;
        }
        fs::write(&path, generated)
            .map_err(|err| format!("cannot write {}: {err}", path.display()))?;
        println!("wrote {DESCRIPTION_PATH}");
        return Ok(());
    }
    let detail = match committed {
        None => "it does not exist".to_string(),
        Some(committed) => first_difference(&committed, generated),
    };
    Err(format!(
        "{DESCRIPTION_PATH} is out of date with src/variables.rs and src/description.rs: {detail}.\n\
         If the interface change is intended, run `cargo xtask fmu --write-description` and commit the file."
    ))
}

/// The first line where `committed` and `generated` differ, for the drift message.
fn first_difference(committed: &str, generated: &str) -> String {
    let mut committed_lines = committed.lines();
    let mut generated_lines = generated.lines();
    for number in 1.. {
        match (committed_lines.next(), generated_lines.next()) {
            (Some(c), Some(g)) if c == g => continue,
            (None, None) => break,
            (c, g) => {
                return format!(
                    "first difference at line {number}:\n  committed: {}\n  generated: {}",
                    c.unwrap_or("<end of file>").trim(),
                    g.unwrap_or("<end of file>").trim()
                )
            }
        }
    }
    "the files differ only in their line endings".to_string()
}

/// One file of the archive.
pub struct Entry<'a> {
    pub name: &'a str,
    pub contents: &'a [u8],
    pub mode: u32,
}

impl<'a> Entry<'a> {
    pub fn file(name: &'a str, contents: &'a [u8]) -> Self {
        Entry {
            name,
            contents,
            mode: FILE_MODE,
        }
    }

    pub fn library(name: &'a str, contents: &'a [u8]) -> Self {
        Entry {
            name,
            contents,
            mode: LIBRARY_MODE,
        }
    }
}

/// Zips `entries` in the given order with fixed metadata.
pub fn pack(entries: &[Entry]) -> Result<Vec<u8>, String> {
    let mut writer = ZipWriter::new(Cursor::new(Vec::new()));
    for entry in entries {
        let options = SimpleFileOptions::default()
            .compression_method(CompressionMethod::Deflated)
            .compression_level(Some(DEFLATE_LEVEL))
            // 1980-01-01 00:00, the zip epoch: no build time in the archive.
            .last_modified_time(DateTime::default())
            .unix_permissions(entry.mode);
        writer
            .start_file(entry.name, options)
            .and_then(|()| writer.write_all(entry.contents).map_err(Into::into))
            .map_err(|err| format!("cannot add {} to the FMU: {err}", entry.name))?;
    }
    let cursor = writer
        .finish()
        .map_err(|err| format!("cannot finish the FMU archive: {err}"))?;
    Ok(cursor.into_inner())
}

/// The files of the FMU archive `bytes`, in archive order: name -> contents.
pub fn archive_files(bytes: &[u8]) -> Result<Vec<(String, Vec<u8>)>, String> {
    let mut archive = zip::ZipArchive::new(Cursor::new(bytes))
        .map_err(|err| format!("not a zip archive: {err}"))?;
    (0..archive.len())
        .map(|i| {
            let mut file = archive
                .by_index(i)
                .map_err(|err| format!("entry {i}: {err}"))?;
            let mut contents = Vec::new();
            file.read_to_end(&mut contents)
                .map_err(|err| format!("cannot read {}: {err}", file.name()))?;
            Ok((file.name().to_string(), contents))
        })
        .collect()
}

pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let dir = path.parent().expect("the FMU path has a directory");
    fs::create_dir_all(dir).map_err(|err| format!("cannot create {}: {err}", dir.display()))?;
    let partial = path.with_extension("fmu.partial");
    fs::write(&partial, bytes)
        .map_err(|err| format!("cannot write {}: {err}", partial.display()))?;
    fs::rename(&partial, path)
        .map_err(|err| format!("cannot move the FMU to {}: {err}", display(path)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_entries<'a>(library: &'a [u8]) -> [Entry<'a>; 3] {
        [
            Entry::file(DESCRIPTION_ENTRY, b"<fmiModelDescription/>\n"),
            Entry::library(BINARY_ENTRY, library),
            Entry::file(DOCUMENTATION_ENTRY, b"<html></html>\n"),
        ]
    }

    #[test]
    fn packing_is_byte_reproducible() {
        let library: Vec<u8> = (0..50_000u32).map(|i| (i * 7 % 251) as u8).collect();
        let first = pack(&sample_entries(&library)).unwrap();
        let second = pack(&sample_entries(&library)).unwrap();
        assert_eq!(sha256_hex(&first), sha256_hex(&second));
        assert_eq!(first, second);
    }

    #[test]
    fn entries_keep_order_metadata_and_contents() {
        let library = vec![0x7f, b'E', b'L', b'F', 1, 2, 3];
        let bytes = pack(&sample_entries(&library)).unwrap();
        let mut archive = zip::ZipArchive::new(Cursor::new(bytes)).unwrap();
        let names: Vec<String> = archive.file_names().map(str::to_string).collect();
        assert_eq!(
            names,
            [DESCRIPTION_ENTRY, BINARY_ENTRY, DOCUMENTATION_ENTRY]
        );
        for (index, entry) in sample_entries(&library).iter().enumerate() {
            let mut file = archive.by_index(index).unwrap();
            assert_eq!(file.name(), entry.name);
            assert_eq!(file.compression(), CompressionMethod::Deflated);
            assert_eq!(file.last_modified(), Some(DateTime::default()));
            assert_eq!(file.unix_mode().map(|m| m & 0o777), Some(entry.mode));
            let mut contents = Vec::new();
            file.read_to_end(&mut contents).unwrap();
            assert_eq!(contents, entry.contents);
        }
    }

    #[test]
    fn the_archive_files_come_back_in_order() {
        let archive = pack(&[Entry::file("a.txt", b"A"), Entry::file("b/c.txt", b"C")]).unwrap();
        let files = archive_files(&archive).unwrap();
        assert_eq!(
            files,
            [
                ("a.txt".to_string(), b"A".to_vec()),
                ("b/c.txt".to_string(), b"C".to_vec())
            ]
        );
    }

    #[test]
    fn a_one_platform_fmu_uses_the_folder_fmi2_importers_look_in() {
        use crate::platform::{AARCH64_DARWIN, AARCH64_LINUX, LINUX64, WIN64, X86_64_DARWIN};
        assert_eq!(fmi2_folder(&LINUX64), "linux64");
        assert_eq!(fmi2_folder(&AARCH64_LINUX), "linux64");
        assert_eq!(fmi2_folder(&X86_64_DARWIN), "darwin64");
        assert_eq!(fmi2_folder(&AARCH64_DARWIN), "darwin64");
        assert_eq!(fmi2_folder(&WIN64), "win64");
    }

    #[test]
    fn drift_is_reported_with_the_line_and_the_fix() {
        let dir = std::env::temp_dir().join(format!("phhs-drift-{}", std::process::id()));
        fs::create_dir_all(dir.join("modelDescription")).unwrap();
        fs::write(dir.join(DESCRIPTION_PATH), "<a>\n<b/>\n</a>\n").unwrap();
        let err = sync_description(&dir, "<a>\n<c/>\n</a>\n", false).unwrap_err();
        assert!(err.contains("line 2"), "{err}");
        assert!(err.contains("<b/>") && err.contains("<c/>"), "{err}");
        assert!(err.contains("cargo xtask fmu --write-description"), "{err}");
        sync_description(&dir, "<a>\n<c/>\n</a>\n", true).unwrap();
        sync_description(&dir, "<a>\n<c/>\n</a>\n", false).unwrap();
        fs::remove_dir_all(&dir).unwrap();
    }
}
