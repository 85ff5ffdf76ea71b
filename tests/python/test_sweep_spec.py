"""The design-sweep package (scripts/sweep) without a cluster: the spec's checks, the
design space, the routes and their stage inputs, the battery model, the keys and the
result store.

Bad specs must fail before any task runs: the cluster and the point runner are replaced
by functions that fail the test if called. The stage inputs and the battery energy must be
the optimiser's own (data/tables/predictions.json, written by `cargo xtask dp --bake`).
"""

import json
import pathlib
import re
import shutil
import sys
import zipfile

import numpy as np
import pyarrow.parquet as pq
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

from sweep import cli, cluster, plan, routes, simulate, spec, store  # noqa: E402
from sweep.description import Description  # noqa: E402

PREDICTIONS = ROOT / "data" / "tables" / "predictions.json"
# The paper's fixed rule on 10-15 (the predictions' `fixed` there): 0.02 L/rev.
JP1015_FIXED_DISPLACEMENT = 0.02e-3


def write_spec(directory, text, name="spec.toml"):
    path = pathlib.Path(directory) / name
    path.write_text(text)
    return path


@pytest.fixture
def nothing_runs(monkeypatch):
    """Fails the test if the sweep starts a cluster or runs a point."""

    def forbidden(*_args, **_kwargs):
        raise AssertionError("a point ran or a cluster started for a spec that cannot run")

    monkeypatch.setattr(cluster, "client_for", forbidden)
    monkeypatch.setattr(simulate.LoadedFmu, "run", forbidden)


@pytest.fixture(scope="module")
def loaded(fmu_path):
    fmu = simulate.LoadedFmu(fmu_path)
    yield fmu
    fmu.close()


@pytest.fixture(scope="module")
def predictions():
    return json.loads(PREDICTIONS.read_text())


BAD_SPECS = {
    "unknown parameter": (
        '[grid]\n"pump.maxDisplacment" = [3e-5]\n',
        r"unknown parameter 'pump.maxDisplacment'.*did you mean pump.maxDisplacement",
    ),
    "input, not a parameter": ('[grid]\n"vehicle.speed" = [1.0]\n', r"vehicle.speed is not a parameter"),
    "set by the modes": ('[parameters]\n"control.mode" = "dpPolicy"\n', r"control.mode is set by the spec's `modes`"),
    "out of range": (
        '[grid]\n"pump.efficiency" = [0.9, 1.2]\n',
        r"pump.efficiency = 1.2: above its maximum 1.0 \(modelDescription.xml\)",
    ),
    "below the minimum": (
        '[parameters]\n"control.minSpeed" = -0.5\n',
        r"control.minSpeed = -0.5: below its minimum 0.0 m/s",
    ),
    "wrong type": ('[grid]\n"vehicle.mass" = ["heavy"]\n', r"vehicle.mass = 'heavy': must be a number \(in kg\)"),
    "invalid combination": (
        '[grid]\n"accumulator.minPressure" = [5.6e6, 4.0e6]\n',
        r"design 2 \(accumulator.minPressure=4000000.0\): .*parameter accumulator.minPressure: must be >= "
        r"accumulator.prechargePressure",
    ),
    "empty grid list": ('[grid]\n"pump.maxDisplacement" = []\n', r"the list of pump.maxDisplacement is empty"),
    "empty grid": ("[grid]\n", r"the grid is empty"),
    "latin hypercube out of range": (
        '[latin_hypercube]\nsamples = 4\n[latin_hypercube.ranges]\n"pump.efficiency" = [0.8, 1.1]\n',
        r"pump.efficiency = 1.1: above its maximum",
    ),
    "unknown mode": ("", r"unknown mode 'dpFoo': control.mode has fixed, dpSchedule, dpPolicy"),
    "unknown report axis": ('[report]\ny = "accumulator.volume"\n', r"report: y = 'accumulator.volume' is not a parameter"),
    "unreadable route": ("", r"route 'missing.csv': cannot read .*missing.csv"),
    "malformed route": ("", r"bad.csv: line 3: speed_mps is not a number: 'abc'"),
    "not a route": ("", r"route 'highway': neither a baked cycle of the FMU \(control.cycle: udds, jp1015\) nor a CSV"),
}
ROUTES = {
    "unreadable route": '["udds", "missing.csv"]',
    "malformed route": '["bad.csv"]',
    "not a route": '["highway"]',
}
MODES = {"unknown mode": '["fixed", "dpFoo"]'}


