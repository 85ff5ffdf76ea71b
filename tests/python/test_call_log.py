"""The call log (category logCalls), through fmpy's printf-style logger:
every line shows the arguments as a C programmer reads them (reals with all
their digits, fmi2True/fmi2False, NULL, the FMU state pointers), and no
line of any category shows a Rust form such as Ok(...) or Some(...).
"""

import math
import re

import pytest
from fmpy.fmi1 import FMICallException

from importer_master import Master, stage_inputs, start

RUST_FORMS = re.compile(r"\b(Ok|Err|Some|None)\b|BadArgument|\{ ")


def calls(slave) -> list[str]:
    return [m for _, category, m in slave.messages if category == "logCalls"]


def test_calls_read_as_c(open_slave, vr):
    slave = open_slave("logged")
    slave.fmu.setDebugLogging(True, ["logCalls"])
    slave.fmu.setupExperiment(startTime=0.25, stopTime=10.0)
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()
    speed = vr["vehicle.speed"]
    with pytest.raises(FMICallException):
        slave.fmu.setReal([speed], [math.nan])
    slave.fmu.fmi2Reset(slave.fmu.component)
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()
    slave.fmu.setReal([speed, vr["vehicle.torqueDemand"]], [12.5, -2000.0])
    slave.fmu.fmi2DoStep(slave.fmu.component, 0.0, 0.1, 0)
    slave.fmu.fmi2DoStep(slave.fmu.component, 0.1, 2.8421709430404007e-13, 1)
    state = slave.fmu.getFMUstate()
    size = len(slave.fmu.serializeFMUstate(state))
    slave.fmu.freeFMUstate(state)
    instantiate, debug_logging, *logged = calls(slave)
    assert instantiate.startswith('fmi2Instantiate(instanceName = "logged", fmuResourceLocation = "file:///')
    assert debug_logging == 'fmi2SetDebugLogging(loggingOn = fmi2True, categories = ["logCalls"])'
    expected = [
        "fmi2SetupExperiment(startTime = 0.25, stopTimeDefined = fmi2True, stopTime = 10)",
        "fmi2EnterInitializationMode()",
        "fmi2ExitInitializationMode()",
        f"fmi2SetReal(vr = [{speed}], value = [NaN])",
        "fmi2Reset()",
        "fmi2SetupExperiment(startTime = 0, stopTimeDefined = fmi2False)",
        "fmi2EnterInitializationMode()",
        "fmi2ExitInitializationMode()",
        f"fmi2SetReal(vr = [{speed}, {vr['vehicle.torqueDemand']}], value = [12.5, -2000])",
        "fmi2DoStep(currentCommunicationPoint = 0, communicationStepSize = 0.1, "
        "noSetFMUStatePriorToCurrentPoint = fmi2False)",
        "fmi2DoStep(currentCommunicationPoint = 0.1, communicationStepSize = 2.8421709430404007e-13, "
        "noSetFMUStatePriorToCurrentPoint = fmi2True)",
        "fmi2GetFMUstate(*FMUstate = NULL)",
        "fmi2SerializedFMUstateSize(FMUstate = 0x1)",
        f"fmi2SerializeFMUstate(FMUstate = 0x1, size = {size})",
        "fmi2FreeFMUstate(*FMUstate = 0x1)",
    ]
    assert logged == expected


def test_no_line_shows_a_rust_form(open_slave):
    """A whole short run with every category on, errors included."""
    slave = open_slave("everything")
    slave.fmu.setDebugLogging(True, [])
    start(slave, "dpSchedule", "jp1015", 100.0, 160.0)
    stages = stage_inputs("jp1015", "dpSchedule")
    for inputs in stages[20:]:
        inputs["vehicle.speed"] += 3.0  # a notice, too
    Master(slave, stages, 100.0, 0.1).run(600, 160.0)
    for bad in (lambda: slave.fmu.doStep(3.0, 0.1), lambda: slave.fmu.deSerializeFMUstate(b"PHHSSTAT\x02")):
        with pytest.raises(FMICallException):
            bad()
    slave.fmu.fmi2Reset(slave.fmu.component)
    categories = {category for _, category, _ in slave.messages}
    assert {"logCalls", "logWarning", "logError"} <= categories, categories
    for status, category, message in slave.messages:
        assert not RUST_FORMS.search(message), message
        if category == "logCalls":
            assert not re.search(r"\b(true|false)\b", message), message
