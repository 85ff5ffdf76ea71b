"""The report's introduction and its bench section (paper Section 4.1, Tables 1-2, Figs 8-9)."""

import platform
from pathlib import Path

import fmpy
import matplotlib
import numpy as np

import bench
import figures
import paper

PRESSURE_TOLERANCE_PA = 0.05e6
FIT_CONVENTION = "start"


def mpa(pressure_pa, digits=3):
    return f"{pressure_pa / 1e6:.{digits}f}"


def pct(fraction, digits=2):
    return f"{100.0 * fraction:.{digits}f} %"


def kj(energy_j, digits=2):
    value = round(energy_j / 1e3, digits)
    return f"{value + 0.0:.{digits}f}"  # + 0.0 turns a rounded -0 into 0


def display_path(path):
    """`path` relative to the working directory when it lies below it (the report names no home directories)."""
    absolute = Path(path).resolve()
    try:
        return str(absolute.relative_to(Path.cwd().resolve()))
    except ValueError:
        return absolute.name


def introduction(doc, fmu, quick):
    md = fmu.description
    doc.paragraph(
        "This report co-simulates the PHHS FMU (FMI 2.0 Co-Simulation) with fmpy and regenerates the "
        "results of the paper it implements: the flywheel bench of Section 4.1 (Tables 1-2, Figs 8-9) and "
        "the vehicle results of Section 4.2 (Table 4, Figs 3-5, 12-13). Every number below is computed by "
        "`scripts/report/make_report.py` in the run that wrote this page; the paper's own values are "
        "labelled *paper*. Where the FMU differs from the paper, the report says by how much and why."
    )
    doc.table(
        ["item", "value"],
        [
            ["FMU", f"`{display_path(fmu.path)}`"],
            ["model identifier", md.coSimulation.modelIdentifier],
            ["GUID", f"`{md.guid}`"],
            ["generation tool", md.generationTool or "-"],
            ["variant", "quick (CI: 10 ms bench step, short cycle segments)" if quick else "full"],
            ["importer", f"fmpy {fmpy.__version__}, matplotlib {matplotlib.__version__}, numpy {np.__version__}, "
                         f"Python {platform.python_version()}"],
        ],
        caption="Run",
    )


def setup_table(doc, study):
    k_start = study.fits["start"].leakage_m3_per_s_per_pa
    k_pre = study.fits["precharge"].leakage_m3_per_s_per_pa
    v1_pre = bench.gas_volume_at(paper.BENCH_MIN_PRESSURE_PA, "precharge")
    doc.table(
        ["quantity", "value", "source"],
        [
            ["flywheel inertia J", f"{paper.FLYWHEEL_INERTIA_KG_M2} kg m^2", "paper Table 1"],
            ["initial speeds, friction", ", ".join(f"{r:.0f} rpm / {f:.0f} N m" for r, f in paper.BENCH_CONDITIONS),
             "paper Section 4.1"],
            ["pump displacement", f"{paper.BENCH_DISPLACEMENT_M3_PER_REV * 1e3:.3f} L/rev (max "
                                  f"{paper.BENCH_PUMP_MAX_DISPLACEMENT_M3_PER_REV * 1e3:.3f})", "paper Section 4.1, Table 1"],
            ["pump rated speed", f"{paper.BENCH_PUMP_MAX_SPEED_RPM:.0f} rpm", "paper Table 1"],
            ["pump mechanical efficiency", f"{paper.PUMP_EFFICIENCY}", "paper Table 3"],
            ["start = minimum pressure p1", f"{mpa(paper.BENCH_MIN_PRESSURE_PA, 1)} MPa", "paper Section 4.1"],
            ["accumulator, convention *start*",
             f"p0 = {mpa(bench.CONVENTIONS['start'][0], 1)} MPa, V0 = {bench.CONVENTIONS['start'][1] * 1e3:.1f} L, "
             f"so V1 = {bench.gas_volume_at(paper.BENCH_MIN_PRESSURE_PA, 'start') * 1e3:.2f} L", "this project"],
            ["accumulator, convention *precharge*",
             f"p0 = {mpa(bench.CONVENTIONS['precharge'][0], 1)} MPa, V0 = "
             f"{bench.CONVENTIONS['precharge'][1] * 1e3:.1f} L, so V1 = {v1_pre * 1e3:.2f} L", "this project"],
            ["fitted pump.leakage, *start*", f"{k_start:.4e} m3/(s Pa) = {k_start * 6e10:.4f} L/(min MPa)",
             "fitted in this run"],
            ["fitted pump.leakage, *precharge*", f"{k_pre:.4e} m3/(s Pa) = {k_pre * 6e10:.4f} L/(min MPa)",
             "fitted in this run"],
            ["master step", f"{study.step_s * 1e3:g} ms, predictor-corrector, stop located in the last step",
             "this project"],
        ],
        caption="Bench set-up (FMU in control.mode = external, r = 1, i0 = ig = 1, coupler ratio 1, "
                "control.minSpeed = 0)",
    )