@pytest.mark.parametrize("case", list(BAD_SPECS))
def test_bad_specs_fail_before_anything_runs(case, tmp_path, fmu_path, nothing_runs, capsys):
    body, message = BAD_SPECS[case]
    (tmp_path / "bad.csv").write_text("time_s,speed_mps\n0,1\n1,abc\n")
    route_list = ROUTES.get(case, '["udds"]')
    mode_list = MODES.get(case, '["fixed"]')
    text = f"routes = {route_list}\nmodes = {mode_list}\n{body}"
    path = write_spec(tmp_path, text)
    out = tmp_path / "out"
    status = cli.main(["--spec", str(path), "--out", str(out), "--fmu", fmu_path, "--quiet"])
    error = capsys.readouterr().err
    assert status == 2, error
    assert re.search(message, error), error
    assert not (out / "results.parquet").exists()


def test_dp_schedule_on_a_file_route_needs_the_fmu_to_read_files(tmp_path, fmu_path, nothing_runs, capsys):
    """Until the FMU has control.cycleFile, dpSchedule runs only on its baked cycles: a
    file route in dpSchedule is refused up front, with the way out."""
    (tmp_path / "short.csv").write_text("time_s,speed_mps\n0,0\n1,1\n2,2\n")
    path = write_spec(tmp_path, 'routes = ["short.csv"]\nmodes = ["fixed", "dpSchedule"]\n')
    status = cli.main(["--spec", str(path), "--out", str(tmp_path / "out"), "--fmu", fmu_path, "--quiet"])
    error = capsys.readouterr().err
    if Description(fmu_path).has("control.cycleFile"):
        pytest.skip("the FMU reads routes from files: the FMU's own route check applies")
    assert status == 2
    assert "dpSchedule needs the FMU parameter control.cycleFile" in error
    assert "use a baked cycle (udds, jp1015)" in error


def test_every_fault_is_reported_at_once(tmp_path, fmu_path, nothing_runs):
    path = write_spec(
        tmp_path,
        'routes = ["udds"]\nmodes = ["fixed"]\n[grid]\n"pump.nope" = [1.0]\n"pump.efficiency" = [2.0]\n',
    )
    with pytest.raises(spec.SpecError) as error:
        plan.make(spec.load(path, fmu_path), progress=False)
    assert len(error.value.faults) == 2


@pytest.fixture(scope="module")
def future_fmu(fmu_path, tmp_path_factory):
    """The FMU with the parameter kinds it will gain (Integer, Enumeration, String) added
    to its modelDescription.xml: the spec's checks read them from there."""
    path = tmp_path_factory.mktemp("future") / "future.fmu"
    shutil.copy(fmu_path, path)
    with zipfile.ZipFile(fmu_path) as source:
        xml = source.read("modelDescription.xml").decode()
    types = (
        '<SimpleType name="DpObjective"><Enumeration><Item name="recovered" value="1"/>'
        '<Item name="reused" value="2"/><Item name="battery" value="3"/></Enumeration></SimpleType>'
    )
    variables = (
        '<ScalarVariable name="control.dpGridPoints" valueReference="900" causality="parameter" variability="fixed">'
        '<Integer min="2" max="100000" start="1000"/></ScalarVariable>'
        '<ScalarVariable name="control.dpObjective" valueReference="901" causality="parameter" variability="fixed">'
        '<Enumeration declaredType="DpObjective" start="2"/></ScalarVariable>'
        '<ScalarVariable name="control.cycleFile" valueReference="902" causality="parameter" variability="fixed">'
        '<String start=""/></ScalarVariable>'
        '<ScalarVariable name="vehicle.frontalArea" valueReference="903" causality="parameter" variability="fixed">'
        '<Real unit="m2" min="0.0" start="3.5"/></ScalarVariable>'
    )
    xml = xml.replace("</UnitDefinitions>", '<Unit name="m2"><BaseUnit m="2"/></Unit></UnitDefinitions>')
    xml = xml.replace("</TypeDefinitions>", types + "</TypeDefinitions>")
    xml = xml.replace("</ModelVariables>", variables + "</ModelVariables>")
    with zipfile.ZipFile(fmu_path) as source, zipfile.ZipFile(path, "w") as target:
        for entry in source.namelist():
            data = xml.encode() if entry == "modelDescription.xml" else source.read(entry)
            target.writestr(entry, data)
    return Description(path)


