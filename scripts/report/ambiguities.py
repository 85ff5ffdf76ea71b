"""The paper's ambiguities and how this project resolved each."""

import paper


def items(results):
    bench = results["bench"]
    k = bench["fitted_leakage_m3_per_s_per_pa"][bench["fit_convention"]]
    saving = {c: 1 - dp / fixed for c, (fixed, dp) in paper.TABLE4_CONSUMED.items()}
    p0 = f"{paper.BENCH_PRECHARGE_PRESSURE_PA / 1e6:g} MPa"
    p1 = f"{paper.BENCH_MIN_PRESSURE_PA / 1e6:g} MPa"
    v0 = f"{paper.BENCH_GAS_VOLUME_M3 * 1e3:g} L"
    eta = f"{paper.PUMP_EFFICIENCY:g}"
    q_bench = f"{paper.BENCH_DISPLACEMENT_M3_PER_REV * 1e3:g} L/rev"
    q_bench_max = f"{paper.BENCH_PUMP_MAX_DISPLACEMENT_M3_PER_REV * 1e3:g} L/rev"
    q_dp_max = f"{paper.DP_DISPLACEMENT_RANGE_M3_PER_REV[1] * 1e3:g} L/rev"
    q_vehicle = f"{paper.TABLE3_PUMP_MAX_DISPLACEMENT_M3_PER_REV * 1e3:g} L/rev"
    p_max = f"{paper.BENCH_MAX_PRESSURE_PA / 1e6:g} MPa"
    min_speed = results["vehicle"]["min_speed_mps"]
    pressures = " / ".join(f"{paper.TABLE2_SIMULATED_PRESSURE_PA[r] / 1e6:g}" for r in (360.0, 300.0))
    conditions = ", ".join(f"{r:.0f}" for r, _ in paper.BENCH_CONDITIONS)
    frictions = ", ".join(f"{f:.0f}" for _, f in paper.BENCH_CONDITIONS)
    return [
        ("Where the pump efficiency sits (eqs 2, 7, 9, 17)",
         "Eq. 2 multiplies the torque by eta for both directions, eq. 17 divides by it, eqs 7 and 9 put it in the "
         "numerator of a minimum displacement.",
         "Pumping absorbs p q / (2 pi eta) at the shaft, motoring delivers p q eta / (2 pi): the losses always "
         "cost energy (docs/model.md, \"Pump/motor\")."),
        ("Which gears the pump speed and torque see (eqs 2, 6, 17, 19)",
         "Eq. 2 has i0 ig but no coupler ratio, eq. 17 has i ig but no i0, eq. 19 has all three.",
         "w_p = (u/r) i0 ig i and the pump torque appears at the wheels times i i0 ig, everywhere."),
        (f"Which volume the accumulator's \"{v0}\" is (Table 1, eq. 3-4)",
         f"Table 1 gives an \"initial gas volume\" of {v0}; the text sets an \"initial pressure\" of {p0} and a "
         f"minimum working pressure of {p1}; eq. 4 needs V1, the volume at {p1}.",
         f"Both readings are run. Table 2's efficiencies follow from its pressures through eq. 4-5 only if {v0} is "
         f"the gas volume at the {p1} start (see the bench section); the leakage is fitted under that reading, and "
         f"the FMU's vehicle default keeps {v0} at the {p0} precharge (docs/model.md, \"Bench set-up\")."),
        ("\"Initial pressure\" (Section 4.1 and eq. 3)",
         f"The text calls {p0} the accumulator's initial pressure, but the bench starts at the {p1} minimum "
         "working pressure, and eq. 3 calls p0 the initial pressure.",
         f"{p0} is the precharge p0; every run starts at p_min = {p1} (accumulator.initialPressure)."),
        ("How Table 2's efficiency was computed",
         "The text says \"according to (12)\", a Riemann sum of p dV, while eq. 4-5 define the efficiency.",
         "Eq. 4-5, which reproduce the printed efficiencies from the printed pressures; the FMU's "
         "`accumulator.energy` is eq. 4 evaluated exactly, so the two measures coincide."),
        ("Why the simulated bench pressures are below a loss-free pump's",
         f"The paper names no loss beyond eta = {eta}, yet its simulated {pressures} MPa lie below what eta alone "
         "gives, and relatively more so at the lower speed.",
         f"A leakage Q_leak = k p while the pump is engaged, with k = {k:.4e} m3/(s Pa) fitted to both pressures "
         f"(within {bench['tolerance_pa'] / 1e6:.2f} MPa: {'yes' if bench['fit_within_tolerance'] else 'no'})."),
        ("What Table 2's \"final pressure\" is",
         "Not defined. With any pressure-driven loss the pressure peaks shortly before the flywheel stops and "
         "falls back a little as the pump's flow vanishes.",
         "The pressure at standstill (the FMU stops leaking when the pump stops turning); the peak is tabulated "
         "beside it."),
        ("What a higher final pressure means (Section 4.2)",
         "The paper reads the higher final accumulator pressure with DP as better energy recovery.",
         "The report shows the final pressure of each strategy and objective; energy still stored when a cycle "
         "ends has not been given back to the vehicle, so it is reported separately and not credited."),
        ("Whether the pump brakes the flywheel to standstill",
         "Not stated; Figs 8-9 end at standstill.",
         "The bench sets control.minSpeed = 0, so the pump brakes until the flywheel stops; the vehicle keeps "
         f"the FMU's default of {min_speed:g} m/s."),
        ("The bench's third condition",
         f"The text lists {conditions} rpm with {frictions} N m of friction; Table 2 has rows for the first two "
         "only.",
         "The case with friction is run and reported as a check of direction (lower pressure, lower efficiency)."),
        ("Table 1's layout",
         f"\"Maximum pressure {p_max}\" appears under the flywheel and a \"total efficiency\" under the "
         f"accumulator; the pump's maximum displacement is {q_bench_max} but the test uses {q_bench}.",
         f"{p_max} is the accumulator's maximum pressure; the accumulator's efficiency is not modelled (eq. 4 is "
         f"exact gas work); pump.maxDisplacement = {q_bench_max} with a {q_bench} command."),
        ("Table 3's layout and the vehicle pump",
         f"The {paper.BATTERY_VOLTAGE_V:g} V rated voltage and a total weight sit under \"Pump\"; the vehicle pump's "
         f"maximum displacement is {q_vehicle}, but the DP's options run to {q_dp_max}.",
         f"{paper.BATTERY_VOLTAGE_V:g} V is the battery's voltage; the vehicle pump has q_max = {q_dp_max} so that "
         "every DP option is feasible (docs/model.md, \"Parameters\")."),
        ("Constraint (3) of Section 3",
         "\"The displacement of the hydraulic pump is no greater than the rated speed of the pump.\"",
         "Read as eq. 18, 0 <= q <= q_max."),
        ("Eq. 8's road load",
         "G is called the acceleration of gravity in G f and G sin(alpha), where a weight is needed; the drag term "
         "takes the speed in km/h (21.15) while du/dt is in SI.",
         "G = m g; the drag term uses km/h, the inertia term m/s^2, as in the usual form of eq. 8."),
        ("The vehicle's unstated parameters",
         "Only the mass, the motor and pump efficiencies and the battery are given; r, i0, ig, f, Cd, A, delta, the "
         "rated pump speed are not.",
         "This project's values (docs/model.md, \"Parameters\"), chosen so that eqs 17-19 can all hold and the "
         "ratio choice matters; they are why the absolute energies differ from the paper's."),
        ("The DP's objective and reach (eqs 11-16)",
         "Eq. 12 sums p(k) dV (a right Riemann sum), with dV = q w i dt missing the 1/(2 pi) of a displacement per "
         "revolution; eq. 16 only ever fills the accumulator; the time step and state grid are not given.",
         "The exact integral of p dV, Q = q w_p / (2 pi); discharging on traction is an option; the cycle's 1 Hz "
         "samples as stages and a gas-volume grid (docs/model.md, \"Dynamic programming\")."),
        ("What Table 4 measures",
         "\"The amount of electricity consumed\" without a unit; the last column is headed \"growth rate\" but is a "
         f"saving; the UDDS saving is printed as {100 * paper.TABLE4_PRINTED_SAVING['udds']:g} %.",
         f"Computed from the printed values the savings are {100 * saving['jp1015']:.2f} % and "
         f"{100 * saving['udds']:.2f} %. The report gives kWh, Ah at {paper.BATTERY_VOLTAGE_V:g} V and the fraction "
         f"of the {paper.BATTERY_CAPACITY_AH:g} Ah capacity; "
         "see the vehicle section for which unit the paper's numbers fit."),
        ("\"PHEV\" in Table 4",
         "Table 4's columns are \"PHEV\" and \"PHEV with DP\" for an electric vehicle with a PHHS; no vehicle "
         "without PHHS is reported.",
         "PHEV = the EV with the PHHS and the fixed rule; the report adds the EV without PHHS as a baseline."),
        ("The EV's own regenerative braking",
         "ADVISOR's EV regenerates with its motor, but the paper does not say whether its baseline did, nor how "
         "the friction, electric and hydraulic braking were blended.",
         "The hydraulic brake acts first (the PHHS takes what it can, eq. 17); the electric motor regenerates the "
         "rest up to its torque limit; the friction brakes take what is left (see the battery model)."),
        ("Vehicle control",
         "ADVISOR is forward-facing (a driver model tracks the cycle, Section 4.2); the DP needs the demand per "
         "stage in advance.",
         "A backward model: the cycle is followed exactly and the demand of each stage between two samples of the "
         "cycle comes from eq. 8."),
    ]


def write(doc, results):
    doc.heading(1, "The paper's ambiguities and how this project resolved them")
    doc.table(
        ["topic", "what the paper says", "resolution"],
        [[topic, said, resolved] for topic, said, resolved in items(results)],
    )
