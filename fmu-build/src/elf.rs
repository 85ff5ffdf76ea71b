//! A small ELF64 little-endian reader for the checks the linux libraries must
//! pass: what they need from the system (`DT_NEEDED` and the symbol versions
//! of `.gnu.version_r`), their build id, their GNU debuglink and whether they
//! still carry debug sections.

const SHT_DYNAMIC: u32 = 6;
const SHT_NOTE: u32 = 7;
const SHT_NOBITS: u32 = 8;
const SHT_GNU_VERNEED: u32 = 0x6fff_fffe;
const DT_NULL: u64 = 0;
const DT_NEEDED: u64 = 1;
const NT_GNU_BUILD_ID: u32 = 3;

/// What the checks read from one ELF file.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct ElfInfo {
    /// `DT_NEEDED` entries, in file order.
    pub needed: Vec<String>,
    /// Symbol versions needed, as (library, version), e.g. ("libc.so.6", "GLIBC_2.14").
    pub version_needs: Vec<(String, String)>,
    /// The `NT_GNU_BUILD_ID` note, in hexadecimal.
    pub build_id: Option<String>,
    /// The file named by `.gnu_debuglink` and its CRC-32.
    pub debuglink: Option<(String, u32)>,
    /// Sections named `.debug_*` or `.zdebug_*` with contents.
    pub debug_sections: Vec<String>,
}

struct Section {
    name: u32,
    kind: u32,
    offset: usize,
    size: usize,
    link: u32,
    info: u32,
}

