"""The report's vehicle section (paper Section 4.2, Table 4, Figs 3-5, 12-13)."""

import json

import numpy as np

import battery
import figures
import paper
import vehicle
from fmpy.fmi1 import FMICallException

MPH_PER_MPS = 3600.0 / 1609.344


def pct(fraction, digits=1):
    return f"{100.0 * fraction:.{digits}f} %"


def cycle_statistics(time_s, speed_mps, stages):
    """Figures of a cycle that the paper's Section 4.2 comments on."""
    distance_m = float(np.sum(stages.speed_mps * stages.duration_s))
    braking = stages.torque_demand_nm < 0.0
    # A braking event is a maximal run of consecutive braking stages.
    starts = np.flatnonzero(braking & ~np.concatenate(([False], braking[:-1])))
    wheel_power = stages.torque_demand_nm * stages.speed_mps / vehicle.ROAD_LOAD["tire_radius_m"]
    braking_j = float(-np.sum(np.where(braking, wheel_power, 0.0) * stages.duration_s))
    decel = -np.diff(speed_mps) / np.diff(time_s)
    return {
        "duration_s": float(stages.start_s[-1] + stages.duration_s[-1] - stages.start_s[0]),
        "distance_km": distance_m / 1e3,
        "max_speed_mph": float(np.max(speed_mps) * MPH_PER_MPS),
        "braking_events": int(len(starts)),
        "braking_events_per_km": len(starts) / max(distance_m / 1e3, 1e-9),
        "braking_energy_kj": braking_j / 1e3,
        "braking_energy_kj_per_km": braking_j / 1e3 / max(distance_m / 1e3, 1e-9),
        "mean_braking_deceleration_mps2": float(np.mean(decel[decel > 0.0])) if np.any(decel > 0.0) else 0.0,
        "max_deceleration_mps2": float(np.max(decel)),
    }


def read_dp_solutions(paths):
    """`cargo xtask dp --json` results, keyed by cycle (the JSON's `cycle`, the CSV's stem), then objective."""
    solutions = {}
    for path in paths:
        data = json.loads(path.read_text())
        solutions.setdefault(data["cycle"], {})[data["objective"]] = data
    return solutions


def baked_solutions(solutions, predictions):
    """Per cycle, the solution for the objective the FMU's tables were baked with."""
    baked = {}
    for cycle, by_objective in solutions.items():
        objective = predictions.get(cycle, {}).get("objective")
        if objective in by_objective:
            baked[cycle] = by_objective[objective]
    return baked


def dp_schedule(solution):
    """The optimiser's decision per stage (the paper's Figs 4-5) from a `cargo xtask dp` result."""
    trajectory = solution["trajectory"]
    displacement = np.array([s["displacement_m3_per_rev"] for s in trajectory])
    return {
        "time_s": np.array([s["time_s"] for s in trajectory]),
        "engaged": displacement > 0.0,
        "displacement_m3_per_rev": displacement,
        "ratio": np.array([s["ratio"] for s in trajectory]),
    }


def stage_agreement(solution, stages):
    """Largest differences between the optimiser's stage inputs and the report's backward model."""
    trajectory = solution["trajectory"]
    count = min(len(trajectory), len(stages))
    speed = np.array([s["speed_mps"] for s in trajectory[:count]])
    torque = np.array([s["torque_demand_nm"] for s in trajectory[:count]])
    return {
        "stages_compared": count,
        "stages_dp": len(trajectory),
        "max_speed_difference_mps": float(np.max(np.abs(speed - stages.speed_mps[:count]))),
        "max_torque_difference_nm": float(np.max(np.abs(torque - stages.torque_demand_nm[:count]))),
    }


def read_predictions(root):
    """The DP's own predictions of the baked cycles (data/tables/predictions.json), if present."""
    path = root / "data" / "tables" / "predictions.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def try_run(fmu, stages, strategy):
    """A cycle run, or the FMU's refusal (a build without DP tables refuses dpSchedule)."""
    try:
        return vehicle.run_cycle(fmu, stages, strategy), None
    except FMICallException as err:
        return None, f"the FMU refused control.mode for `{strategy}` ({err})"


