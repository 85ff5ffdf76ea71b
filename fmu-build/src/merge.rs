//! `cargo xtask fmu --merge DIR...`: one FMU with the libraries that the
//! platform jobs built (`cargo xtask fmu --binary-only`, one folder each:
//! `modelDescription.xml` and `binaries/<platform>/`).
//!
//! Every artefact must have been built from this commit's interface: its
//! description must be byte-identical to the one this xtask generates, so
//! a library of another GUID is refused. The two macOS slices become one
//! universal `darwin64` library ([`crate::macho`]); `--rename FROM=TO`
//! places an artefact's library under another folder (the aarch64 Linux FMU
//! for importers that look only in `linux64`).

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use crate::digest::sha256_hex;
use crate::licenses;
use crate::macho;
use crate::package::{self, BuiltFmu};
use crate::platform::{self, Platform};
use crate::workspace::display;

/// `--rename FROM=TO`: the library of folder FROM goes to `binaries/TO/`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rename {
    pub from: String,
    pub to: String,
}

impl Rename {
    pub fn parse(text: &str) -> Result<Rename, String> {
        match text.split_once('=') {
            Some((from, to)) if !from.is_empty() && !to.is_empty() => Ok(Rename {
                from: from.to_string(),
                to: to.to_string(),
            }),
            _ => Err(format!("--rename takes FROM=TO, not `{text}`")),
        }
    }
}

/// One platform job's output, read from its folder.
pub struct Artefact {
    pub dir: PathBuf,
    pub platform: Platform,
    pub description: String,
    pub library: Vec<u8>,
}

/// Reads an artefact folder: its description and its one library.
pub fn read_artefact(dir: &Path) -> Result<Artefact, String> {
    let description = package::read_description(dir)?;
    let binaries = dir.join("binaries");
    let folders: Vec<String> = fs::read_dir(&binaries)
        .map_err(|err| format!("{} holds no binaries/ folder: {err}", display(dir)))?
        .flatten()
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    let [folder] = folders.as_slice() else {
        return Err(format!(
            "{} must hold the library of one platform, found binaries/{{{}}}",
            display(dir),
            folders.join(",")
        ));
    };
    let platform = Platform::by_folder(folder).ok_or_else(|| {
        format!(
            "{}: binaries/{folder} is not a platform this FMU is built for",
            display(dir)
        )
    })?;
    let path = binaries.join(folder).join(platform.fmu_library_name());
    let library =
        fs::read(&path).map_err(|err| format!("cannot read {}: {err}", display(&path)))?;
    Ok(Artefact {
        dir: dir.to_path_buf(),
        platform,
        description,
        library,
    })
}

/// The GUID attribute of a description, for messages.
fn guid(description: &str) -> &str {
    description
        .split_once("guid=\"")
        .and_then(|(_, rest)| rest.split_once('"'))
        .map_or("(none)", |(guid, _)| guid)
}

/// Refuses an artefact whose description is not `expected`.
pub fn check_descriptions(artefacts: &[Artefact], expected: &str) -> Result<(), String> {
    for artefact in artefacts {
        if artefact.description == expected {
            continue;
        }
        let (theirs, ours) = (guid(&artefact.description), guid(expected));
        let what = if theirs == ours {
            format!("the same GUID {ours} but another modelDescription.xml")
        } else {
            format!("GUID {theirs}, not {ours}")
        };
        return Err(format!(
            "{} ({}) was built from another interface: {what}; build every platform from the same commit",
            display(&artefact.dir),
            artefact.platform.folder
        ));
    }
    Ok(())
}