def results_table(doc, study, convention):
    rows = []
    for model in ("loss-free", "fitted"):
        for run in study.runs[(convention, model)]:
            key = run.rpm if run.friction_nm == 0.0 else None
            paper_p = mpa(paper.TABLE2_SIMULATED_PRESSURE_PA[key], 2) if key else "-"
            paper_eta = pct(paper.TABLE2_SIMULATED_EFFICIENCY[key]) if key else "-"
            paper_exp = (f"{mpa(paper.TABLE2_EXPERIMENT_PRESSURE_PA[key], 2)} / "
                         f"{pct(paper.TABLE2_EXPERIMENT_EFFICIENCY[key])}") if key else "-"
            rows.append([
                f"{model} (k = {run.leakage_m3_per_s_per_pa:.3e})",
                f"{run.rpm:.0f} rpm, {run.friction_nm:.0f} N m",
                mpa(run.final_pressure_pa),
                mpa(run.peak_pressure_pa),
                f"{run.stop_time_s:.3f}",
                pct(run.eq4_efficiency),
                pct(run.stored_efficiency),
                paper_p,
                paper_eta,
                paper_exp,
            ])
    doc.table(
        ["pump", "condition", "final p [MPa]", "peak p [MPa]", "stop time [s]", "eq. 4-5 efficiency", "stored / E_acc",
         "paper sim. p [MPa]", "paper sim. efficiency", "paper exp. p / efficiency"],
        rows,
        caption=f"Bench results, convention '{convention}' ({bench.CONVENTIONS[convention][2]}), beside paper Table 2",
    )


def table2_through_eq4(doc):
    rows = []
    for rpm in sorted(paper.TABLE2_SIMULATED_PRESSURE_PA, reverse=True):
        for label, pressures, efficiencies in (
            ("simulation", paper.TABLE2_SIMULATED_PRESSURE_PA, paper.TABLE2_SIMULATED_EFFICIENCY),
            ("experiment", paper.TABLE2_EXPERIMENT_PRESSURE_PA, paper.TABLE2_EXPERIMENT_EFFICIENCY),
        ):
            p = pressures[rpm]
            rows.append([
                f"{rpm:.0f} rpm, {label}",
                mpa(p, 2),
                pct(efficiencies[rpm]),
                pct(bench.eq4_efficiency(p, "start", rpm)),
                pct(bench.eq4_efficiency(p, "precharge", rpm)),
            ])
    doc.table(
        ["paper Table 2 row", "paper p [MPa]", "paper efficiency", "eq. 4-5, *start*", "eq. 4-5, *precharge*"],
        rows,
        caption="The paper's own final pressures read through eq. 4-5 under each convention",
    )
    return rows


