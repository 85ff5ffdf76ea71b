"""Saved FMU states carry everything that decides the future, through fmpy:
in every control mode, over a whole cycle with its stage inputs and steps of
0.1 s summed by the master, a state taken at cut points inside the 1 s
stages (not only at their boundaries), serialized, deserialized into a fresh
instance and set there continues bit for bit like the uninterrupted run, in
this process and in another. Blobs of format version 1 (without the
controller's memory) are refused with the reason.
"""

from __future__ import annotations

import hashlib
import json
import pathlib
import subprocess
import sys

import pytest
from fmpy.fmi1 import FMICallException

from importer_master import MODES, Master, stage_inputs, start

STEP_S = 0.1
# A cut every 3.7 s: at every tenth of a stage in turn, boundaries included.
CUT_EVERY = 37
# Cut points handed to the second process, each continued for WINDOW steps
# (the last one to the end of the cycle).
CROSS_PROCESS_CUTS = 12
WINDOW = 150


def digest(slave) -> str:
    """Every output of ``slave``, bit for bit, as a short hash."""
    return hashlib.sha256(slave.snapshot_bytes()).hexdigest()[:32]


def record(master: Master, stop_s: float) -> tuple[int, str, tuple]:
    """One step and what it shows: status, outputs, warnings logged."""
    slave = master.slave
    before = len(slave.messages)
    status = master.step(stop_s)
    warnings = tuple(m for m in slave.messages[before:] if m[1] == "logWarning")
    return status, digest(slave), warnings


def serialized(slave) -> bytes:
    state = slave.fmu.getFMUstate()
    blob = bytes(slave.fmu.serializeFMUstate(state))
    slave.fmu.freeFMUstate(state)
    return blob


def restore(slave, blob: bytes) -> None:
    state = slave.fmu.deSerializeFMUstate(blob)
    slave.fmu.setFMUstate(state)
    slave.fmu.freeFMUstate(state)


def whole_run(open_slave, mode, cycle, stages, blobs_at=()):
    """The uninterrupted run: one record per step, and the serialized state
    after each step index in ``blobs_at``."""
    stop_s = float(len(stages))
    slave = open_slave(f"{mode} whole")
    slave.fmu.setDebugLogging(True, ["logWarning"])
    start(slave, mode, cycle, 0.0, stop_s)
    master = Master(slave, stages, 0.0, STEP_S)
    records, blobs = [], {}
    while master.time < stop_s:
        records.append(record(master, stop_s))
        if len(records) - 1 in blobs_at:
            blobs[len(records) - 1] = (serialized(slave), master.time)
    return records, blobs


@pytest.mark.parametrize("mode, cycle", MODES)
def test_a_state_cut_inside_stages_continues_bit_for_bit(open_slave, mode, cycle):
    stages = stage_inputs(cycle, mode)
    if mode == "dpSchedule" and cycle == "jp1015":
        # Off the cycle from 200 s: the departure is noticed once, also
        # across the cuts (the notices raised are part of the state).
        for inputs in stages[200:]:
            inputs["vehicle.speed"] += 3.0
    expected, _ = whole_run(open_slave, mode, cycle, stages)
    stop_s = float(len(stages))

    # The same run moved to a fresh instance at every cut.
    slave = open_slave(f"{mode} cut 0")
    slave.fmu.setDebugLogging(True, ["logWarning"])
    start(slave, mode, cycle, 0.0, stop_s)
    master = Master(slave, stages, 0.0, STEP_S)
    got = []
    while master.time < stop_s:
        k = len(got)
        if k % CUT_EVERY == CUT_EVERY - 1:
            blob = serialized(master.slave)
            master.slave.free()
            fresh = open_slave(f"{mode} cut {k}")
            fresh.fmu.setDebugLogging(True, ["logWarning"])
            restore(fresh, blob)
            master.slave = fresh
        got.append(record(master, stop_s))
    assert len(got) == len(expected)
    first = next((k for k, (a, b) in enumerate(zip(got, expected)) if a != b), None)
    assert first is None, f"differs from step {first} on: {got[first]} vs {expected[first]}"
    warned = [k for k, (status, _, _) in enumerate(expected) if status != 0]
    if mode == "dpSchedule" and cycle == "jp1015":
        assert warned == [2000], warned
    else:
        assert warned == []