def simulate(fmu, root, stage_count):
    """Every cycle run of the report; `stage_count` limits each cycle to its first stages."""
    traces, runs, stats, full_stats, refusals = {}, {}, {}, {}, {}
    for cycle in vehicle.CYCLES:
        time_s, speed_mps = vehicle.read_cycle(root, cycle)
        stages = vehicle.backward_stages(time_s, speed_mps, cycle)
        full_stats[cycle] = cycle_statistics(time_s, speed_mps, stages)
        if stage_count is not None:
            stages = stages.head(stage_count)
            time_s, speed_mps = time_s[: stage_count + 1], speed_mps[: stage_count + 1]
        traces[cycle] = (time_s, speed_mps)
        stats[cycle] = cycle_statistics(time_s, speed_mps, stages)
        runs[cycle] = {}
        for strategy in vehicle.STRATEGIES:
            run, refusal = try_run(fmu, stages, strategy)
            if run is not None:
                runs[cycle][strategy] = run
            else:
                refusals[(cycle, strategy)] = refusal
    return traces, runs, stats, full_stats, refusals


def write(doc, fmu, root, out, stage_count, dp_json_paths):
    doc.heading(1, "Vehicle level (paper Section 4.2, Table 4, Figs 3-5, 12-13)")
    drive = battery.ElectricDrive()
    traces, runs, stats, full_stats, refusals = simulate(fmu, root, stage_count)
    solutions = read_dp_solutions(dp_json_paths)
    predictions = read_predictions(root)
    baked = baked_solutions(solutions, predictions)
    schedules = {cycle: dp_schedule(solution) for cycle, solution in baked.items()}

    setup_table(doc, fmu, drive)
    doc.paragraph(
        "The vehicle (docs/model.md, \"Parameters\") is "
        f"the paper's {paper.VEHICLE_MASS_KG:.0f} kg (Table 3) with the road load, radius "
        "and ratios this project chose, since the paper does not give them. A backward master turns each 1 s "
        "stage of the cycle into the FMU's inputs (mean speed, eq. 8 wheel torque demand) and steps the FMU once "
        "per stage. The strategies: " + "; ".join(f"*{vehicle.STRATEGY_TITLES[s]}*" for s in vehicle.STRATEGIES)
        + ". The fixed rule is the paper's: " + ", ".join(
            f"{paper.CYCLE_TITLES[c]} {q * 1e3:.3f} L/rev at ratio {i}" for c, (q, i) in paper.FIXED_RULE.items())
        + " (paper Section 4.2)."
    )
    if stage_count is not None:
        doc.paragraph(f"**Quick variant:** only the first {stage_count} s of each cycle are simulated, so the "
                      "vehicle numbers below are for that segment, not for the whole cycle.")
    for (cycle, strategy), refusal in refusals.items():
        doc.paragraph(f"**Not available:** {paper.CYCLE_TITLES[cycle]}, {vehicle.STRATEGY_TITLES[strategy]}: {refusal}.")

    paths = {"fig3": "figures/fig03_cycles.png"}
    figures.speed_traces(traces, out / paths["fig3"])
    doc.figure(paths["fig3"], "Drive cycles (cf. paper Fig. 3)")
    cycle_table(doc, stats)

    for number, cycle in ((4, "jp1015"), (5, "udds")):
        if "dp" in runs[cycle]:
            key = f"fig{number}"
            paths[key] = f"figures/fig{number:02d}_dp_{cycle}.png"
            figures.dp_schedule(runs[cycle]["dp"], schedules.get(cycle), out / paths[key])
            doc.figure(paths[key], f"DP displacement and coupler ratio, {paper.CYCLE_TITLES[cycle]} "
                                   f"(cf. paper Fig. {number})")
    for number, cycle in ((12, "jp1015"), (13, "udds")):
        key = f"fig{number}"
        paths[key] = f"figures/fig{number}_{cycle}.png"
        figures.vehicle_results(runs[cycle], out / paths[key])
        doc.figure(paths[key], f"{paper.CYCLE_TITLES[cycle]}: pressure, PHHS torque and energies "
                               f"(cf. paper Fig. {number})")

    doc.heading(2, "PHHS energies and the EV's electricity (like Table 4)")
    energy = energy_table(doc, runs)
    electricity = electricity_table(doc, runs, drive)
    no_regen = consumption(runs, battery.ElectricDrive(regen_torque_limit_nm=0.0))
    readings = unit_reading_table(doc, electricity, stats, full_stats)
    objectives = objective_table(doc, solutions, runs, drive, stage_count is None)
    discussion(doc, electricity, no_regen, energy, objectives, readings, drive, stats, full_stats,
               stage_count is None)
    checks = optimiser_checks(doc, runs, baked, predictions, stage_count is None, drive)
    return {"cycles": stats, "full_cycles": full_stats, "energies": energy, "electricity": electricity,
            "electricity_without_electric_regeneration": no_regen, "table4_unit_reading": readings,
            "optimiser_checks": checks, "dp_objectives": objectives,
            "baked_objective": {c: p.get("objective") for c, p in predictions.items() if isinstance(p, dict)},
            "regen_torque_limit_nm": drive.regen_torque_limit_nm, "min_speed_mps": fmu.start("control.minSpeed"),
            "figures": paths,
            "refused": {f"{c}/{s}": r for (c, s), r in refusals.items()},
            "stages": {c: len(runs[c][next(iter(runs[c]))].stages) for c in runs if runs[c]}}


