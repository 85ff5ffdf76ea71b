//! Universal ("fat") Mach-O files: the `darwin64` library holds an x86_64
//! and an arm64 slice, so that FMI 2.0 importers on Intel Macs and on Apple
//! silicon, which both look in `binaries/darwin64`, find their code. Made
//! here rather than with `lipo` so that the merge runs on any host.
//!
//! Layout (all fields big-endian): `fat_header { magic 0xcafebabe, count }`,
//! then one `fat_arch { cputype, cpusubtype, offset, size, align }` per
//! slice, then the slices, each at a multiple of `2^align` (16 KiB, the page
//! size of arm64 macOS, for both, as lipo does for arm64).

const FAT_MAGIC: u32 = 0xcafe_babe;
const MH_MAGIC_64: u32 = 0xfeed_facf;
pub const CPU_TYPE_X86_64: u32 = 0x0100_0007;
pub const CPU_TYPE_ARM64: u32 = 0x0100_000c;
const SLICE_ALIGN_LOG2: u32 = 14;

/// The 32-bit word at `at`, in either byte order; `missing` names what is
/// truncated.
fn word(bytes: &[u8], at: usize, big_endian: bool, missing: &str) -> Result<u32, String> {
    let raw: [u8; 4] = bytes
        .get(at..at + 4)
        .and_then(|b| b.try_into().ok())
        .ok_or_else(|| format!("{missing} is truncated"))?;
    Ok(if big_endian {
        u32::from_be_bytes(raw)
    } else {
        u32::from_le_bytes(raw)
    })
}

/// The CPU type and subtype of a thin 64-bit little-endian Mach-O file.
pub fn thin_cpu(bytes: &[u8]) -> Result<(u32, u32), String> {
    let word = |at: usize| word(bytes, at, false, "the Mach-O header");
    if word(0)? != MH_MAGIC_64 {
        return Err("not a thin 64-bit Mach-O file".into());
    }
    Ok((word(4)?, word(8)?))
}

/// A universal file of `slices` (thin Mach-O files of distinct CPU types),
/// in the given order.
pub fn universal(slices: &[&[u8]]) -> Result<Vec<u8>, String> {
    let mut cpus = Vec::new();
    for slice in slices {
        let cpu = thin_cpu(slice)?;
        if cpus.iter().any(|&(t, _)| t == cpu.0) {
            return Err(format!("two slices for CPU type {:#x}", cpu.0));
        }
        cpus.push(cpu);
    }
    let align = 1usize << SLICE_ALIGN_LOG2;
    let header_len = 8 + 20 * slices.len();
    let mut out = Vec::new();
    out.extend_from_slice(&FAT_MAGIC.to_be_bytes());
    out.extend_from_slice(&(slices.len() as u32).to_be_bytes());
    let mut offset = header_len.next_multiple_of(align);
    let mut offsets = Vec::new();
    for (slice, (cputype, cpusubtype)) in slices.iter().zip(&cpus) {
        let field =
            |v: usize| u32::try_from(v).map_err(|_| "a slice lies beyond 4 GiB".to_string());
        out.extend_from_slice(&cputype.to_be_bytes());
        out.extend_from_slice(&cpusubtype.to_be_bytes());
        out.extend_from_slice(&field(offset)?.to_be_bytes());
        out.extend_from_slice(&field(slice.len())?.to_be_bytes());
        out.extend_from_slice(&SLICE_ALIGN_LOG2.to_be_bytes());
        offsets.push(offset);
        offset = (offset + slice.len()).next_multiple_of(align);
    }
    for (slice, at) in slices.iter().zip(offsets) {
        out.resize(at, 0);
        out.extend_from_slice(slice);
    }
    Ok(out)
}

/// The slices of a universal file: (cputype, bytes).
pub fn slices(bytes: &[u8]) -> Result<Vec<(u32, &[u8])>, String> {
    let word = |at: usize| word(bytes, at, true, "the universal header");
    if word(0)? != FAT_MAGIC {
        return Err("not a universal Mach-O file".into());
    }
    (0..word(4)? as usize)
        .map(|i| {
            let at = 8 + 20 * i;
            let (cputype, offset, size) =
                (word(at)?, word(at + 8)? as usize, word(at + 12)? as usize);
            let slice = bytes
                .get(offset..offset + size)
                .ok_or_else(|| format!("slice {i} lies outside the file"))?;
            Ok((cputype, slice))
        })
        .collect()
}

#[cfg(test)]
pub mod testing {
    /// A thin Mach-O header of `cputype` followed by `body`.
    pub fn thin(cputype: u32, body: &[u8]) -> Vec<u8> {
        let mut bytes = Vec::new();
        bytes.extend_from_slice(&super::MH_MAGIC_64.to_le_bytes());
        bytes.extend_from_slice(&cputype.to_le_bytes());
        bytes.extend_from_slice(&3u32.to_le_bytes());
        bytes.extend_from_slice(&6u32.to_le_bytes()); // MH_DYLIB
        bytes.extend_from_slice(body);
        bytes
    }
}

#[cfg(test)]
mod tests {
    use super::testing::thin;
    use super::*;

    #[test]
    fn both_slices_come_back_aligned_and_intact() {
        let intel = thin(CPU_TYPE_X86_64, &[1; 5000]);
        let arm = thin(CPU_TYPE_ARM64, &[2; 20000]);
        let fat = universal(&[&intel, &arm]).unwrap();
        assert_eq!(&fat[..4], &[0xca, 0xfe, 0xba, 0xbe]);
        let parts = slices(&fat).unwrap();
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0], (CPU_TYPE_X86_64, intel.as_slice()));
        assert_eq!(parts[1], (CPU_TYPE_ARM64, arm.as_slice()));
        for (_, slice) in parts {
            let offset = slice.as_ptr() as usize - fat.as_ptr() as usize;
            assert_eq!(offset % (1 << SLICE_ALIGN_LOG2), 0);
        }
        assert_eq!(thin_cpu(&arm).unwrap(), (CPU_TYPE_ARM64, 3));
    }

    #[test]
    fn foreign_files_and_twin_slices_are_refused() {
        let intel = thin(CPU_TYPE_X86_64, &[0; 10]);
        assert!(universal(&[&intel, &intel]).is_err());
        assert!(universal(&[b"\x7fELF\x02\x01\x01\0".as_slice()]).is_err());
        assert!(slices(&intel).is_err());
        assert!(thin_cpu(b"\xcf\xfa").is_err());
    }
}
