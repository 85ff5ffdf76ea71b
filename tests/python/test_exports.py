"""The shared library exports exactly the FMI 2.0 common and Co-Simulation
functions: read from its ELF dynamic symbol table, cross-checked with
`nm -D --defined-only` and with ctypes."""

import ctypes
import re
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

ABI = Path(__file__).resolve().parents[1] / "robust" / "support" / "abi.rs"


def fmi2_function_names():
    """The FMI 2.0 Co-Simulation functions, from the one list of them the
    tests keep: the ``fmi2_functions!`` table of tests/robust/support/abi.rs
    (one line per function: field, symbol, type)."""
    text = ABI.read_text()
    table = text[text.index("\nfmi2_functions! {") :]
    table = table[: table.index("\n}")]
    return re.findall(r'"(fmi2\w+)"', table)


EXPECTED = set(fmi2_function_names())

SHT_DYNSYM = 11
SHN_UNDEF = 0
STB_GLOBAL, STB_WEAK = 1, 2
STT_FUNC = 2
STV_DEFAULT, STV_PROTECTED = 0, 3


def exported_symbols(path):
    """``{name: st_type}`` of the defined, visible global symbols in .dynsym
    (a minimal ELF64 little-endian reader)."""
    data = open(path, "rb").read()
    assert data[:4] == b"\x7fELF", "not an ELF file"
    assert data[4] == 2 and data[5] == 1, "expected ELF64 little-endian"
    (shoff,) = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    symbols = {}
    for _name, kind, _flags, _addr, offset, size, link, _info, _align, entsize in sections:
        if kind != SHT_DYNSYM:
            continue
        strtab_offset = sections[link][4]
        for pos in range(offset, offset + size, entsize):
            st_name, st_info, st_other, st_shndx = struct.unpack_from("<IBBH", data, pos)
            if st_shndx == SHN_UNDEF or st_name == 0:
                continue
            if st_info >> 4 not in (STB_GLOBAL, STB_WEAK) or st_other & 3 not in (STV_DEFAULT, STV_PROTECTED):
                continue
            end = data.index(b"\0", strtab_offset + st_name)
            symbols[data[strtab_offset + st_name : end].decode()] = st_info & 0xF
    return symbols


def test_there_are_34_fmi2_cs_functions():
    assert len(EXPECTED) == len(fmi2_function_names()) == 34


def test_dynamic_symbols_are_exactly_the_fmi2_cs_functions(library_path):
    symbols = exported_symbols(library_path)
    assert set(symbols) == EXPECTED, {
        "missing": sorted(EXPECTED - set(symbols)),
        "unexpected": sorted(set(symbols) - EXPECTED),
    }
    assert all(kind == STT_FUNC for kind in symbols.values())


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils nm is not installed")
def test_nm_agrees(library_path):
    listing = subprocess.run(
        ["nm", "-D", "--defined-only", library_path], check=True, capture_output=True, text=True
    ).stdout
    names = {line.split()[-1].split("@")[0] for line in listing.splitlines() if line.strip()}
    assert names == EXPECTED, {"unexpected": sorted(names - EXPECTED), "missing": sorted(EXPECTED - names)}


def test_ctypes_finds_every_function(library_path):
    library = ctypes.CDLL(library_path)
    for name in sorted(EXPECTED):
        assert getattr(library, name), name
    with pytest.raises(AttributeError):
        getattr(library, "fmi2CompletedIntegratorStep")  # Model Exchange only