PREDICTION_KEYS = {"fixed": "fixed", "dp": "schedule", "policy": "policy"}
OBJECTIVE_TITLES = {
    "recovered": "energy stored while braking (the paper's eqs 11-13)",
    "reused": "energy given back to the wheels (the default objective, baked)",
    "battery": "the EV's battery energy (beyond the paper)",
}


def objective_table(doc, solutions, runs, drive, whole_cycles):
    """The optimiser's open-loop optimum for each objective, against the fixed rule co-simulated here."""
    if not solutions:
        return {}
    doc.heading(2, "What the DP's objective changes")
    rows, data = [], {}
    for cycle in vehicle.CYCLES:
        fixed_run = runs.get(cycle, {}).get("fixed")
        fixed_battery_j = battery.battery_balance(fixed_run, drive).net_j if fixed_run and whole_cycles else None
        for objective, solution in solutions.get(cycle, {}).items():
            optimum = solution["optimum"]
            item = {"recovered_j": optimum["recovered_j"], "reused_j": optimum["reused_j"],
                    "battery_j": optimum["battery_j"], "ev_only_battery_j": optimum["ev_only_battery_j"],
                    "stored_at_end_j": optimum["stored_at_end_j"],
                    "final_pressure_pa": solution["trajectory"][-1]["end_pressure_pa"]}
            if fixed_battery_j:
                item["saving_vs_fixed"] = 1.0 - optimum["battery_j"] / fixed_battery_j
            item["saving_vs_ev"] = 1.0 - optimum["battery_j"] / optimum["ev_only_battery_j"]
            data[f"{cycle}/{objective}"] = item
            rows.append([
                paper.CYCLE_TITLES[cycle], OBJECTIVE_TITLES.get(objective, objective),
                f"{item['recovered_j'] / 1e3:.1f}", f"{item['reused_j'] / 1e3:.1f}",
                f"{item['battery_j'] / 3.6e6:.4f}",
                pct(item["saving_vs_fixed"]) if "saving_vs_fixed" in item else "-",
                pct(item["saving_vs_ev"]),
            ])
    doc.table(
        ["cycle", "DP maximises", "recovered [kJ]", "reused [kJ]", "battery [kWh]", "saving vs fixed rule",
         "saving vs EV without PHHS"],
        rows,
        caption="The optimiser's optimum per objective on the whole cycle (`cargo xtask dp --json`, open loop)",
    )
    best = {}
    for key, item in data.items():
        cycle, objective = key.split("/")
        if cycle not in best or item["battery_j"] < data[f"{cycle}/{best[cycle]}"]["battery_j"]:
            best[cycle] = objective
    if best:
        doc.paragraph(
            "The paper's objective fills the accumulator as much as it can; stored energy is worth something to the "
            "EV only once it is given back, and every joule the PHHS takes is one the motor could have regenerated. "
            "The least battery energy comes from optimising for "
            + ", ".join(f"`{o}` on {paper.CYCLE_TITLES[c]}" for c, o in best.items()) + "."
        )
    return data


