"""The quick variant of the report (`make_report.py --quick`), as CI runs it.

It co-simulates the bench in full (10 ms master step) and a short segment of
each drive cycle, then checks that every figure is written and referenced, and
that the bench numbers are within their tolerances.
"""

import json
import os
import pathlib
import subprocess
import sys

import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
MAKE_REPORT = REPO_ROOT / "scripts" / "report" / "make_report.py"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

sys.path.insert(0, str(MAKE_REPORT.parent))
import bench  # noqa: E402
import paper  # noqa: E402


@pytest.fixture(scope="module")
def quick_report(fmu_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    completed = subprocess.run(
        [sys.executable, str(MAKE_REPORT), "--fmu", fmu_path, "--out", str(out), "--quick"],
        capture_output=True,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg", "PYTHONDONTWRITEBYTECODE": "1"},
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return out, json.loads((out / "results.json").read_text())


def all_figures(results):
    return list(results["bench"]["figures"].values()) + list(results["vehicle"]["figures"].values())


def test_every_figure_is_a_png_referenced_by_both_pages(quick_report):
    out, results = quick_report
    markdown = (out / "index.md").read_text()
    page = (out / "index.html").read_text()
    figures = all_figures(results)
    expected = {"fig3", "fig4", "fig5", "fig12", "fig13", "fig8_start", "fig9_start", "fig8_precharge",
                "fig9_precharge", "fit"}
    named = set(results["bench"]["figures"]) | set(results["vehicle"]["figures"])
    assert expected <= named, sorted(expected - named)
    for relative in figures:
        path = out / relative
        assert path.is_file(), relative
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE), relative
        assert len(data) > 10_000, f"{relative} is suspiciously small ({len(data)} bytes)"
        assert f"]({relative})" in markdown, relative
        assert f'src="{relative}"' in page, relative


def test_fitted_leakage_reproduces_table2_pressures(quick_report):
    _, results = quick_report
    bench_results = results["bench"]
    assert bench_results["fit_convention"] == "start"
    assert bench_results["fitted_leakage_m3_per_s_per_pa"]["start"] > 0.0
    for rpm in ("360", "300"):
        assert abs(bench_results["fit_residual_pa"][rpm]) <= 0.05e6, bench_results["fit_residual_pa"]
    assert bench_results["fit_within_tolerance"] is True


def test_loss_free_pump_stores_eta_times_the_flywheel_energy(quick_report):
    _, results = quick_report
    for rpm in ("360", "300"):
        for convention in ("start", "precharge"):
            run = results["bench"]["runs"][f"{convention}/loss-free/{rpm}rpm/0Nm"]
            assert run["stored_efficiency"] == pytest.approx(paper.PUMP_EFFICIENCY, abs=2e-4), (convention, rpm)


def test_paper_efficiency_and_stored_energy_agree(quick_report):
    _, results = quick_report
    for key, run in results["bench"]["runs"].items():
        assert run["eq4_efficiency"] == pytest.approx(run["stored_efficiency"], rel=1e-6), key


def test_friction_lowers_pressure_and_efficiency(quick_report):
    _, results = quick_report
    runs = results["bench"]["runs"]
    free, braked = runs["start/fitted/300rpm/0Nm"], runs["start/fitted/300rpm/40Nm"]
    assert braked["final_pressure_pa"] < free["final_pressure_pa"]
    assert braked["eq4_efficiency"] < free["eq4_efficiency"]
    assert braked["stop_time_s"] < free["stop_time_s"]


def test_table2_efficiencies_follow_from_the_start_convention():
    for rpm, pressure in paper.TABLE2_SIMULATED_PRESSURE_PA.items():
        eta = bench.eq4_efficiency(pressure, "start", rpm)
        assert eta == pytest.approx(paper.TABLE2_SIMULATED_EFFICIENCY[rpm], abs=2e-3)
        assert abs(bench.eq4_efficiency(pressure, "precharge", rpm) - paper.TABLE2_SIMULATED_EFFICIENCY[rpm]) > 0.03


def test_electricity_table_covers_every_strategy(quick_report):
    _, results = quick_report
    assert results["vehicle"]["refused"] == {}
    electricity = results["vehicle"]["electricity"]
    for cycle in ("jp1015", "udds"):
        for strategy in ("none", "fixed", "dp", "policy"):
            assert electricity[cycle][strategy]["kwh"] > 0.0, (cycle, strategy)
        none, fixed = electricity[cycle]["none"], electricity[cycle]["fixed"]
        assert fixed["ah"] == pytest.approx(fixed["kwh"] * 1e3 / paper.BATTERY_VOLTAGE_V)


def test_report_backward_model_is_the_optimisers(quick_report):
    _, results = quick_report
    agreement = results["vehicle"]["optimiser_checks"]["stage_inputs"]
    for cycle in ("jp1015", "udds"):
        check = agreement[f"{cycle}/data/tables/predictions.json"]
        assert check["stages_compared"] == results["vehicle"]["stages"][cycle]
        assert check["max_speed_difference_mps"] < 1e-9
        assert check["max_torque_difference_nm"] < 1e-6