def test_parameter_kinds_come_from_the_model_description(future_fmu, tmp_path):
    grid = {"control.dpGridPoints": [500, 2000.0], "control.dpObjective": ["reused", "battery"]}
    constants = {"vehicle.frontalArea": 4.2}
    checked = spec.Spec(tmp_path / "s.toml", future_fmu.path, ["udds"], ["fixed"], constants, grid)
    designs = spec.designs(checked, future_fmu)
    assert len(designs) == 4
    assert designs[0] == {"vehicle.frontalArea": 4.2, "control.dpGridPoints": 500, "control.dpObjective": "reused"}
    assert type(designs[-1]["control.dpGridPoints"]) is int
    assert future_fmu.parameters["control.dpObjective"].fmi_value("battery") == 3
    assert future_fmu.parameters["control.dpObjective"].start == "reused"
    bad = {
        "control.dpGridPoints": [1.5, 1],
        "control.dpObjective": [2],
    }
    with pytest.raises(spec.SpecError) as error:
        spec.designs(spec.Spec(tmp_path / "s.toml", future_fmu.path, ["udds"], ["fixed"], {}, bad), future_fmu)
    faults = "\n".join(error.value.faults)
    assert "control.dpGridPoints = 1.5: must be an integer" in faults
    assert "control.dpGridPoints = 1: below its minimum 2" in faults
    assert "control.dpObjective = 2: must be one of recovered, reused, battery (by item name)" in faults
    cycle_file = spec.Spec(tmp_path / "s.toml", future_fmu.path, ["udds"], ["fixed"], {"control.cycleFile": "a.csv"})
    with pytest.raises(spec.SpecError, match="control.cycleFile is set by the spec's `routes`"):
        spec.designs(cycle_file, future_fmu)


def test_the_road_load_follows_the_fmus_parameters_once_it_has_them(future_fmu, loaded):
    """With vehicle.frontalArea in the FMU, the design's value enters the stage inputs; the
    FMU of today has none, and its backward model's value applies."""
    route = routes.load("udds", loaded.description, ".")
    today = routes.stage_inputs(route, loaded.description, {})[1]
    same = routes.stage_inputs(route, future_fmu, {"vehicle.frontalArea": 3.5})[1]
    larger = routes.stage_inputs(route, future_fmu, {"vehicle.frontalArea": 5.0})[1]
    assert np.array_equal(today, same)
    assert np.all(larger >= today) and np.any(larger > today)


def test_latin_hypercube_is_seeded_and_stratified(loaded, tmp_path):
    ranges = {"pump.maxDisplacement": [2e-5, 6e-5], "accumulator.prechargeVolume": [0.015, 0.035]}
    samples = 25
    sampled = spec.Spec(tmp_path / "s.toml", loaded.description.path, ["udds"], ["fixed"], latin_hypercube=(samples, 7, ranges))
    designs = spec.designs(sampled, loaded.description)
    assert designs == spec.designs(sampled, loaded.description)
    assert len(designs) == samples
    for name, (low, high) in ranges.items():
        values = np.array([d[name] for d in designs])
        assert np.all((values >= low) & (values <= high))
        strata = np.floor((values - low) / (high - low) * samples).astype(int)
        assert sorted(strata) == list(range(samples)), name
    other = spec.Spec(tmp_path / "s.toml", loaded.description.path, ["udds"], ["fixed"], latin_hypercube=(samples, 8, ranges))
    assert spec.designs(other, loaded.description) != designs


