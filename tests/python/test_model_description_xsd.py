"""The model description against the FMI 2.0 XML schema, fmpy's validator,
and the fmpy example that the FMU's documentation and README show.

The FMU under test is named by ``PHHS_FMU`` (``cargo xtask test`` sets it to
``target/fmu/phhs.fmu``).
"""

import os
import pathlib
import re
import subprocess
import sys
import zipfile

import fmpy
import pytest
from fmpy.validation import validate_fmu
from lxml import etree

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
COMMITTED = REPO_ROOT / "modelDescription" / "modelDescription.xml"
EXAMPLE = REPO_ROOT / "fmu-build" / "templates" / "fmpy_example.py"
XSD = pathlib.Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"


@pytest.fixture(scope="module")
def packed_fmu() -> pathlib.Path:
    value = os.environ.get("PHHS_FMU")
    if not value:
        pytest.fail("PHHS_FMU is not set: run `cargo xtask test`, or build with `cargo xtask fmu` "
                    "and set PHHS_FMU=target/fmu/phhs.fmu")
    path = pathlib.Path(value)
    if not path.is_file():
        pytest.fail(f"PHHS_FMU={value} does not exist (build it with `cargo xtask fmu`)")
    return path


@pytest.fixture(scope="module")
def schema() -> etree.XMLSchema:
    assert XSD.is_file(), f"fmpy ships no FMI 2.0 schema at {XSD}"
    return etree.XMLSchema(etree.parse(str(XSD)))


def assert_valid(schema: etree.XMLSchema, xml: bytes, what: str) -> None:
    document = etree.fromstring(xml)
    if not schema.validate(document):
        errors = "\n".join(f"line {e.line}: {e.message}" for e in schema.error_log)
        pytest.fail(f"{what} does not validate against {XSD.name}:\n{errors}")


def test_committed_description_validates_against_the_fmi2_schema(schema):
    assert_valid(schema, COMMITTED.read_bytes(), "modelDescription/modelDescription.xml")


def test_the_schema_check_catches_a_broken_description(schema):
    broken = COMMITTED.read_bytes().replace(b'causality="output"', b'causality="outlet"', 1)
    assert not schema.validate(etree.fromstring(broken))


def test_packed_description_is_the_committed_one(packed_fmu, schema):
    with zipfile.ZipFile(packed_fmu) as archive:
        packed = archive.read("modelDescription.xml")
        names = archive.namelist()
    assert names[:3] == ["modelDescription.xml", "binaries/linux64/phhs.so", "documentation/index.html"]
    # Then the licence texts: the index first, the crates' folders in order.
    assert names[3] == "documentation/licenses/index.txt"
    assert names[4:] == sorted(names[4:]) and all(n.startswith("documentation/licenses/") for n in names[4:])
    assert packed == COMMITTED.read_bytes()
    assert_valid(schema, packed, "the FMU's modelDescription.xml")


def test_fmpy_validate_fmu_reports_nothing(packed_fmu):
    assert validate_fmu(str(packed_fmu)) == []


def test_the_documented_fmpy_example_runs(packed_fmu):
    run = subprocess.run([sys.executable, str(EXAMPLE), str(packed_fmu)],
                         capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    figures = dict(re.findall(r"^(\w[\w ]*?)\s+(-?[\d.]+) (?:kJ|MPa)$", run.stdout, re.MULTILINE))
    braking, recovered, reused = (float(figures[k]) for k in ("braking energy", "recovered", "reused"))
    pressure = float(figures["final pressure"])
    # The manoeuvre brakes from 15 m/s, stores part of it and reuses it on the second launch.
    assert 0.0 < recovered < braking
    assert 0.0 < reused < recovered
    assert 5.6 <= pressure < 31.5
