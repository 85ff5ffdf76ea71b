"""Design sweeps on Dask (scripts/sweep): the same numbers as serial fmpy runs, on a
LocalCluster, on a cluster that loses a worker, and across interruptions.

* A 2 x 2 design sweep over two routes and two modes on a LocalCluster of 2 workers gives
  exactly what fmpy's simulate_fmu gives for each point run on its own.
* A `dask scheduler` and two `dask worker` processes (which have neither the package nor
  the FMU: both are shipped), one worker SIGKILLed while it runs a point: the sweep
  completes, every row is there once, the values are the serial run's.
* A sweep interrupted (SIGINT, then SIGKILL of the whole process group) and rerun: the rows
  complete, none twice, the values are the serial run's.
"""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import fmpy
import numpy as np
import pyarrow.parquet as pq
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"
sys.path.insert(0, str(SCRIPTS))

from distributed import Client  # noqa: E402
from sweep import plan, run, spec  # noqa: E402

TIMEOUT_S = 180
TIMING_COLUMNS = ("dp_solve_s", "simulation_s", "wall_s", "cpu_s")
DASK = pathlib.Path(sys.executable).parent / "dask"

SMALL_SPEC = """
routes = ["udds", "jp1015"]
modes = ["fixed", "dpSchedule"]
[grid]
"pump.maxDisplacement" = [4.0e-5, 5.0e-5]
"accumulator.prechargeVolume" = [0.020, 0.025]
"""

# 6 x 4 designs x 2 routes x 2 modes = 96 points: long enough to be interrupted.
RESUME_SPEC = """
routes = ["udds", "jp1015"]
modes = ["fixed", "dpPolicy"]
[grid]
"pump.maxDisplacement" = [3.0e-5, 3.5e-5, 4.0e-5, 4.5e-5, 5.0e-5, 5.5e-5]
"accumulator.prechargeVolume" = [0.015, 0.020, 0.025, 0.030]
"""


def write_spec(directory, text):
    path = pathlib.Path(directory) / "spec.toml"
    path.write_text(text)
    return path


def read_rows(out_dir):
    table = pq.read_table(pathlib.Path(out_dir) / "results.parquet")
    return table.to_pylist()


def by_key(rows):
    keyed = {row["key"]: row for row in rows}
    assert len(keyed) == len(rows), "a key is written twice"
    return keyed


def assert_same_values(rows, reference):
    """Every row equals the reference's row of its key, bit for bit, timings aside."""
    assert set(rows) == set(reference)
    for key, row in rows.items():
        for column, value in reference[key].items():
            if column not in TIMING_COLUMNS:
                assert row[column] == value, (key, column, row[column], value)


def plan_keys(spec_path, fmu_path):
    return {point.key for point in plan.make(spec.load(spec_path, fmu_path), progress=False).points}


def serial_rows(spec_path, fmu_path, out_dir):
    outcome = run.sweep(spec_path, out_dir, default_fmu=fmu_path, serial=True, progress=False, report=False, log=lambda _: None)
    assert not outcome.failures
    return by_key(read_rows(out_dir))


# ------------------------------------------------- LocalCluster against fmpy