def test_stage_inputs_are_the_optimisers(loaded, predictions):
    """The FMU is driven with exactly what the DP solves for: mean speed and road-load
    torque demand per 1 s stage, bit for bit."""
    for cycle in ("udds", "jp1015"):
        route = routes.load(cycle, loaded.description, ".")
        speed, torque = routes.stage_inputs(route, loaded.description, {})
        assert np.array_equal(speed, predictions[cycle]["speed_mps"])
        assert np.array_equal(torque, predictions[cycle]["torque_demand_nm"])


def test_rows_reproduce_the_optimisers_energies_and_battery(loaded, predictions):
    """A default design on a baked cycle gives the optimiser's predicted energies and EV
    battery energy (its `battery` objective's model) in each mode."""
    runs = {"fixed": "fixed", "dpSchedule": "schedule", "dpPolicy": "policy"}
    for cycle in ("udds", "jp1015"):
        route = routes.load(cycle, loaded.description, ".")
        for mode, name in runs.items():
            parameters = {"control.fixedDisplacement": JP1015_FIXED_DISPLACEMENT} if cycle == "jp1015" else {}
            row = loaded.run(simulate.Point("k", route.id, mode, parameters), route)
            expected = predictions[cycle][name]
            for column, key in (
                ("energy.braking", "braking_j"),
                ("energy.recovered", "recovered_j"),
                ("energy.reused", "reused_j"),
                ("energy.friction", "friction_j"),
                ("energy.losses", "losses_j"),
                ("accumulator.energy", "stored_at_end_j"),
                ("battery_J", "battery_j"),
                ("ev_alone_battery_J", "ev_only_battery_j"),
                ("battery_saving", "battery_saving"),
            ):
                assert row[column] == pytest.approx(expected[key], rel=1e-9, abs=1e-6), (cycle, mode, column)
            assert row["stages"] == len(predictions[cycle]["speed_mps"])
            assert row["dp_solve_s"] >= 0.0 and row["wall_s"] >= row["simulation_s"]


def test_route_files(loaded, tmp_path):
    description = loaded.description
    torque = tmp_path / "torque.csv"
    torque.write_text("time_s,speed_mps,torque_Nm\n0,0,0\n1,2,400\n2,4,-200\n")
    route = routes.load(str(torque), description, tmp_path)
    speed, demand = routes.stage_inputs(route, description, {"vehicle.mass": 9000.0})
    assert speed.tolist() == [1.0, 3.0]
    assert demand.tolist() == [200.0, 100.0]  # the column's stage means, whatever the vehicle
    assert routes.load(f"file://{torque}", description, "/").sha256 == route.sha256
    half = tmp_path / "half.csv"
    half.write_text("time_s,speed_mps\n" + "".join(f"{0.5 * k},{0.25 * k}\n" for k in range(9)))
    resampled = routes.load("half.csv", description, tmp_path)
    assert resampled.stages == 4
    assert resampled.boundary_speed_mps.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    faults = {
        "": "the file is empty",
        "t,v\n0,1\n1,2\n": "line 1: the header must be time_s,speed_mps",
        "time_s,speed_mps\n0,1\n": "a route needs at least 2 rows, got 1",
        "time_s,speed_mps\n0,1\n1,2\n1,3\n": "line 4: time_s must increase strictly",
        "time_s,speed_mps\n0,1\n1,-2\n": "line 3: speed_mps must be >= 0",
        "time_s,speed_mps\n0,1\n1,nan\n": "line 3: speed_mps is not finite",
        "time_s,speed_mps\n0,1\n1\n": "line 3: 1 fields, the header has 2",
        "time_s,speed_mps\n0,1\n0.2,1\n": "less than one 1 s stage",
    }
    for text, message in faults.items():
        path = tmp_path / "fault.csv"
        path.write_text(text)
        with pytest.raises(routes.RouteError, match=re.escape(message)):
            routes.load(str(path), description, tmp_path)