# The second process: loads the FMU, deserializes the bytes the first one
# wrote, continues, and writes its records.
CONTINUE_ELSEWHERE = """
import json, pathlib, sys
import fmpy
sys.path.insert(0, {here!r})
from conftest import Slave
from importer_master import Master, stage_inputs
from test_state_continuation import WINDOW, digest, record, restore
fmu, mode, cycle, directory = sys.argv[1:5]
stages = stage_inputs(cycle, mode)
stop_s = float(len(stages))
description = fmpy.read_model_description(fmu)
unzipped = fmpy.extract(fmu)
out = {{}}
cuts = json.loads(pathlib.Path(directory, "cuts.json").read_text())
for i, (k, time) in enumerate(cuts):
    slave = Slave(unzipped, description, f"elsewhere {{k}}", True)
    slave.fmu.setDebugLogging(True, ["logWarning"])
    restore(slave, pathlib.Path(directory, f"{{k}}.state").read_bytes())
    master = Master(slave, stages, 0.0, 0.1)
    master.time = time
    records = []
    last = i == len(cuts) - 1
    while master.time < stop_s and (last or len(records) < WINDOW):
        records.append(record(master, stop_s))
    out[k] = records
    slave.free()
print(json.dumps(out))
"""


@pytest.mark.parametrize("mode, cycle", MODES)
def test_a_state_cut_inside_stages_continues_in_another_process(open_slave, fmu_path, tmp_path, mode, cycle):
    stages = stage_inputs(cycle, mode)
    steps = 10 * len(stages)
    # Cuts spread over the cycle, each at another tenth of its stage.
    cuts = [round((i + 0.5) * steps / CROSS_PROCESS_CUTS) for i in range(CROSS_PROCESS_CUTS)]
    cuts = [k - k % 10 + i % 10 for i, k in enumerate(cuts)]
    expected, blobs = whole_run(open_slave, mode, cycle, stages, set(cuts))
    for k, (blob, _) in blobs.items():
        (tmp_path / f"{k}.state").write_bytes(blob)
    (tmp_path / "cuts.json").write_text(json.dumps([[k, blobs[k][1]] for k in cuts]))
    script = CONTINUE_ELSEWHERE.format(here=str(pathlib.Path(__file__).parent))
    done = subprocess.run(
        [sys.executable, "-c", script, fmu_path, mode, cycle, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    continued = json.loads(done.stdout)
    for k in cuts:
        records = [tuple([status, outputs, tuple(tuple(w) for w in warnings)])
                   for status, outputs, warnings in continued[str(k)]]
        want = expected[k + 1:k + 1 + len(records)]
        assert len(records) in (WINDOW, len(expected) - k - 1), (k, len(records))
        first = next((i for i, (a, b) in enumerate(zip(records, want)) if a != b), None)
        assert first is None, f"cut after step {k}: differs {first} steps on"


def as_version_1(blob: bytes) -> bytes:
    """``blob`` in the layout of format version 1: the payload without the
    controller's memory (its last 31 bytes), resealed (docs/guarantees.md)."""
    guid_len = int.from_bytes(blob[10:12], "little")
    payload_at = 12 + guid_len + 4
    payload_len = int.from_bytes(blob[payload_at - 4:payload_at], "little")
    assert payload_len == 329
    old = bytearray(blob[:payload_at + payload_len - 31])
    old[8:10] = (1).to_bytes(2, "little")
    old[payload_at - 4:payload_at] = (payload_len - 31).to_bytes(4, "little")
    return bytes(old) + hashlib.sha256(old).digest()[:8]


def test_old_version_blobs_are_refused_with_the_reason(open_slave):
    source = open_slave("source")
    start(source, "dpSchedule", "udds", 0.0, 100.0)
    master = Master(source, stage_inputs("udds", "dpSchedule"), 0.0, STEP_S)
    master.run(203)
    blob = serialized(source)
    target = open_slave("target")
    start(target, "fixed", "udds")
    before = target.snapshot_bytes()
    for old, reason in [
        (as_version_1(blob), "format version 1, written by an earlier build that did not save the controller's memory"),
        (blob[:8] + (3).to_bytes(2, "little") + blob[10:], "format version 3; this FMU reads version 2"),
    ]:
        with pytest.raises(FMICallException) as refused:
            target.fmu.deSerializeFMUstate(old)
        assert refused.value.status == 3
        message = target.errors()[-1][2]
        assert message.startswith("fmi2DeSerializeFMUstate: serialized FMU state has " + reason), message
    # Refused, nothing changed; the genuine blob restores.
    assert target.snapshot_bytes() == before
    restore(target, blob)