def optimiser_checks(doc, runs, solutions, predictions, whole_cycles, drive):
    """The FMU co-simulation against the optimiser's own numbers: one model, two programs."""
    doc.heading(2, "The FMU against the optimiser's own prediction")
    checks = {"stage_inputs": {}, "totals": {}}
    rows = []
    for cycle, by_strategy in runs.items():
        stages = next(iter(by_strategy.values())).stages
        sources = []
        if cycle in predictions:
            sources.append(("data/tables/predictions.json", {"trajectory": [
                {"speed_mps": v, "torque_demand_nm": t}
                for v, t in zip(predictions[cycle]["speed_mps"], predictions[cycle]["torque_demand_nm"])]}))
        if cycle in solutions:
            sources.append(("cargo xtask dp --json", solutions[cycle]))
        for source, solution in sources:
            agreement = stage_agreement(solution, stages)
            checks["stage_inputs"][f"{cycle}/{source}"] = agreement
            rows.append([paper.CYCLE_TITLES[cycle], source, str(agreement["stages_compared"]),
                         f"{agreement['max_speed_difference_mps']:.2e}",
                         f"{agreement['max_torque_difference_nm']:.2e}"])
    if rows:
        doc.table(["cycle", "optimiser's stages from", "stages compared", "max speed difference [m/s]",
                   "max torque demand difference [N m]"], rows,
                  caption="The report's backward model (Python) against the optimiser's (Rust)")
    if not whole_cycles:
        doc.paragraph("The totals are compared with the optimiser's predictions only when whole cycles are "
                      "simulated (not in the quick variant).")
        return checks
    rows = []
    for cycle, by_strategy in runs.items():
        prediction = predictions.get(cycle)
        if not prediction:
            continue
        for strategy, key in PREDICTION_KEYS.items():
            run = by_strategy.get(strategy)
            if run is None or key not in prediction:
                continue
            predicted = prediction[key]
            measured = {
                "recovered_j": run.total("energy.recovered"),
                "reused_j": run.total("energy.reused"),
                "battery_j": battery.battery_balance(run, drive).net_j,
            }
            differences = {name: measured[name] / predicted[name] - 1.0 if predicted[name] else 0.0
                           for name in measured}
            checks["totals"][f"{cycle}/{strategy}"] = {"fmu": measured, "predicted": {n: predicted[n] for n in measured},
                                                      "relative_difference": differences}
            rows.append([paper.CYCLE_TITLES[cycle], vehicle.STRATEGY_TITLES[strategy],
                         *[f"{measured[n] / 1e3:.1f} / {predicted[n] / 1e3:.1f} ({differences[n]:+.1e})"
                           for n in ("recovered_j", "reused_j", "battery_j")]])
        if "none" in by_strategy and "ev_only_battery_j" in prediction.get("fixed", {}):
            measured = battery.battery_balance(by_strategy["none"], drive).net_j
            predicted = prediction["fixed"]["ev_only_battery_j"]
            checks["totals"][f"{cycle}/none"] = {"fmu": {"battery_j": measured}, "predicted": {"battery_j": predicted},
                                                "relative_difference": {"battery_j": measured / predicted - 1.0}}
            rows.append([paper.CYCLE_TITLES[cycle], vehicle.STRATEGY_TITLES["none"], "-", "-",
                         f"{measured / 1e3:.1f} / {predicted / 1e3:.1f} ({measured / predicted - 1.0:+.1e})"])
    if rows:
        doc.table(["cycle", "strategy", "recovered [kJ] FMU / predicted (rel. diff.)",
                   "reused [kJ] FMU / predicted (rel. diff.)", "battery [kJ] FMU / predicted (rel. diff.)"], rows,
                  caption="Whole-cycle totals: the FMU co-simulated here against data/tables/predictions.json "
                          "(the optimiser's run of the same rule on the same stages)")
    return checks


def setup_table(doc, fmu, drive):
    """The vehicle as the FMU's defaults and the master's road load define it."""
    for fmu_name, key in (("vehicle.mass", "mass_kg"), ("vehicle.tireRadius", "tire_radius_m")):
        if abs(fmu.start(fmu_name) - vehicle.ROAD_LOAD[key]) > 1e-12:
            raise ValueError(f"the FMU's {fmu_name} = {fmu.start(fmu_name)} differs from the road load's {key} = "
                             f"{vehicle.ROAD_LOAD[key]}; the master and the FMU must describe the same vehicle")
    road = vehicle.ROAD_LOAD
    s = fmu.start
    doc.table(
        ["quantity", "value", "source"],
        [
            ["mass m", f"{s('vehicle.mass'):.0f} kg", "paper Table 3; FMU default"],
            ["rolling resistance f, drag Cd A, rotating-mass factor delta",
             f"{road['rolling_resistance']}, {road['drag_coefficient']} x {road['frontal_area_m2']} m^2, "
             f"{road['rotating_mass_factor']}", "docs/model.md, \"Road load\" (report's road load)"],
            ["tyre radius r, ratios i0, ig", f"{s('vehicle.tireRadius')} m, {s('vehicle.transmissionRatio'):g}, "
                                            f"{s('vehicle.finalDriveRatio'):g}",
             "docs/model.md, \"Parameters\"; FMU defaults"],
            ["coupler ratios", f"{s('control.ratioLow'):g}, {s('control.ratioHigh'):g}", "paper Section 3"],
            ["pump q_max, rated speed, efficiency",
             f"{s('pump.maxDisplacement') * 1e3:.3f} L/rev, {s('pump.ratedSpeed') * 60 / (2 * np.pi):.0f} rpm, "
             f"{s('pump.efficiency')}", "docs/model.md, \"Parameters\"; FMU defaults"],
            ["accumulator p0, V0, p_min, p_max",
             f"{s('accumulator.prechargePressure') / 1e6:g} MPa, {s('accumulator.prechargeVolume') * 1e3:g} L, "
             f"{s('accumulator.minPressure') / 1e6:g} MPa, {s('accumulator.maxPressure') / 1e6:g} MPa",
             "docs/model.md, \"Parameters\"; FMU defaults"],
            ["clutch open at or below", f"{s('control.minSpeed'):g} m/s", "FMU default"],
            ["EV motor efficiency, regeneration limit",
             f"{drive.motor_efficiency}, {drive.regen_torque_limit_nm:.0f} N m at the wheels "
             f"(m g {battery.REGEN_BRAKING_STRENGTH} r)", "paper Table 3; optimiser's battery objective"],
            ["battery", f"{drive.capacity_ah:g} Ah at {drive.voltage_v:g} V", "paper Table 3"],
        ],
        caption="Vehicle set-up",
    )


