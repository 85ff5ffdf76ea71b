"""Reference results of the PHHS FMU, in the layout of the FMI cross-check
repository, and the checks a release runs with them.

    reference.py write --fmu FMU --cycle CSV --dir DIR
        simulate the FMU with fmpy over the drive cycle (1 s stages of the
        backward road-load inputs, held over each stage; default parameters)
        and write DIR/PHHS_in.csv, DIR/PHHS_ref.csv and DIR/PHHS_ref.opt
    reference.py check --fmu FMU --dir DIR [--rtol R]
        simulate again from DIR's inputs and options and compare with
        DIR/PHHS_ref.csv (bit for bit unless --rtol; other platforms' libms
        may round the last bits differently)
    reference.py compare --fmu FMU --library LIB
        the same run with the FMU's library for this platform and with LIB in
        its place: the results must be identical bit for bit
    reference.py validate-fmu --fmu FMU [--platform NAME ...]
        fmpy.validate_fmu finds no problem and fmpy sees every NAME among
        the FMU's platforms
    reference.py validate-repo --repo DIR --fmus N
        fmpy.cross_check.validate_vendor_repo on DIR finds no problem in
        exactly N FMUs
    reference.py validate-sbom --sbom FILE
        FILE is valid CycloneDX 1.5 JSON (the strict schema of
        cyclonedx-python-lib)

Every command exits non-zero with one line per problem.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import sys
import tempfile

import numpy as np

import fmpy
from fmpy.cross_check import validate_vendor_repo
from fmpy.validation import validate_fmu as fmpy_validate_fmu

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "python"))
from analytic import RoadLoad  # noqa: E402  (the suite's backward road-load model)

MODEL = "PHHS"
INPUTS = ["vehicle.speed", "vehicle.torqueDemand", "control.displacementCommand", "control.ratioCommand"]
# The commands matter only in the external mode; the reference runs the
# default (fixed) mode and gives them their start values.
COMMAND_START = {"control.displacementCommand": 0.0, "control.ratioCommand": 2.5}
OUTPUTS = [
    "phhs.wheelTorque",
    "brake.frictionTorque",
    "motor.torqueDemand",
    "accumulator.pressure",
    "accumulator.stateOfCharge",
    "pump.displacement",
    "phhs.mode",
    "energy.braking",
    "energy.recovered",
    "energy.reused",
    "energy.friction",
]
STEP_S = 1.0


def stage_inputs(cycle_csv: pathlib.Path) -> np.ndarray:
    """The cross-check input table: each 1 s stage's mean speed and torque
    demand at its start and at its end, so fmpy holds them over the stage."""
    data = np.genfromtxt(cycle_csv, delimiter=",", names=True)
    if not np.allclose(np.diff(data["time_s"]), STEP_S):
        raise SystemExit(f"{cycle_csv}: expected samples every {STEP_S} s")
    stages = RoadLoad().stages(list(data["speed_mps"]), STEP_S)
    table = np.zeros(2 * len(stages), dtype=[("time", np.float64)] + [(n, np.float64) for n in INPUTS])
    edges = np.arange(len(stages) + 1, dtype=float) * STEP_S
    table["time"] = np.repeat(edges, 2)[1:-1]
    table["vehicle.speed"] = np.repeat([u for u, _ in stages], 2)
    table["vehicle.torqueDemand"] = np.repeat([t for _, t in stages], 2)
    for name, value in COMMAND_START.items():
        table[name] = value
    return table


def simulate(fmu: str, inputs: np.ndarray, start_s: float, stop_s: float, step_s: float) -> np.ndarray:
    return fmpy.simulate_fmu(
        fmu,
        start_time=start_s,
        stop_time=stop_s,
        step_size=step_s,
        output_interval=step_s,
        fmi_type="CoSimulation",
        input=inputs,
        output=OUTPUTS,
    )


def write_csv(path: pathlib.Path, table: np.ndarray) -> None:
    """Unquoted names (the cross-check reader takes the header literally) and
    17 significant digits, which read back to the same doubles."""
    lines = [",".join(table.dtype.names)]
    for row in table:
        lines.append(",".join(f"{float(v):.17g}" for v in row))
    path.write_text("\n".join(lines) + "\n")


def read_csv(path: pathlib.Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="")


def read_options(path: pathlib.Path) -> dict[str, float]:
    options = {}
    for line in path.read_text().splitlines():
        key, _, value = line.partition(",")
        if value:
            options[key.strip()] = float(value)
    return options


def write(args) -> list[str]:
    out = pathlib.Path(args.dir)
    out.mkdir(parents=True, exist_ok=True)
    inputs = stage_inputs(pathlib.Path(args.cycle))
    stop_s = float(inputs["time"][-1])
    result = simulate(args.fmu, inputs, 0.0, stop_s, STEP_S)
    write_csv(out / f"{MODEL}_in.csv", inputs)
    write_csv(out / f"{MODEL}_ref.csv", result)
    (out / f"{MODEL}_ref.opt").write_text(
        f"StartTime, 0.0\nStopTime, {stop_s!r}\nStepSize, {STEP_S!r}\nRelTol, 1e-06\n"
    )
    print(f"reference: {len(result)} rows of {len(OUTPUTS)} outputs over {stop_s:g} s in {out}")
    return []


def differences(name: str, actual: np.ndarray, expected: np.ndarray, rtol: float) -> list[str]:
    if actual.shape != expected.shape:
        return [f"{name}: {actual.shape[0]} rows, expected {expected.shape[0]}"]
    problems = []
    for column in expected.dtype.names:
        a = np.asarray(actual[column], dtype=np.float64)
        e = np.asarray(expected[column], dtype=np.float64)
        if rtol == 0.0:
            bad = a.view(np.uint64) != e.view(np.uint64)
        else:
            bad = ~(np.abs(a - e) <= rtol * np.abs(e) + 1e-12)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            problems.append(
                f"{name}: {column} differs in {int(bad.sum())} of {bad.size} rows; "
                f"first at t = {float(expected[expected.dtype.names[0]][i])}: {a[i]!r} vs {e[i]!r}"
            )
    return problems


def check(args) -> list[str]:
    folder = pathlib.Path(args.dir)
    inputs = read_csv(folder / f"{MODEL}_in.csv")
    options = read_options(folder / f"{MODEL}_ref.opt")
    expected = read_csv(folder / f"{MODEL}_ref.csv")
    result = simulate(args.fmu, inputs, options["StartTime"], options["StopTime"], options["StepSize"])
    # Through the CSV text, as the reference went: 17 digits read back exactly.
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "out.csv"
        write_csv(path, result)
        actual = read_csv(path)
    problems = differences(f"{args.fmu} against {folder / (MODEL + '_ref.csv')}", actual, expected, args.rtol)
    if not problems:
        print(f"reference: {args.fmu} reproduces {folder / (MODEL + '_ref.csv')} ({len(expected)} rows, rtol {args.rtol:g})")
    return problems


def compare(args) -> list[str]:
    inputs = stage_inputs(ROOT / "data" / "cycles" / "udds.csv")
    stop_s = float(inputs["time"][-1])
    with tempfile.TemporaryDirectory() as tmp:
        unzipped = pathlib.Path(fmpy.extract(args.fmu, unzipdir=str(pathlib.Path(tmp) / "fmu")))
        identifier = fmpy.read_model_description(args.fmu).coSimulation.modelIdentifier
        shipped = unzipped / "binaries" / fmpy.platform / (identifier + fmpy.sharedLibraryExtension)
        first = simulate(str(unzipped), inputs, 0.0, stop_s, STEP_S)
        shutil.copyfile(args.library, shipped)
        second = simulate(str(unzipped), inputs, 0.0, stop_s, STEP_S)
    problems = differences(f"{shipped.name} of the FMU against {args.library}", second, first, 0.0)
    if not problems:
        print(f"reference: the FMU's library and {args.library} give identical results ({len(first)} rows)")
    return problems


def validate_fmu(args) -> list[str]:
    problems = [f"{args.fmu}: {p}" for p in fmpy_validate_fmu(args.fmu)]
    platforms = fmpy.supported_platforms(args.fmu)
    problems += [f"{args.fmu}: fmpy finds no {name} binary (it sees {platforms})" for name in args.platform if name not in platforms]
    if not problems:
        print(f"reference: {args.fmu} is valid for fmpy, platforms {', '.join(platforms)}")
    return problems


def validate_repo(args) -> list[str]:
    fmu_count, result_count, problems = validate_vendor_repo.validate_repo(args.repo)
    if fmu_count != args.fmus:
        problems.append(f"{args.repo}: the validator found {fmu_count} FMUs, expected {args.fmus}")
    if not problems:
        print(f"reference: the cross-check validator accepts {fmu_count} FMUs in {args.repo}")
    return problems


def validate_sbom(args) -> list[str]:
    from cyclonedx.schema import SchemaVersion
    from cyclonedx.validation.json import JsonStrictValidator

    error = JsonStrictValidator(SchemaVersion.V1_5).validate_str(pathlib.Path(args.sbom).read_text())
    if error is not None:
        return [f"{args.sbom}: {error}"]
    print(f"reference: {args.sbom} is valid CycloneDX 1.5")
    return []


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("write")
    p.add_argument("--fmu", required=True)
    p.add_argument("--cycle", required=True)
    p.add_argument("--dir", required=True)
    p.set_defaults(run=write)
    p = commands.add_parser("check")
    p.add_argument("--fmu", required=True)
    p.add_argument("--dir", required=True)
    p.add_argument("--rtol", type=float, default=0.0)
    p.set_defaults(run=check)
    p = commands.add_parser("compare")
    p.add_argument("--fmu", required=True)
    p.add_argument("--library", required=True)
    p.set_defaults(run=compare)
    p = commands.add_parser("validate-fmu")
    p.add_argument("--fmu", required=True)
    p.add_argument("--platform", action="append", default=[])
    p.set_defaults(run=validate_fmu)
    p = commands.add_parser("validate-repo")
    p.add_argument("--repo", required=True)
    p.add_argument("--fmus", type=int, required=True)
    p.set_defaults(run=validate_repo)
    p = commands.add_parser("validate-sbom")
    p.add_argument("--sbom", required=True)
    p.set_defaults(run=validate_sbom)
    args = parser.parse_args()
    problems = args.run(args)
    for problem in problems:
        print(f"reference: {problem}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