/// The FMU's libraries: entry name -> bytes, with the darwin slices joined
/// into `darwin64` and the renames applied.
pub fn library_entries(
    artefacts: &[Artefact],
    renames: &[Rename],
) -> Result<BTreeMap<String, Vec<u8>>, String> {
    let mut folders: BTreeMap<String, (Platform, Vec<u8>)> = BTreeMap::new();
    let mut darwin: Vec<&Artefact> = Vec::new();
    for artefact in artefacts {
        let folder = artefact.platform.folder;
        if artefacts
            .iter()
            .filter(|a| a.platform.folder == folder)
            .count()
            > 1
        {
            return Err(format!("two artefacts for {folder}"));
        }
        if artefact.platform.format == platform::Format::MachO {
            darwin.push(artefact);
        } else {
            folders.insert(
                folder.to_string(),
                (artefact.platform, artefact.library.clone()),
            );
        }
    }
    if !darwin.is_empty() {
        // Intel first, as lipo orders them.
        darwin.sort_by_key(|a| a.platform.rust_target != platform::X86_64_DARWIN.rust_target);
        let slices: Vec<&[u8]> = darwin.iter().map(|a| a.library.as_slice()).collect();
        let library = if slices.len() == 1 {
            slices[0].to_vec()
        } else {
            macho::universal(&slices)?
        };
        folders.insert(
            platform::DARWIN64.to_string(),
            (darwin[0].platform, library),
        );
    }
    for rename in renames {
        let entry = folders.remove(&rename.from).ok_or_else(|| {
            format!(
                "--rename {}={}: no artefact for {}",
                rename.from, rename.to, rename.from
            )
        })?;
        if folders.contains_key(&rename.to) {
            return Err(format!(
                "--rename {}={}: {} is taken",
                rename.from, rename.to, rename.to
            ));
        }
        folders.insert(rename.to.clone(), entry);
    }
    Ok(folders
        .into_iter()
        .map(|(folder, (platform, bytes))| {
            (
                format!("binaries/{folder}/{}", platform.fmu_library_name()),
                bytes,
            )
        })
        .collect())
}