def fixed_rule_remark(energy, cycles):
    """How well the fixed rule does on each cycle, which sets how much DP can add."""
    parts = []
    for c in cycles:
        item = energy.get(f"{c}/fixed")
        if item:
            parts.append(f"on {paper.CYCLE_TITLES[c]} it stores {pct(item['recovery_efficiency'])} of the braking "
                         f"energy and leaves {item['stored_at_end_kj']:.0f} kJ unused in the accumulator at the end")
    if not parts:
        return ""
    return "The paper's fixed rule is the reference: " + "; ".join(parts) + "."


def credited_change(item, strategy, baseline):
    """Relative change of consumption from `baseline` to `strategy`, crediting the energy stored at the end."""
    return item[strategy]["kwh_crediting_stored"] / item[baseline]["kwh_crediting_stored"] - 1.0


def compare_word(a, b, more="more", less="less"):
    return more if a > b else less


def discussion(doc, electricity, no_regen, energy, objectives, readings, drive, stats, full_stats, whole_cycles):
    doc.heading(2, "Why the vehicle numbers differ from the paper's")
    cycles = [c for c in vehicle.CYCLES if c in electricity]
    jp, udds = "jp1015", "udds"
    bullets = []
    if readings:
        single = len(set(readings.values())) == 1
        reading = next(iter(readings.values()))
        capacity_wh = paper.BATTERY_CAPACITY_AH * paper.BATTERY_VOLTAGE_V
        paper_wh_km = {c: paper.TABLE4_CONSUMED[c][0] * capacity_wh / full_stats[c]["distance_km"] for c in cycles}
        ours_wh_km = {c: electricity[c]["fixed"]["kwh"] * 1e3 / stats[c]["distance_km"]
                      for c in cycles if "fixed" in electricity[c]}
        bullets.append(
            "**Table 4's unit.** The paper gives none. Per km, its numbers come closest to this vehicle's consumption "
            f"when read as {'a ' + reading if single else 'different units on different cycles'} (table above): "
            + ", ".join(f"{paper_wh_km[c]:.0f} Wh/km on {paper.CYCLE_TITLES[c]}" for c in cycles)
            + f" for the paper's fixed-rule vehicle, against "
            + ", ".join(f"{ours_wh_km[c]:.0f} Wh/km" for c in ours_wh_km)
            + " here"
            + ("" if whole_cycles else " (for the simulated segment only)")
            + ". Read as kWh or Ah they would be a small fraction of the energy the road load alone needs. The "
            "paper gives only the mass of its vehicle; the road load, radius and ratios here are this project's "
            "(docs/model.md, \"Parameters\"), so the absolute consumption is not comparable, only the relative "
            "savings are."
        )
    if all("none" in electricity[c] for c in cycles):
        regen_share = {}
        for c in cycles:
            item = electricity[c]["none"]
            braking_kwh = item["regenerated_kwh"] / drive.motor_efficiency + item["friction_kwh"]
            regen_share[c] = 1.0 - item["friction_kwh"] / braking_kwh if braking_kwh > 0 else 0.0
        text = (
            "**The EV regenerates too.** Without the PHHS the electric motor already regenerates, of the braking "
            "energy, "
            + ", ".join(f"{pct(regen_share[c])} on {paper.CYCLE_TITLES[c]}" for c in cycles)
            + f" (the rest is above its {drive.regen_torque_limit_nm:.0f} N m limit). The PHHS brakes first, "
            f"and gives back through pump and motor (at best {paper.PUMP_EFFICIENCY}^2 = "
            f"{paper.PUMP_EFFICIENCY ** 2:.3f}) what the motor would have put in the battery and taken out again "
            f"({drive.motor_efficiency}^2 = {drive.motor_efficiency ** 2:.3f}); energy still in the accumulator at "
            "the end is not credited. So the PHHS with the fixed rule changes the EV's consumption by "
            + ", ".join(f"{-electricity[c]['saving_fixed_vs_none'] * 100:+.1f} % on {paper.CYCLE_TITLES[c]}"
                        for c in cycles if "saving_fixed_vs_none" in electricity[c])
            + "; it pays where braking is harder than the motor can regenerate. Crediting the energy left in the "
            f"accumulator at the end (at {paper.PUMP_EFFICIENCY} / {drive.motor_efficiency} of its value) the "
            "changes would be "
            + ", ".join(f"{credited_change(electricity[c], 'fixed', 'none') * 100:+.1f} %" for c in cycles)
            + ". Without electric regeneration the "
            "changes would be "
            + ", ".join(f"{-no_regen[c]['saving_fixed_vs_none'] * 100:+.1f} %" for c in cycles
                        if "saving_fixed_vs_none" in no_regen[c])
            + (", and DP against the fixed rule "
               + ", ".join(f"{-no_regen[c]['saving_dp_vs_fixed'] * 100:+.1f} %" for c in cycles
                           if "saving_dp_vs_fixed" in no_regen[c])
               if any("saving_dp_vs_fixed" in no_regen[c] for c in cycles) else "")
            + ". The paper does not say how its ADVISOR EV blended electric and hydraulic braking."
        )
        bullets.append(text)
    if all("saving_dp_vs_fixed" in electricity[c] for c in cycles) and set(cycles) == {jp, udds}:
        ours = {c: electricity[c]["saving_dp_vs_fixed"] for c in cycles}
        theirs = {c: 1 - paper.TABLE4_CONSUMED[c][1] / paper.TABLE4_CONSUMED[c][0] for c in cycles}
        same_order = (ours[udds] > ours[jp]) == (theirs[udds] > theirs[jp])
        bullets.append(
            "**DP against the fixed rule.** DP saves "
            + ", ".join(f"{pct(ours[c])} on {paper.CYCLE_TITLES[c]}" for c in cycles)
            + " here, against the paper's "
            + ", ".join(f"{pct(theirs[c], 2)}" for c in cycles)
            + f" (computed from its Table 4). The saving is {compare_word(ours[udds], ours[jp], 'larger', 'smaller')} "
            f"on UDDS than on 10-15, {'as' if same_order else 'unlike'} in the paper. "
            + fixed_rule_remark(energy, cycles)
            + " The baked DP maximises the energy given back to the wheels (the default objective, "
            "docs/model.md, \"Dynamic programming\") and "
            "may discharge on traction; the paper's DP maximises the energy stored while braking (eqs 11-16)"
            + (", and with that objective the optimiser's optimum here saves "
               + ", ".join(f"{pct(objectives[f'{c}/recovered']['saving_vs_fixed'])} on {paper.CYCLE_TITLES[c]}"
                           for c in cycles)
               + " against the fixed rule"
               if all("saving_vs_fixed" in objectives.get(f"{c}/recovered", {}) for c in cycles) else "")
            + ". The vehicles differ too (see the first point), so only the direction is comparable."
        )
    ends = {c: {o: objectives[f"{c}/{o}"] for o in ("recovered", "reused", "battery") if f"{c}/{o}" in objectives}
            for c in cycles}
    if all(len(e) == 3 for e in ends.values()) and ends:
        bullets.append(
            "**The final pressure.** The paper reads the higher final pressure with DP as better recovery "
            "(Section 4.2, Figs 12-13). With the paper's objective the optimiser here also ends high: "
            + ", ".join(f"{e['recovered']['final_pressure_pa'] / 1e6:.1f} MPa with {e['recovered']['stored_at_end_j'] / 1e3:.0f} "
                        f"kJ left on {paper.CYCLE_TITLES[c]}" for c, e in ends.items())
            + ". The objectives that value the energy given back end at "
            + ", ".join(f"{e['reused']['final_pressure_pa'] / 1e6:.1f} MPa ({paper.CYCLE_TITLES[c]}, reused) and "
                        f"{e['battery']['final_pressure_pa'] / 1e6:.1f} MPa (battery)" for c, e in ends.items())
            + ": energy left in the accumulator when the cycle ends is energy the vehicle never got back."
        )
    if set(full_stats) == {jp, udds}:
        f_jp, f_udds = full_stats[jp], full_stats[udds]
        bullets.append(
            "**The paper's remarks on the cycles.** Maximum speeds "
            + ", ".join(f"{full_stats[c]['max_speed_mph']:.1f} mph ({paper.CYCLE_TITLES[c]})" for c in (jp, udds))
            + f" against the paper's {paper.MAX_SPEED_MPH[jp]:.0f} and {paper.MAX_SPEED_MPH[udds]:.0f} mph. Braking "
            f"is {compare_word(f_jp['braking_events_per_km'], f_udds['braking_events_per_km'], 'more', 'less')} "
            f"frequent on 10-15 ({f_jp['braking_events_per_km']:.2f} against {f_udds['braking_events_per_km']:.2f} "
            f"events per km) and {compare_word(f_jp['mean_braking_deceleration_mps2'], f_udds['mean_braking_deceleration_mps2'], 'harder', 'gentler')} "
            f"on average ({f_jp['mean_braking_deceleration_mps2']:.2f} against "
            f"{f_udds['mean_braking_deceleration_mps2']:.2f} m/s^2; peak {f_jp['max_deceleration_mps2']:.2f} against "
            f"{f_udds['max_deceleration_mps2']:.2f} m/s^2), the paper says lower frequency and smaller strength on 10-15."
        )
    doc.bullets(bullets)