def balance_table(doc, study, convention):
    rows = []
    for run in study.runs[(convention, "fitted")]:
        shaft = run.recovered_energy_j + run.losses_j
        mechanical = shaft * (1.0 - paper.PUMP_EFFICIENCY)
        leak = run.losses_j - mechanical
        rows.append([
            f"{run.rpm:.0f} rpm, {run.friction_nm:.0f} N m",
            kj(run.kinetic_energy_j),
            kj(run.stored_energy_j),
            kj(run.recovered_energy_j),
            kj(mechanical),
            kj(leak),
            kj(run.friction_energy_j),
        ])
    doc.table(
        ["condition", "E_acc = J w0^2/2", "accumulator.energy", "energy.recovered", "pump mechanical loss",
         "leakage loss", "friction brake"],
        rows,
        caption=f"Energy balance of the fitted model, convention '{convention}' [kJ]",
    )


def write(doc, study, out):
    doc.heading(1, "Bench test (paper Section 4.1, Tables 1-2, Figs 8-9)")
    v0 = f"{paper.BENCH_GAS_VOLUME_M3 * 1e3:g} L"
    p0 = f"{paper.BENCH_PRECHARGE_PRESSURE_PA / 1e6:g} MPa"
    p1 = f"{paper.BENCH_MIN_PRESSURE_PA / 1e6:g} MPa"
    doc.paragraph(
        "The FMU runs in `external` mode with the bench parameters; the report's master loop is the flywheel, "
        "J dw/dt = T_phhs - T_friction, with the pump torque read from `phhs.wheelTorque` and the flywheel "
        "speed fed back into `vehicle.speed` (r = 1, all ratios 1, so it is the pump speed in rad/s). The "
        f"torque demand is {bench.BRAKING_DEMAND_NM:g} N m, far beyond the pump, so the pump is displacement-limited "
        "and brakes with whatever torque the pressure gives, down to standstill. Two readings of Table 1's "
        f"\"initial gas volume {v0}\" are run side by side: *start* ({v0} is the gas volume at the {p1} start) and "
        f"*precharge* ({v0} at the {p0} precharge)."
    )
    setup_table(doc, study)

    fit = study.fits[FIT_CONVENTION]
    residuals = {rpm: fit.residual_pa(rpm) for rpm in sorted(paper.TABLE2_SIMULATED_PRESSURE_PA)}
    within = all(abs(r) <= PRESSURE_TOLERANCE_PA for r in residuals.values())
    loss_free = {r.rpm: r for r in study.runs[(FIT_CONVENTION, "loss-free")] if r.friction_nm == 0.0}

    doc.heading(2, "Final pressure, stop time and efficiency beside Table 2")
    for convention in ("start", "precharge"):
        results_table(doc, study, convention)
    doc.paragraph(
        f"*eq. 4-5 efficiency* is the paper's measure: eq. 4's E_reg at the final pressure, with p1 = {p1} and "
        "V1 the gas volume at p1 under the convention, over the flywheel's kinetic energy E_acc = J w0^2 / 2 "
        "(eq. 1 for a flywheel). *stored / E_acc* uses the FMU's own `accumulator.energy` output instead. The two "
        "agree to the last digit in every row because the FMU's stored energy is eq. 4 evaluated exactly on its "
        "state; they are shown side by side to make that check visible."
    )
    t2_rows = table2_through_eq4(doc)
    start_errors = [abs(bench.eq4_efficiency(paper.TABLE2_SIMULATED_PRESSURE_PA[r], "start", r)
                        - paper.TABLE2_SIMULATED_EFFICIENCY[r]) for r in paper.TABLE2_SIMULATED_PRESSURE_PA]
    pre_errors = [abs(bench.eq4_efficiency(paper.TABLE2_SIMULATED_PRESSURE_PA[r], "precharge", r)
                      - paper.TABLE2_SIMULATED_EFFICIENCY[r]) for r in paper.TABLE2_SIMULATED_PRESSURE_PA]
    doc.paragraph(
        f"Which convention did the paper use? Reading its own Table 2 pressures through eq. 4-5 reproduces its "
        f"efficiencies to within {100 * max(start_errors):.2f} percentage points under *start*, but misses by up "
        f"to {100 * max(pre_errors):.2f} points under *precharge*. So Table 2's efficiencies take the {v0} as the "
        f"gas volume at the {p1} start, and the leakage fit below uses that convention. Under *precharge* the "
        f"gas volume at {p1} is only {bench.gas_volume_at(paper.BENCH_MIN_PRESSURE_PA, 'precharge') * 1e3:.2f} "
        f"L, the accumulator is stiffer, and the same stored energy gives a higher pressure."
    )

    doc.heading(2, "Leakage fitted to Table 2's simulated pressures")
    doc.paragraph(
        f"The loss-free pump (eta = {paper.PUMP_EFFICIENCY}, no leakage) stores eta times the flywheel's energy "
        f"and ends at {mpa(loss_free[360.0].final_pressure_pa)} MPa (360 rpm) and "
        f"{mpa(loss_free[300.0].final_pressure_pa)} MPa (300 rpm) under *start*, above Table 2's "
        f"{mpa(paper.TABLE2_SIMULATED_PRESSURE_PA[360.0], 2)} and {mpa(paper.TABLE2_SIMULATED_PRESSURE_PA[300.0], 2)} "
        f"MPa (paper). The shortfall is relatively larger at 300 rpm "
        f"({pct(shortfall(loss_free, 300.0))} "
        f"of the loss-free pressure rise is missing) than at 360 rpm ({pct(shortfall(loss_free, 360.0))}): a loss "
        f"that grows relative to throughput at low speed, which is what a pressure-driven leakage Q_leak = k p does "
        f"(the FMU's `pump.leakage`, active while the pump is engaged). One coefficient k is fitted by least squares "
        f"to both simulated pressures (secant-linearised Gauss-Newton on FMU runs, {fit.evaluations} evaluations)."
    )
    doc.table(
        ["convention", "fitted k [m3/(s Pa)]", "k [L/(min MPa)]", "360 rpm p - paper [MPa]",
         "300 rpm p - paper [MPa]", f"within {mpa(PRESSURE_TOLERANCE_PA, 2)} MPa"],
        [[c, f"{f.leakage_m3_per_s_per_pa:.4e}", f"{f.leakage_m3_per_s_per_pa * 6e10:.4f}",
          f"{f.residual_pa(360.0) / 1e6:+.4f}", f"{f.residual_pa(300.0) / 1e6:+.4f}",
          "yes" if f.max_abs_residual_pa <= PRESSURE_TOLERANCE_PA else "no"]
         for c, f in study.fits.items()],
        caption="Leakage fit (0 N m friction cases of Table 2)",
    )
    fitted = {(r.rpm, r.friction_nm): r for r in study.runs[(FIT_CONVENTION, "fitted")]}
    friction_case = fitted[(300.0, 40.0)]
    free_case = fitted[(300.0, 0.0)]
    mean_leak_flow = fit.leakage_m3_per_s_per_pa * 0.5 * (paper.BENCH_MIN_PRESSURE_PA + free_case.final_pressure_pa)
    pump_flow = paper.BENCH_DISPLACEMENT_M3_PER_REV * 300.0 / 60.0
    doc.paragraph(
        f"With k = {fit.leakage_m3_per_s_per_pa:.4e} m3/(s Pa) (*start*), the FMU ends at "
        f"{mpa(fit.run(360.0).final_pressure_pa)} MPa from 360 rpm and {mpa(fit.run(300.0).final_pressure_pa)} MPa from "
        f"300 rpm, {'both within' if within else 'NOT both within'} {mpa(PRESSURE_TOLERANCE_PA, 2)} MPa of "
        f"Table 2 (largest deviation {fit.max_abs_residual_pa / 1e6:.4f} MPa). At 300 rpm the leak is about "
        f"{100 * mean_leak_flow / pump_flow:.1f} % of the pump's geometric flow at the initial speed, and "
        f"its share grows as the flywheel slows. Check with the third bench condition (300 rpm with 40 N m of "
        f"friction, no row in Table 2): the fitted model ends at {mpa(friction_case.final_pressure_pa)} MPa "
        f"(efficiency {pct(friction_case.eq4_efficiency)}) against {mpa(free_case.final_pressure_pa)} MPa "
        f"({pct(free_case.eq4_efficiency)}) without friction, and stops after {friction_case.stop_time_s:.2f} s "
        f"instead of {free_case.stop_time_s:.2f} s: lower pressure, lower efficiency and a shorter stop, the "
        f"direction the paper describes. The fitted model's efficiencies "
        f"({pct(fitted[(360.0, 0.0)].eq4_efficiency)}, {pct(fitted[(300.0, 0.0)].eq4_efficiency)}) sit beside the "
        f"paper's simulated {pct(paper.TABLE2_SIMULATED_EFFICIENCY[360.0])} and "
        f"{pct(paper.TABLE2_SIMULATED_EFFICIENCY[300.0])}. Near the end pressures 0.01 MPa is worth "
        f"{efficiency_per_pressure(360.0):.2f} points of eq. 4-5's efficiency at 360 rpm and "
        f"{efficiency_per_pressure(300.0):.2f} points at 300 rpm (the rise above {p1} is small and the efficiency "
        f"is nearly proportional to it), so the pressure deviations account for "
        + " and ".join(f"{100 * (fitted[(r, 0.0)].eq4_efficiency - bench.eq4_efficiency(paper.TABLE2_SIMULATED_PRESSURE_PA[r], FIT_CONVENTION, r)):+.2f}"
                       for r in (360.0, 300.0))
        + " points; the rest is the paper's rounding (eq. 4-5 on its own printed pressures gives "
        + " and ".join(pct(bench.eq4_efficiency(paper.TABLE2_SIMULATED_PRESSURE_PA[r], FIT_CONVENTION, r))
                       for r in (360.0, 300.0))
        + ")."
    )
    top = fitted[(360.0, 0.0)]
    doc.paragraph(
        f"With leakage the pressure peaks shortly before the stop ({mpa(top.peak_pressure_pa)} MPa from 360 rpm) "
        f"and falls back by {(top.peak_pressure_pa - top.final_pressure_pa) / 1e3:.1f} kPa to "
        f"{mpa(top.final_pressure_pa)} MPa at standstill, because the geometric flow vanishes with the speed "
        f"while the leak does not; the FMU stops leaking when the pump stops turning (the clutch opens at "
        f"`control.minSpeed`). Table 2 gives a *final* pressure, so the fit uses the pressure at standstill."
    )
    balance_table(doc, study, FIT_CONVENTION)
    if study.step_check:
        check = study.step_check
        doc.paragraph(
            f"Master-step check: the fitted 360 rpm case with a {check['coarse_step_s'] * 1e3:g} ms step instead of "
            f"{study.step_s * 1e3:g} ms moves the final pressure by {check['pressure_difference_pa']:+.3g} Pa and the "
            f"stop time by {check['stop_time_difference_s']:+.3g} s (this is why the quick CI variant may use "
            f"{check['coarse_step_s'] * 1e3:g} ms)."
        )

    paths = {}
    for convention in ("start", "precharge"):
        paths[f"fig8_{convention}"] = f"figures/fig08_flywheel_speed_{convention}.png"
        paths[f"fig9_{convention}"] = f"figures/fig09_pressure_{convention}.png"
        figures.bench_speed(study, convention, out / paths[f"fig8_{convention}"])
        figures.bench_pressure(study, convention, out / paths[f"fig9_{convention}"])
    paths["fit"] = "figures/bench_leakage_fit.png"
    figures.leakage_fit(fit, PRESSURE_TOLERANCE_PA, out / paths["fit"])
    doc.figure(paths["fig8_start"], "Flywheel speed, convention start: fitted leakage (solid) and loss-free (dashed)")
    doc.figure(paths["fig9_start"], "Accumulator pressure, convention start, with the paper's Table 2 pressures")
    doc.figure(paths["fig8_precharge"], "Flywheel speed, convention precharge")
    doc.figure(paths["fig9_precharge"], "Accumulator pressure, convention precharge")
    doc.figure(paths["fit"], "Final pressure against the leakage coefficient (FMU evaluations of the fit)")
    doc.paragraph(
        "The paper's Figs 8-9 also show the experiment, which starts about "
        f"{paper.BENCH_EXPERIMENT_DELAY_S} s late (paper) and ends lower (Table 2, paper: "
        + " and ".join(mpa(paper.TABLE2_EXPERIMENT_PRESSURE_PA[r], 2) for r in (360.0, 300.0))
        + " MPa); the "
        "FMU models neither the bench's delay nor its extra mechanical and pipe losses, so it is compared with the "
        "paper's simulation."
    )
    return bench_results(study, residuals, within, t2_rows, paths)