/// Merges the artefact folders `dirs` into the FMU `out`.
pub fn run(dirs: &[PathBuf], renames: &[Rename], out: &Path) -> Result<BuiltFmu, String> {
    if dirs.is_empty() {
        return Err("fmu --merge needs the artefact folders to merge".into());
    }
    let artefacts = dirs
        .iter()
        .map(|dir| read_artefact(dir))
        .collect::<Result<Vec<_>, _>>()?;
    let description = phhs::description::model_description_xml();
    check_descriptions(&artefacts, &description)?;
    let libraries = library_entries(&artefacts, renames)?;
    let mut targets: Vec<&str> = artefacts.iter().map(|a| a.platform.rust_target).collect();
    targets.sort_unstable();
    let crates = licenses::library_crates(&targets)?;
    let license_files = licenses::entries(&crates)?;
    let libraries: Vec<(String, Vec<u8>)> = libraries.into_iter().collect();
    let archive = package::pack_fmu(&description, &libraries, &license_files)?;
    package::write_atomically(out, &archive)?;
    for (name, bytes) in &libraries {
        println!("merged:  {name} ({} bytes)", bytes.len());
    }
    println!("licences: {}", licenses::describe(&crates));
    Ok(BuiltFmu {
        path: out.to_path_buf(),
        size_bytes: archive.len() as u64,
        sha256_hex: sha256_hex(&archive),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::macho::testing::thin;

    fn artefact(platform: Platform, description: &str, library: Vec<u8>) -> Artefact {
        Artefact {
            dir: PathBuf::from(format!("dist/{}", platform.folder)),
            platform,
            description: description.to_string(),
            library,
        }
    }

    const DESCRIPTION: &str = "<fmiModelDescription guid=\"{1}\" version=\"1\"/>";

    #[test]
    fn every_platform_gets_its_folder_and_macos_one_universal_library() {
        let artefacts = [
            artefact(platform::LINUX64, DESCRIPTION, b"linux".to_vec()),
            artefact(platform::WIN64, DESCRIPTION, b"windows".to_vec()),
            artefact(
                platform::AARCH64_DARWIN,
                DESCRIPTION,
                thin(macho::CPU_TYPE_ARM64, b"arm"),
            ),
            artefact(
                platform::X86_64_DARWIN,
                DESCRIPTION,
                thin(macho::CPU_TYPE_X86_64, b"intel"),
            ),
            artefact(platform::AARCH64_LINUX, DESCRIPTION, b"arm linux".to_vec()),
        ];
        check_descriptions(&artefacts, DESCRIPTION).unwrap();
        let entries = library_entries(&artefacts, &[]).unwrap();
        let names: Vec<&str> = entries.keys().map(String::as_str).collect();
        assert_eq!(
            names,
            [
                "binaries/aarch64-linux/phhs.so",
                "binaries/darwin64/phhs.dylib",
                "binaries/linux64/phhs.so",
                "binaries/win64/phhs.dll"
            ]
        );
        let darwin = macho::slices(&entries["binaries/darwin64/phhs.dylib"]).unwrap();
        assert_eq!(
            darwin.iter().map(|(cpu, _)| *cpu).collect::<Vec<_>>(),
            [macho::CPU_TYPE_X86_64, macho::CPU_TYPE_ARM64]
        );
    }

    #[test]
    fn a_rename_moves_a_library_to_another_folder() {
        let artefacts = [artefact(
            platform::AARCH64_LINUX,
            DESCRIPTION,
            b"arm".to_vec(),
        )];
        let rename = Rename::parse("aarch64-linux=linux64").unwrap();
        let entries = library_entries(&artefacts, &[rename]).unwrap();
        assert_eq!(
            entries.keys().collect::<Vec<_>>(),
            ["binaries/linux64/phhs.so"]
        );
        let taken = [
            artefact(platform::AARCH64_LINUX, DESCRIPTION, b"arm".to_vec()),
            artefact(platform::LINUX64, DESCRIPTION, b"x86".to_vec()),
        ];
        let rename = Rename::parse("aarch64-linux=linux64").unwrap();
        assert!(library_entries(&taken, &[rename])
            .unwrap_err()
            .contains("taken"));
        assert!(Rename::parse("linux64").is_err());
        assert!(Rename::parse("=linux64").is_err());
    }

    #[test]
    fn another_interface_or_a_twin_platform_is_refused() {
        let other_guid = DESCRIPTION.replace("{1}", "{2}");
        let artefacts = [
            artefact(platform::LINUX64, DESCRIPTION, b"a".to_vec()),
            artefact(platform::WIN64, &other_guid, b"b".to_vec()),
        ];
        let err = check_descriptions(&artefacts, DESCRIPTION).unwrap_err();
        assert!(
            err.contains("GUID {2}, not {1}") && err.contains("win64"),
            "{err}"
        );
        let other_text = DESCRIPTION.replace("version=\"1\"", "version=\"2\"");
        let artefacts = [artefact(platform::LINUX64, &other_text, b"a".to_vec())];
        let err = check_descriptions(&artefacts, DESCRIPTION).unwrap_err();
        assert!(err.contains("same GUID {1} but another"), "{err}");
        let twins = [
            artefact(platform::LINUX64, DESCRIPTION, b"a".to_vec()),
            artefact(platform::LINUX64, DESCRIPTION, b"b".to_vec()),
        ];
        assert!(library_entries(&twins, &[])
            .unwrap_err()
            .contains("two artefacts"));
    }

    #[test]
    fn an_artefact_folder_holds_one_known_platform() {
        let dir = std::env::temp_dir().join(format!("phhs-artefact-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("binaries/linux64")).unwrap();
        fs::write(dir.join("modelDescription.xml"), DESCRIPTION).unwrap();
        fs::write(dir.join("binaries/linux64/phhs.so"), b"lib").unwrap();
        let read = read_artefact(&dir).unwrap();
        assert_eq!(read.platform, platform::LINUX64);
        assert_eq!(read.library, b"lib");
        fs::create_dir_all(dir.join("binaries/sparc64")).unwrap();
        assert!(read_artefact(&dir).err().unwrap().contains("one platform"));
        fs::remove_dir_all(dir.join("binaries/linux64")).unwrap();
        assert!(read_artefact(&dir).err().unwrap().contains("sparc64"));
        fs::remove_dir_all(&dir).unwrap();
    }
}