def cycle_table(doc, stats):
    rows = []
    for cycle, s in stats.items():
        rows.append([
            paper.CYCLE_TITLES[cycle],
            f"{s['duration_s']:.0f}",
            f"{s['distance_km']:.3f}",
            f"{s['max_speed_mph']:.1f} ({paper.MAX_SPEED_MPH[cycle]:.0f})",
            f"{s['braking_events']} ({s['braking_events_per_km']:.2f}/km)",
            f"{s['braking_energy_kj']:.0f} ({s['braking_energy_kj_per_km']:.0f}/km)",
            f"{s['mean_braking_deceleration_mps2']:.2f} / {s['max_deceleration_mps2']:.2f}",
        ])
    doc.table(
        ["cycle", "duration [s]", "distance [km]", "max speed [mph] (paper)", "braking events",
         "braking energy at wheels [kJ]", "mean / max deceleration [m/s^2]"],
        rows,
        caption="The cycles as simulated (braking energy from the road-load model of docs/model.md, \"Road load\")",
    )


def energy_table(doc, runs):
    rows, data = [], {}
    for cycle, by_strategy in runs.items():
        for strategy in ("fixed", "dp", "policy"):
            run = by_strategy.get(strategy)
            if run is None:
                continue
            braking = run.total("energy.braking")
            recovered = run.total("energy.recovered")
            reused = run.total("energy.reused")
            item = {
                "braking_kj": braking / 1e3,
                "recovered_kj": recovered / 1e3,
                "reused_kj": reused / 1e3,
                "friction_kj": run.total("energy.friction") / 1e3,
                "stored_at_end_kj": run.total("accumulator.energy") / 1e3,
                "final_pressure_mpa": run.total("accumulator.pressure") / 1e6,
                "recovery_efficiency": recovered / braking if braking > 0 else 0.0,
            }
            data[f"{cycle}/{strategy}"] = item
            rows.append([
                paper.CYCLE_TITLES[cycle],
                vehicle.STRATEGY_TITLES[strategy],
                f"{item['braking_kj']:.1f}",
                f"{item['recovered_kj']:.1f}",
                pct(item["recovery_efficiency"]),
                f"{item['reused_kj']:.1f}",
                f"{item['friction_kj']:.1f}",
                f"{item['stored_at_end_kj']:.1f}",
                f"{item['final_pressure_mpa']:.2f}",
            ])
    doc.table(
        ["cycle", "strategy", "braking [kJ]", "recovered [kJ]", "recovered / braking", "reused [kJ]",
         "friction [kJ]", "stored at end [kJ]", "final p [MPa]"],
        rows,
        caption="PHHS energies over the cycle (FMU outputs)",
    )
    return data


