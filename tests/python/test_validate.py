"""fmpy's validator and the interface of docs/model.md, "Interface"."""

from fmpy.validation import validate_fmu

INPUTS = ["vehicle.speed", "vehicle.torqueDemand", "control.displacementCommand", "control.ratioCommand"]
OUTPUTS = [
    "phhs.wheelTorque",
    "brake.frictionTorque",
    "motor.torqueDemand",
    "accumulator.pressure",
    "accumulator.gasVolume",
    "accumulator.energy",
    "accumulator.stateOfCharge",
    "pump.displacement",
    "pump.speed",
    "pump.flow",
    "coupler.ratio",
    "clutch.engaged",
    "phhs.mode",
    "energy.braking",
    "energy.recovered",
    "energy.reused",
    "energy.friction",
    "energy.recoveryEfficiency",
]
PARAMETERS = [
    "control.mode",
    "control.cycle",
    "control.fixedDisplacement",
    "control.fixedRatio",
    "control.ratioLow",
    "control.ratioHigh",
    "control.minSpeed",
    "vehicle.mass",
    "vehicle.tireRadius",
    "vehicle.transmissionRatio",
    "vehicle.finalDriveRatio",
    "pump.maxDisplacement",
    "pump.ratedSpeed",
    "pump.efficiency",
    "pump.leakage",
    "accumulator.prechargePressure",
    "accumulator.prechargeVolume",
    "accumulator.minPressure",
    "accumulator.maxPressure",
    "accumulator.polytropicExponent",
    "accumulator.initialPressure",
]


def test_validate_fmu_reports_no_problems(fmu_path):
    assert validate_fmu(fmu_path) == []


def test_interface_has_the_contract_names_with_their_causality(model_description):
    md = model_description
    assert md.fmiVersion == "2.0"
    assert md.variableNamingConvention == "structured"
    cs = md.coSimulation
    assert cs is not None and cs.modelIdentifier == "phhs"
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize
    causality = {v.name: v.causality for v in md.modelVariables}
    for names, expected in ((INPUTS, "input"), (OUTPUTS, "output"), (PARAMETERS, "parameter")):
        for name in names:
            assert causality.get(name) == expected, name
    types = {v.name: v.type for v in md.modelVariables}
    assert types["clutch.engaged"] == "Boolean"
    assert types["phhs.mode"] == "Integer"
    assert types["control.mode"] == "Enumeration"
    assert all(v.description for v in md.modelVariables)