def efficiency_per_pressure(rpm, step_pa=0.01e6):
    """Percentage points of eq. 4-5 efficiency per `step_pa` at Table 2's simulated pressure (*start*)."""
    p = paper.TABLE2_SIMULATED_PRESSURE_PA[rpm]
    return 100.0 * (bench.eq4_efficiency(p + step_pa, FIT_CONVENTION, rpm) - bench.eq4_efficiency(p, FIT_CONVENTION, rpm))


def shortfall(loss_free, rpm):
    """Fraction of the loss-free pressure rise that Table 2's simulated pressure lacks."""
    rise = loss_free[rpm].final_pressure_pa - paper.BENCH_MIN_PRESSURE_PA
    target_rise = paper.TABLE2_SIMULATED_PRESSURE_PA[rpm] - paper.BENCH_MIN_PRESSURE_PA
    return 1.0 - target_rise / rise


def bench_results(study, residuals, within, t2_rows, paths):
    runs = {}
    for (convention, model), items in study.runs.items():
        for run in items:
            runs[f"{convention}/{model}/{run.rpm:.0f}rpm/{run.friction_nm:.0f}Nm"] = {
                "final_pressure_pa": run.final_pressure_pa,
                "peak_pressure_pa": run.peak_pressure_pa,
                "stop_time_s": run.stop_time_s,
                "eq4_efficiency": run.eq4_efficiency,
                "stored_efficiency": run.stored_efficiency,
                "stored_energy_j": run.stored_energy_j,
                "leakage_m3_per_s_per_pa": run.leakage_m3_per_s_per_pa,
                "steps": run.steps,
            }
    return {
        "step_s": study.step_s,
        "fitted_leakage_m3_per_s_per_pa": {c: f.leakage_m3_per_s_per_pa for c, f in study.fits.items()},
        "fit_convention": FIT_CONVENTION,
        "fit_residual_pa": {f"{rpm:.0f}": r for rpm, r in residuals.items()},
        "fit_within_tolerance": within,
        "tolerance_pa": PRESSURE_TOLERANCE_PA,
        "runs": runs,
        "step_check": study.step_check,
        "figures": paths,
    }


def reproduction(doc, quick, dp_json_paths):
    doc.heading(1, "How this report was produced")
    dp = (" It solved the DP first with `cargo xtask dp --cycle data/cycles/<cycle>.csv --objective <objective> "
          "--json ...` and read " + ", ".join(f"`{Path(p).name}`" for p in dp_json_paths) + "."
          if dp_json_paths else " No `cargo xtask dp` results were given, so the DP figures show the FMU's own "
          "decisions only.")
    doc.paragraph(
        "`cargo xtask report` builds `target/fmu/phhs.fmu` (as `cargo xtask fmu` does), solves the DP on both "
        "cycles, prepares the Python environment in `target/venv`, and runs `python scripts/report/make_report.py "
        f"--fmu target/fmu/phhs.fmu --out target/report{' --quick' if quick else ''} --dp-json ...`." + dp
        + " All numbers are also written to `results.json` beside this page. See `docs/report.md`."
    )