def consumption(runs, drive):
    """Battery energy per cycle and strategy, with the savings between strategies."""
    data = {}
    for cycle, by_strategy in runs.items():
        balances = {s: battery.battery_balance(r, drive) for s, r in by_strategy.items()}
        item = {}
        for s, balance in balances.items():
            ah = battery.ampere_hours(balance.net_j, drive)
            stored_j = by_strategy[s].total("accumulator.energy")
            # What the energy left in the accumulator would save the battery if it were reused.
            stored_value_j = stored_j * paper.PUMP_EFFICIENCY / drive.motor_efficiency
            item[s] = {"kwh": balance.net_j / 3.6e6, "ah": ah, "fraction_of_capacity": ah / drive.capacity_ah,
                       "drawn_kwh": balance.drawn_j / 3.6e6, "regenerated_kwh": balance.regenerated_j / 3.6e6,
                       "friction_kwh": balance.friction_j / 3.6e6, "stored_at_end_kwh": stored_j / 3.6e6,
                       "kwh_crediting_stored": (balance.net_j - stored_value_j) / 3.6e6}
        for better, worse in (("dp", "fixed"), ("fixed", "none"), ("dp", "none"), ("policy", "fixed"),
                              ("policy", "none")):
            if better in balances and worse in balances:
                item[f"saving_{better}_vs_{worse}"] = 1.0 - balances[better].net_j / balances[worse].net_j
        data[cycle] = item
    return data