def fmpy_row(fmu_path, description, point, route):
    """One point run on its own with fmpy's simulate_fmu: the stage inputs held over each
    1 s step, the outputs sampled every second; the battery from the stage energies."""
    from sweep import routes

    speed, torque = routes.stage_inputs(route, description, point.parameters)
    stages = len(speed)
    names = ["vehicle.speed", "vehicle.torqueDemand"]
    signals = np.zeros(2 * stages, dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
    signals["time"] = np.repeat(np.arange(stages + 1, dtype=float), 2)[1:-1]
    signals["vehicle.speed"] = np.repeat(speed, 2)
    signals["vehicle.torqueDemand"] = np.repeat(torque, 2)
    modes = description.parameters["control.mode"].items
    start = {"control.mode": modes[point.mode], **point.parameters}
    if point.mode == "dpSchedule":
        start["control.cycle"] = description.parameters["control.cycle"].items[route.baked]
    result = fmpy.simulate_fmu(
        fmu_path,
        start_time=0.0,
        stop_time=float(stages),
        output_interval=1.0,
        input=signals,
        start_values=start,
        output=description.recorded_outputs,
    )
    assert len(result) == stages + 1
    mass = point.parameters.get("vehicle.mass", 3600.0)
    limit_j = mass * 9.81 * 0.1 * speed * 1.0
    motor, friction = np.diff(result["energy.motor"]), np.diff(result["energy.friction"])
    traction, braking = np.diff(result["energy.traction"]), np.diff(result["energy.braking"])
    battery = sum(m / 0.92 - 0.92 * min(f, lim) for m, f, lim in zip(motor, friction, limit_j))
    alone = sum(t / 0.92 - 0.92 * min(b, lim) for t, b, lim in zip(traction, braking, limit_j))
    row = {name: float(result[name][-1]) for name in description.recorded_outputs}
    row.update(battery_J=battery, ev_alone_battery_J=alone, stages=stages)
    return row


def test_local_cluster_gives_the_numbers_of_serial_fmpy_runs(tmp_path, fmu_path):
    spec_path = write_spec(tmp_path, SMALL_SPEC)
    out = tmp_path / "out"
    lines = []
    outcome = run.sweep(
        spec_path, out, workers=2, default_fmu=fmu_path, dashboard_address="127.0.0.1:0", progress=False, log=lines.append
    )
    assert not outcome.failures and not outcome.interrupted
    assert outcome.points == 16 and outcome.written == 16
    assert any("LocalCluster of 2 worker processes; dashboard http://127.0.0.1:" in line for line in lines), lines
    rows = by_key(read_rows(out))
    checked = plan.make(spec.load(spec_path, fmu_path), progress=False)
    assert set(rows) == {point.key for point in checked.points}
    for point in checked.points:
        row = rows[point.key]
        route = checked.route(point)
        assert (row["mode"], row["route"]) == (point.mode, route.label)
        for name, value in point.parameters.items():
            assert row[name] == value
        expected = fmpy_row(fmu_path, checked.description, point, route)
        for column, value in expected.items():
            if column.startswith("battery") or column.startswith("ev_alone"):
                assert row[column] == pytest.approx(value, rel=1e-12), (point, column)
            else:
                assert row[column] == value, (point, column)
    for name in ("report.html", "heatmap-udds.png", "heatmap-jp1015.png", "dp-gain-udds.png", "pareto.png"):
        assert (out / name).is_file(), name
    page = (out / "report.html").read_text()
    assert "Best design per route" in page and "Pareto front" in page
    # Run again into the same directory: everything is there, nothing runs.
    again = run.sweep(spec_path, out, workers=2, default_fmu=fmu_path, progress=False, report=False, log=lambda _: None)
    assert (again.skipped, again.written) == (16, 0)
    assert len(read_rows(out)) == 16


# ------------------------------------------- a worker killed on a real cluster


@pytest.fixture
def dask_cluster(tmp_path):
    """`dask scheduler` and two `dask worker` processes on the loopback, started in a
    directory without the package or the FMU and without PYTHONPATH."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    scheduler_file = tmp_path / "scheduler.json"
    processes = {}
    try:
        processes["scheduler"] = subprocess.Popen(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address", "127.0.0.1:0",
             "--scheduler-file", scheduler_file],
            cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + TIMEOUT_S
        while not scheduler_file.is_file() or not scheduler_file.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        for name in ("w1", "w2"):
            processes[name] = subprocess.Popen(
                [DASK, "worker", "--scheduler-file", scheduler_file, "--nthreads", "1", "--no-nanny", "--name", name,
                 "--host", "127.0.0.1", "--no-dashboard", "--local-directory", tmp_path / name],
                cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )
        address = json.loads(scheduler_file.read_text())["address"]
        yield address, processes
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.kill()
        for process in processes.values():
            process.wait(timeout=TIMEOUT_S)


def test_a_killed_worker_loses_nothing(tmp_path, fmu_path, dask_cluster):
    address, processes = dask_cluster
    spec_path = write_spec(tmp_path, SMALL_SPEC)
    reference = serial_rows(spec_path, fmu_path, tmp_path / "serial")
    killed = {}
    with Client(address, timeout=TIMEOUT_S) as inspector:
        inspector.wait_for_workers(2, timeout=TIMEOUT_S)
        names = {addr: info["name"] for addr, info in inspector.scheduler_info(n_workers=-1)["workers"].items()}

        def kill_a_busy_worker(_row):
            if killed:
                return
            for addr, keys in inspector.processing().items():
                if keys and addr in names:
                    processes[names[addr]].send_signal(signal.SIGKILL)
                    killed[names[addr]] = list(keys)
                    return

        outcome = run.sweep(
            spec_path, tmp_path / "out", scheduler=address, workers=2, default_fmu=fmu_path,
            progress=False, report=False, log=lambda _: None, after_row=kill_a_busy_worker,
        )
    assert killed, "no worker was running a point to kill"
    (victim,) = killed
    assert processes[victim].wait(timeout=TIMEOUT_S) == -signal.SIGKILL
    assert not outcome.failures and not outcome.interrupted
    rows = by_key(read_rows(tmp_path / "out"))
    assert len(rows) == 16
    assert_same_values(rows, reference)
    survivor = "w2" if victim == "w1" else "w1"
    sha256 = next(iter(rows.values()))["fmu_sha256"]
    shipped = list((tmp_path / survivor).glob(f"**/phhs-sweep/{sha256}.fmu"))
    assert shipped, "the FMU was not shipped to the worker"


# ----------------------------------------------------- interrupted and resumed


def start_sweep(spec_path, out, fmu_path):
    return subprocess.Popen(
        [sys.executable, "-m", "sweep", "--spec", spec_path, "--out", out, "--fmu", fmu_path, "--workers", "2",
         "--flush-seconds", "0.2", "--dashboard-address", "127.0.0.1:0", "--quiet", "--no-report"],
        cwd=SCRIPTS, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )


def parts(out):
    return sorted((pathlib.Path(out) / "results.parquet").glob("part-*.parquet"))


def interrupt_after_new_rows(process, out, signum):
    """Sends `signum` to the sweep's whole process group once a part more than there was
    is written; returns the sweep's output."""
    before = len(parts(out))
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while len(parts(out)) <= before:
            assert process.poll() is None, f"the sweep ended before it was interrupted:\n{process.stdout.read()}"
            assert time.monotonic() < deadline, "no rows were written"
            time.sleep(0.02)
        os.killpg(process.pid, signum)
        output, _ = process.communicate(timeout=TIMEOUT_S)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    return output


def test_an_interrupted_sweep_resumes_without_duplicates(tmp_path, fmu_path):
    spec_path = write_spec(tmp_path, RESUME_SPEC)
    out = tmp_path / "out"
    keys = plan_keys(spec_path, fmu_path)
    assert len(keys) == 96

    first = start_sweep(spec_path, out, fmu_path)
    output = interrupt_after_new_rows(first, out, signal.SIGINT)
    assert first.returncode == 130, output
    assert "interrupted" in output and "rerun the same command to resume" in output
    after_sigint = by_key(read_rows(out))
    assert 0 < len(after_sigint) < len(keys)

    second = start_sweep(spec_path, out, fmu_path)
    interrupt_after_new_rows(second, out, signal.SIGKILL)
    assert second.returncode == -signal.SIGKILL
    after_sigkill = by_key(read_rows(out))
    assert set(after_sigint) <= set(after_sigkill) and len(after_sigkill) < len(keys)

    outcome = run.sweep(spec_path, out, workers=2, default_fmu=fmu_path, dashboard_address="127.0.0.1:0",
                        progress=False, report=False, log=lambda _: None)
    assert not outcome.failures
    assert outcome.skipped == len(after_sigkill)
    assert outcome.written == len(keys) - len(after_sigkill)
    rows = by_key(read_rows(out))
    assert set(rows) == keys
    assert not list((out / "results.parquet").glob(".*")), "a half-written part is left"
    assert_same_values(rows, serial_rows(spec_path, fmu_path, tmp_path / "serial"))