/// Reads `bytes` as an ELF64 little-endian file.
pub fn read(bytes: &[u8]) -> Result<ElfInfo, String> {
    if bytes.get(..4) != Some(b"\x7fELF".as_slice()) {
        return Err("not an ELF file".into());
    }
    if bytes.get(4) != Some(&2) || bytes.get(5) != Some(&1) {
        return Err("not a 64-bit little-endian ELF file".into());
    }
    let reader = Reader(bytes);
    let sections = reader.sections()?;
    let shstrndx = reader.u16(0x3e)? as usize;
    let names = sections
        .get(shstrndx)
        .ok_or("the section name table index is out of range")?;
    let mut info = ElfInfo::default();
    for section in &sections {
        let name = reader.string(names.offset, section.name as usize)?;
        let contents = || reader.slice(section.offset, section.size);
        let strings = || {
            sections
                .get(section.link as usize)
                .map(|s| s.offset)
                .ok_or_else(|| format!("{name}: its string table index is out of range"))
        };
        match section.kind {
            SHT_DYNAMIC => info.needed = reader.needed(section, strings()?)?,
            SHT_GNU_VERNEED => info.version_needs = reader.version_needs(section, strings()?)?,
            SHT_NOTE if name == ".note.gnu.build-id" => info.build_id = build_id(contents()?)?,
            _ => {}
        }
        if name == ".gnu_debuglink" {
            info.debuglink = Some(debuglink(contents()?)?);
        }
        let is_debug = name.starts_with(".debug_") || name.starts_with(".zdebug_");
        if is_debug && section.kind != SHT_NOBITS && section.size > 0 {
            info.debug_sections.push(name);
        }
    }
    Ok(info)
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn slice(&self, offset: usize, len: usize) -> Result<&[u8], String> {
        offset
            .checked_add(len)
            .and_then(|end| self.0.get(offset..end))
            .ok_or_else(|| format!("{len} bytes at offset {offset:#x} lie outside the file"))
    }

    fn u16(&self, offset: usize) -> Result<u16, String> {
        let b = self.slice(offset, 2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    fn u32(&self, offset: usize) -> Result<u32, String> {
        let b = self.slice(offset, 4)?;
        Ok(u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }

    fn u64(&self, offset: usize) -> Result<u64, String> {
        let b = self.slice(offset, 8)?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }

    fn usize(&self, offset: usize) -> Result<usize, String> {
        usize::try_from(self.u64(offset)?).map_err(|_| "an offset does not fit in memory".into())
    }

    /// The NUL-terminated string at `table + index`.
    fn string(&self, table: usize, index: usize) -> Result<String, String> {
        let start = table.checked_add(index).ok_or("string offset overflows")?;
        let rest = self
            .0
            .get(start..)
            .ok_or("a string lies outside the file")?;
        let end = rest
            .iter()
            .position(|&b| b == 0)
            .ok_or("a string is not terminated")?;
        Ok(String::from_utf8_lossy(&rest[..end]).into_owned())
    }

    fn sections(&self) -> Result<Vec<Section>, String> {
        let offset = self.usize(0x28)?;
        let entry_size = self.u16(0x3a)? as usize;
        let count = self.u16(0x3c)? as usize;
        if count > 0 && entry_size < 64 {
            return Err(format!("section header entries of {entry_size} bytes"));
        }
        (0..count)
            .map(|i| {
                let at = offset + i * entry_size;
                Ok(Section {
                    name: self.u32(at)?,
                    kind: self.u32(at + 4)?,
                    offset: self.usize(at + 24)?,
                    size: self.usize(at + 32)?,
                    link: self.u32(at + 40)?,
                    info: self.u32(at + 44)?,
                })
            })
            .collect()
    }

    fn needed(&self, dynamic: &Section, strings: usize) -> Result<Vec<String>, String> {
        let mut needed = Vec::new();
        for at in (dynamic.offset..dynamic.offset + dynamic.size).step_by(16) {
            match self.u64(at)? {
                DT_NULL => break,
                DT_NEEDED => needed.push(self.string(strings, self.usize(at + 8)?)?),
                _ => {}
            }
        }
        Ok(needed)
    }

    /// The `Elf64_Verneed` chain with its `Elf64_Vernaux` entries.
    fn version_needs(
        &self,
        verneed: &Section,
        strings: usize,
    ) -> Result<Vec<(String, String)>, String> {
        let mut needs = Vec::new();
        let mut at = verneed.offset;
        for _ in 0..verneed.info {
            let aux_count = self.u16(at + 2)?;
            let file = self.string(strings, self.u32(at + 4)? as usize)?;
            let mut aux = at + self.u32(at + 8)? as usize;
            for _ in 0..aux_count {
                let version = self.string(strings, self.u32(aux + 8)? as usize)?;
                needs.push((file.clone(), version));
                aux += self.u32(aux + 12)? as usize;
            }
            let next = self.u32(at + 12)? as usize;
            if next == 0 {
                break;
            }
            at += next;
        }
        Ok(needs)
    }
}

fn build_id(note: &[u8]) -> Result<Option<String>, String> {
    let reader = Reader(note);
    let name_size = reader.u32(0)? as usize;
    let desc_size = reader.u32(4)? as usize;
    if reader.u32(8)? != NT_GNU_BUILD_ID {
        return Ok(None);
    }
    let desc = reader.slice(12 + name_size.div_ceil(4) * 4, desc_size)?;
    Ok(Some(desc.iter().map(|b| format!("{b:02x}")).collect()))
}

fn debuglink(section: &[u8]) -> Result<(String, u32), String> {
    let reader = Reader(section);
    let name = reader.string(0, 0)?;
    let crc_at = (name.len() + 1).div_ceil(4) * 4;
    Ok((name, reader.u32(crc_at)?))
}

/// The libraries a linux64/aarch64-linux FMU library may need: the C
/// library family, present on every glibc system.
pub const ALLOWED_NEEDED: &[&str] = &[
    "libc.so.6",
    "libm.so.6",
    "libpthread.so.0",
    "libdl.so.2",
    "ld-linux-x86-64.so.2",
    "ld-linux-aarch64.so.1",
];

/// The oldest glibc the library must load on (manylinux2014, RHEL/CentOS 7).
pub const GLIBC_BASELINE: (u32, u32) = (2, 17);

/// The highest `GLIBC_x.y` version in `needs`.
pub fn highest_glibc(needs: &[(String, String)]) -> Option<(u32, u32)> {
    needs
        .iter()
        .filter_map(|(_, version)| glibc_version(version))
        .max()
}

fn glibc_version(version: &str) -> Option<(u32, u32)> {
    let number = version.strip_prefix("GLIBC_")?;
    let mut parts = number.split('.');
    let major = parts.next()?.parse().ok()?;
    let minor = parts.next().map_or(Some(0), |m| m.parse().ok())?;
    Some((major, minor))
}

/// Everything that keeps `info` from loading on a glibc 2.17 system with
/// nothing but the C library: each problem in one line.
pub fn baseline_problems(info: &ElfInfo) -> Vec<String> {
    let mut problems = Vec::new();
    for library in &info.needed {
        if !ALLOWED_NEEDED.contains(&library.as_str()) {
            problems.push(format!(
                "needs {library}, which is not part of the C library (allowed: {})",
                ALLOWED_NEEDED.join(", ")
            ));
        }
    }
    for (library, version) in &info.version_needs {
        match glibc_version(version) {
            Some(v) if v > GLIBC_BASELINE => problems.push(format!(
                "needs {version} from {library}, above the GLIBC_{}.{} baseline",
                GLIBC_BASELINE.0, GLIBC_BASELINE.1
            )),
            Some(_) => {}
            None if version.starts_with("GLIBC_") => problems.push(format!(
                "needs {version} from {library}, a private glibc interface"
            )),
            None => {}
        }
    }
    problems
}

/// The debuglink's CRC: the CRC-32 (IEEE, reflected) of the debug file.
pub fn gnu_debuglink_crc(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &byte in bytes {
        crc ^= u32::from(byte);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xedb8_8320 & mask);
        }
    }
    !crc
}

/// Builds small ELF files for tests: named sections with given contents.
#[cfg(test)]
pub mod testing {
    pub struct Builder {
        sections: Vec<(String, u32, Vec<u8>, u32, u32)>,
    }

    impl Builder {
        pub fn new() -> Self {
            Builder {
                sections: Vec::new(),
            }
        }

        /// Adds a section; `link` is the index of another section (the null
        /// section is 0, the first added section 1).
        pub fn section(
            mut self,
            name: &str,
            kind: u32,
            data: Vec<u8>,
            link: u32,
            info: u32,
        ) -> Self {
            self.sections
                .push((name.to_string(), kind, data, link, info));
            self
        }

        pub fn build(self) -> Vec<u8> {
            let mut names = vec![0u8];
            let mut name_offsets = Vec::new();
            for (name, ..) in &self.sections {
                name_offsets.push(names.len() as u32);
                names.extend_from_slice(name.as_bytes());
                names.push(0);
            }
            let shstrtab_name = names.len() as u32;
            names.extend_from_slice(b".shstrtab\0");
            let mut out = vec![0u8; 64];
            out[..4].copy_from_slice(b"\x7fELF");
            out[4] = 2;
            out[5] = 1;
            let mut headers = vec![[0u8; 64]];
            let mut push =
                |out: &mut Vec<u8>, name: u32, kind: u32, data: &[u8], link: u32, info: u32| {
                    let offset = out.len() as u64;
                    out.extend_from_slice(data);
                    let mut h = [0u8; 64];
                    h[0..4].copy_from_slice(&name.to_le_bytes());
                    h[4..8].copy_from_slice(&kind.to_le_bytes());
                    h[24..32].copy_from_slice(&offset.to_le_bytes());
                    h[32..40].copy_from_slice(&(data.len() as u64).to_le_bytes());
                    h[40..44].copy_from_slice(&link.to_le_bytes());
                    h[44..48].copy_from_slice(&info.to_le_bytes());
                    headers.push(h);
                };
            for ((_, kind, data, link, info), name) in self.sections.iter().zip(&name_offsets) {
                push(&mut out, *name, *kind, data, *link, *info);
            }
            push(&mut out, shstrtab_name, 3, &names, 0, 0);
            while !out.len().is_multiple_of(8) {
                out.push(0);
            }
            let shoff = out.len() as u64;
            for h in &headers {
                out.extend_from_slice(h);
            }
            out[0x28..0x30].copy_from_slice(&shoff.to_le_bytes());
            out[0x3a..0x3c].copy_from_slice(&64u16.to_le_bytes());
            out[0x3c..0x3e].copy_from_slice(&(headers.len() as u16).to_le_bytes());
            out[0x3e..0x40].copy_from_slice(&((headers.len() - 1) as u16).to_le_bytes());
            out
        }
    }

    /// A string table of `strings`, with the offset of each.
    pub fn string_table(strings: &[&str]) -> (Vec<u8>, Vec<u32>) {
        let mut table = vec![0u8];
        let mut offsets = Vec::new();
        for s in strings {
            offsets.push(table.len() as u32);
            table.extend_from_slice(s.as_bytes());
            table.push(0);
        }
        (table, offsets)
    }
}

#[cfg(test)]
mod tests {
    use super::testing::{string_table, Builder};
    use super::*;

    /// A library needing `needed`, with one verneed entry per library of
    /// `versions`.
    fn library(needed: &[&str], versions: &[(&str, &[&str])]) -> Vec<u8> {
        let mut all: Vec<&str> = needed.to_vec();
        for (file, names) in versions {
            all.push(file);
            all.extend_from_slice(names);
        }
        let (strtab, offsets) = string_table(&all);
        let offset_of = |s: &str| offsets[all.iter().position(|x| *x == s).unwrap()];
        let mut dynamic = Vec::new();
        for name in needed {
            dynamic.extend_from_slice(&DT_NEEDED.to_le_bytes());
            dynamic.extend_from_slice(&u64::from(offset_of(name)).to_le_bytes());
        }
        dynamic.extend_from_slice(&[0u8; 16]);
        let mut verneed = Vec::new();
        for (index, (file, names)) in versions.iter().enumerate() {
            let last = index + 1 == versions.len();
            let size = 16 + 16 * names.len() as u32;
            verneed.extend_from_slice(&1u16.to_le_bytes());
            verneed.extend_from_slice(&(names.len() as u16).to_le_bytes());
            verneed.extend_from_slice(&offset_of(file).to_le_bytes());
            verneed.extend_from_slice(&16u32.to_le_bytes());
            verneed.extend_from_slice(&(if last { 0 } else { size }).to_le_bytes());
            for (i, name) in names.iter().enumerate() {
                verneed.extend_from_slice(&[0u8; 8]);
                verneed.extend_from_slice(&offset_of(name).to_le_bytes());
                let next: u32 = if i + 1 == names.len() { 0 } else { 16 };
                verneed.extend_from_slice(&next.to_le_bytes());
            }
        }
        let mut note = Vec::new();
        note.extend_from_slice(&4u32.to_le_bytes());
        note.extend_from_slice(&4u32.to_le_bytes());
        note.extend_from_slice(&NT_GNU_BUILD_ID.to_le_bytes());
        note.extend_from_slice(b"GNU\0\xde\xad\xbe\xef");
        let mut link = b"phhs.so.debug\0\0\0".to_vec();
        link.extend_from_slice(&0x1234_5678u32.to_le_bytes());
        Builder::new()
            .section(".dynstr", 3, strtab, 0, 0)
            .section(".dynamic", SHT_DYNAMIC, dynamic, 1, 0)
            .section(
                ".gnu.version_r",
                SHT_GNU_VERNEED,
                verneed,
                1,
                versions.len() as u32,
            )
            .section(".note.gnu.build-id", SHT_NOTE, note, 0, 0)
            .section(".gnu_debuglink", 1, link, 0, 0)
            .build()
    }

    #[test]
    fn needs_versions_build_id_and_debuglink_are_read() {
        let bytes = library(
            &["libc.so.6", "libm.so.6"],
            &[
                ("libc.so.6", &["GLIBC_2.2.5", "GLIBC_2.14"]),
                ("libm.so.6", &["GLIBC_2.2.5"]),
            ],
        );
        let info = read(&bytes).unwrap();
        assert_eq!(info.needed, ["libc.so.6", "libm.so.6"]);
        assert_eq!(
            info.version_needs,
            [
                ("libc.so.6".to_string(), "GLIBC_2.2.5".to_string()),
                ("libc.so.6".to_string(), "GLIBC_2.14".to_string()),
                ("libm.so.6".to_string(), "GLIBC_2.2.5".to_string()),
            ]
        );
        assert_eq!(info.build_id.as_deref(), Some("deadbeef"));
        assert_eq!(
            info.debuglink,
            Some(("phhs.so.debug".to_string(), 0x1234_5678))
        );
        assert!(info.debug_sections.is_empty());
        assert_eq!(highest_glibc(&info.version_needs), Some((2, 14)));
        assert!(baseline_problems(&info).is_empty());
    }

    #[test]
    fn a_newer_glibc_or_another_library_breaks_the_baseline() {
        let bytes = library(
            &["libc.so.6", "libgcc_s.so.1"],
            &[
                ("libc.so.6", &["GLIBC_2.17", "GLIBC_2.34", "GLIBC_PRIVATE"]),
                ("libgcc_s.so.1", &["GCC_3.0"]),
            ],
        );
        let problems = baseline_problems(&read(&bytes).unwrap());
        assert_eq!(problems.len(), 3, "{problems:#?}");
        assert!(problems[0].contains("libgcc_s.so.1"));
        assert!(problems[1].contains("GLIBC_2.34"));
        assert!(problems[2].contains("GLIBC_PRIVATE"));
    }

    #[test]
    fn versions_compare_numerically() {
        assert_eq!(glibc_version("GLIBC_2.9"), Some((2, 9)));
        assert_eq!(glibc_version("GLIBC_2.2.5"), Some((2, 2)));
        assert!(glibc_version("GLIBC_2.9") < glibc_version("GLIBC_2.17"));
        assert_eq!(glibc_version("GCC_3.0"), None);
    }

    #[test]
    fn debug_sections_with_contents_are_found() {
        let bytes = Builder::new()
            .section(".debug_info", 1, vec![1, 2, 3], 0, 0)
            .section(".debug_line", SHT_NOBITS, Vec::new(), 0, 0)
            .section(".text", 1, vec![0x90], 0, 0)
            .build();
        assert_eq!(read(&bytes).unwrap().debug_sections, [".debug_info"]);
    }

    #[test]
    fn truncated_and_foreign_files_are_errors() {
        assert!(read(b"MZ\x90\0").is_err());
        let mut bytes = library(&["libc.so.6"], &[]);
        bytes.truncate(80);
        assert!(read(&bytes).is_err());
    }

    #[test]
    fn the_debuglink_crc_is_the_ieee_crc32() {
        assert_eq!(gnu_debuglink_crc(b"123456789"), 0xcbf4_3926);
    }
}