def electricity_table(doc, runs, drive):
    data = consumption(runs, drive)
    rows = []
    for cycle, item in data.items():
        paper_fixed, paper_dp = paper.TABLE4_CONSUMED[cycle]
        cells = []
        for s in vehicle.STRATEGIES:
            if s in item:
                cells.append(f"{item[s]['kwh']:.3f} kWh / {item[s]['ah']:.2f} Ah / "
                             f"{item[s]['fraction_of_capacity']:.3f}")
            else:
                cells.append("-")
        rows.append([
            paper.CYCLE_TITLES[cycle], *cells,
            pct(item["saving_fixed_vs_none"]) if "saving_fixed_vs_none" in item else "-",
            pct(item["saving_dp_vs_fixed"]) if "saving_dp_vs_fixed" in item else "-",
            f"{paper_fixed} -> {paper_dp}: {pct(1 - paper_dp / paper_fixed, 2)} "
            f"(printed {pct(paper.TABLE4_PRINTED_SAVING[cycle])})",
        ])
    doc.table(
        ["cycle", *[vehicle.STRATEGY_TITLES[s] for s in vehicle.STRATEGIES], "saving, fixed vs no PHHS",
         "saving, DP vs fixed", "paper Table 4 (fixed -> DP: saving)"],
        rows,
        caption=f"Electricity consumed (kWh / Ah at {drive.voltage_v:.0f} V / fraction of the "
                f"{drive.capacity_ah:.0f} Ah capacity), like paper Table 4",
    )
    flow_rows = []
    for cycle, item in data.items():
        for s in vehicle.STRATEGIES:
            if s in item:
                flow_rows.append([paper.CYCLE_TITLES[cycle], vehicle.STRATEGY_TITLES[s],
                                  f"{item[s]['drawn_kwh']:.3f}", f"{item[s]['regenerated_kwh']:.3f}",
                                  f"{item[s]['kwh']:.3f}", f"{item[s]['friction_kwh']:.3f}"])
    doc.table(
        ["cycle", "strategy", "drawn for traction", "returned by regeneration", "net", "left to friction brakes"],
        flow_rows,
        caption="Battery energy flows [kWh]",
    )
    return data


UNIT_READINGS = {
    # reading of Table 4's numbers -> Wh per unit
    "fraction of the 12 Ah capacity": paper.BATTERY_CAPACITY_AH * paper.BATTERY_VOLTAGE_V,
    "kWh": 1000.0,
    "Ah at 197 V": paper.BATTERY_VOLTAGE_V,
}


def unit_reading_table(doc, data, stats, full_cycles):
    """Which unit makes the paper's Table 4 numbers a plausible consumption for this vehicle."""
    rows, best = [], {}
    for cycle, item in data.items():
        if "fixed" not in item:
            continue
        ours_wh_per_km = item["fixed"]["kwh"] * 1e3 / stats[cycle]["distance_km"]
        paper_fixed = paper.TABLE4_CONSUMED[cycle][0]
        ratios = {}
        for reading, wh_per_unit in UNIT_READINGS.items():
            paper_wh_per_km = paper_fixed * wh_per_unit / full_cycles[cycle]["distance_km"]
            ratios[reading] = paper_wh_per_km / ours_wh_per_km
        best[cycle] = min(ratios, key=lambda r: abs(np.log(ratios[r])))
        rows.append([
            paper.CYCLE_TITLES[cycle], f"{ours_wh_per_km:.1f}",
            *[f"{paper_fixed * UNIT_READINGS[r] / full_cycles[cycle]['distance_km']:.1f} (x{ratios[r]:.2f})"
              for r in UNIT_READINGS],
        ])
    doc.table(
        ["cycle", "this EV + PHHS, fixed rule [Wh/km]",
         *[f"paper {paper.TABLE4_CONSUMED['jp1015'][0]}/{paper.TABLE4_CONSUMED['udds'][0]} read as {r} [Wh/km] "
           f"(ratio to ours)" for r in UNIT_READINGS]],
        rows,
        caption="Reading Table 4's unit: the paper's fixed-rule values per km of the full cycle under each reading",
    )
    return best