def test_keys_name_what_determines_a_row(loaded, tmp_path):
    description = loaded.description
    udds = routes.load("udds", description, ".")
    copy = tmp_path / "udds.csv"
    copy.write_text(udds.text)
    as_file = routes.load(str(copy), description, tmp_path)
    key = plan.point_key(description.sha256, {"vehicle.mass": 3600.0}, udds, "fixed")
    assert key == plan.point_key(description.sha256, {"vehicle.mass": 3600.0}, udds, "fixed")
    others = {
        plan.point_key("0" * 64, {"vehicle.mass": 3600.0}, udds, "fixed"),
        plan.point_key(description.sha256, {"vehicle.mass": 3601.0}, udds, "fixed"),
        plan.point_key(description.sha256, {"vehicle.mass": 3600.0}, udds, "dpPolicy"),
        plan.point_key(description.sha256, {"vehicle.mass": 3600.0}, as_file, "fixed"),
    }
    assert key not in others and len(others) == 4
    # The same value written as an integer or a float is one design.
    parameter = description.parameters["vehicle.mass"]
    assert plan.point_key(description.sha256, {"vehicle.mass": parameter.check(3600)}, udds, "fixed") == key


def test_the_store_writes_a_key_once_and_one_sweep_at_a_time(loaded, tmp_path):
    description = loaded.description
    route = routes.load("jp1015", description, ".")
    rows = [loaded.run(simulate.Point(f"key{i}", route.id, "fixed", {"vehicle.mass": 3000.0 + i}), route) for i in range(3)]
    columns = store.schema(description, ["vehicle.mass"])
    with store.ResultStore(tmp_path, columns) as results:
        assert results.append(rows[:2]) == 2
        assert results.append(rows) == 1
        assert results.append(rows) == 0
        with pytest.raises(store.StoreBusy):
            store.ResultStore(tmp_path, columns)
    with store.ResultStore(tmp_path, columns) as results:
        assert results.keys == {"key0", "key1", "key2"}
        table = results.read({"key1", "key2"})
    assert sorted(zip(table.column("key").to_pylist(), table.column("vehicle.mass").to_pylist())) == [
        ("key1", 3001.0),
        ("key2", 3002.0),
    ]
    assert pq.read_table(tmp_path / "results.parquet").num_rows == 3


def test_check_runs_nothing_and_report_only_reads_the_rows(tmp_path, fmu_path, nothing_runs, capsys):
    path = write_spec(
        tmp_path,
        'routes = ["jp1015"]\nmodes = ["fixed"]\n[grid]\n"pump.maxDisplacement" = [4e-5, 5e-5]\n',
    )
    out = tmp_path / "out"
    assert cli.main(["--spec", str(path), "--out", str(out), "--fmu", fmu_path, "--check", "--quiet"]) == 0
    assert "ok: 2 designs x 1 routes x 1 modes = 2 points" in capsys.readouterr().out
    assert not out.exists()
    assert cli.main(["--spec", str(path), "--out", str(out), "--fmu", fmu_path, "--report-only", "--quiet"]) == 0
    assert "No rows yet." in (out / "report.html").read_text()


def test_file_routes_in_dp_schedule_once_the_fmu_reads_them(loaded, tmp_path):
    """With control.cycleFile in the FMU, a file route runs in dpSchedule: the FMU reads
    the file (a copy the runner writes on its own machine) and solves the DP at
    initialization; UDDS as a file gives what the baked UDDS gives."""
    description = loaded.description
    if not description.has("control.cycleFile"):
        pytest.skip("the FMU has no control.cycleFile: dpSchedule drives its baked cycles only")
    baked = routes.load("udds", description, ".")
    copy = tmp_path / "udds-copy.csv"
    copy.write_text(baked.text)
    as_file = routes.load(str(copy), description, tmp_path)
    assert loaded.check({}, mode="dpSchedule", route=as_file) is None
    from_file = loaded.run(simulate.Point("file", as_file.id, "dpSchedule", {}), as_file)
    from_table = loaded.run(simulate.Point("baked", baked.id, "dpSchedule", {}), baked)
    for column in ("energy.recovered", "energy.reused", "battery_J", "accumulator.pressure"):
        assert from_file[column] == pytest.approx(from_table[column], rel=1e-9), column
