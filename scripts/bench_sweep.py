"""Benchmark of the design sweeps (scripts/sweep): points per second run serially in this
process against a Dask LocalCluster, in one run, and what one point costs.

    target/venv/bin/python scripts/bench_sweep.py [--fmu target/fmu/phhs.fmu] [--workers 2]
        [--pumps 6] [--volumes 5] [--repeat 2] [--dp-solve-s 0.25]

The sweep: pumps x volumes designs (pump.maxDisplacement x accumulator.prechargeVolume) x
UDDS and 10-15 x fixed, dpSchedule and dpPolicy. Each round runs every point serially
(the same `LoadedFmu.run` the workers call, no Dask) and then on a LocalCluster of
--workers processes started beforehand; the best round of each counts. The cluster's
start-up is reported apart. Per point: the DP solve (the wall time of
fmi2ExitInitializationMode), the co-simulation (the 1 s steps) and the rest, in the task
and around it (Dask). The extrapolation to 10^5 points on N workers assumes the measured
per-point cost and perfect scaling, and once with a DP solve of --dp-solve-s per
dpSchedule point (the in-FMU solve's target for UDDS).
"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import numpy as np  # noqa: E402
import psutil  # noqa: E402

from sweep import cluster, plan, simulate, spec  # noqa: E402

SPEC = """
routes = ["udds", "jp1015"]
modes = ["fixed", "dpSchedule", "dpPolicy"]
[grid]
"pump.maxDisplacement" = {pumps}
"accumulator.prechargeVolume" = {volumes}
"""
POINTS_AT_SCALE = 100_000


def arguments():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fmu", type=Path, default=ROOT / "target" / "fmu" / "phhs.fmu")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--pumps", type=int, default=6)
    p.add_argument("--volumes", type=int, default=5)
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--dp-solve-s", type=float, default=0.25)
    p.add_argument("--points-per-task", type=int, help="default: the sweep's own choice")
    return p.parse_args()


def cpu_s(pids):
    """User + system CPU time of these processes so far."""
    return sum(sum(psutil.Process(pid).cpu_times()[:2]) for pid in pids)


def run_serial(fmu, checked):
    rows = []
    cpu = cpu_s([os.getpid()])
    start = time.perf_counter()
    for point in checked.points:
        rows.append(fmu.run(point, checked.route(point)))
    return time.perf_counter() - start, cpu_s([os.getpid()]) - cpu, rows


def run_cluster(client, checked, points_per_task, pids):
    """Wall time, CPU time of this process (client and scheduler) and the workers, rows."""
    rows = []

    def failed(point, message):
        raise RuntimeError(f"{point}: {message}")

    cpu = cpu_s(pids)
    start = time.perf_counter()
    cluster.run(client, checked, checked.points, rows.append, failed, points_per_task)
    return time.perf_counter() - start, cpu_s(pids) - cpu, rows


def costs(rows):
    return tuple(np.array([row[name] for row in rows]) for name in ("dp_solve_s", "simulation_s", "wall_s", "cpu_s"))


def main():
    args = arguments()
    pumps = np.linspace(3.0e-5, 6.0e-5, args.pumps).tolist()
    volumes = np.linspace(0.015, 0.035, args.volumes).tolist()
    with tempfile.TemporaryDirectory(prefix="phhs-sweep-bench-") as directory:
        spec_path = Path(directory) / "bench.toml"
        spec_path.write_text(SPEC.format(pumps=pumps, volumes=volumes))
        fmu = simulate.LoadedFmu(args.fmu)
        checked = plan.make(spec.load(spec_path, args.fmu), fmu, progress=False)
        points = len(checked.points)
        print(f"sweep: {len(checked.designs)} designs x 2 routes x 3 modes = {points} points; {os.cpu_count()} cores")
        start = time.perf_counter()
        with cluster.client_for(workers=args.workers, dashboard_address="127.0.0.1:0", log=lambda _: None) as client:
            client.wait_for_workers(args.workers)
            startup_s = time.perf_counter() - start
            pids = [os.getpid(), *client.run(os.getpid).values()]
            tasks = cluster.chunks(checked, checked.points, args.workers, args.points_per_task)
            print(f"{len(tasks)} Dask tasks of {min(map(len, tasks))} to {max(map(len, tasks))} points")
            serial, distributed = [], []
            for round_number in range(1, args.repeat + 1):
                serial.append(run_serial(fmu, checked))
                distributed.append(run_cluster(client, checked, args.points_per_task, pids))
                print(
                    f"round {round_number}: serial {points / serial[-1][0]:6.1f} points/s, "
                    f"LocalCluster({args.workers}) {points / distributed[-1][0]:6.1f} points/s"
                )
        fmu.close()
    serial_s, serial_cpu_s, serial_rows = min(serial, key=lambda run: run[0])
    cluster_s, cluster_cpu_s, cluster_rows = min(distributed, key=lambda run: run[0])
    serial_rate, cluster_rate = points / serial_s, points / cluster_s
    print(f"\nLocalCluster start-up ({args.workers} workers): {startup_s:.2f} s (not in the rates)")
    print(f"serial:                  {serial_rate:7.1f} points/s ({serial_s:.2f} s)")
    print(f"LocalCluster({args.workers} workers): {cluster_rate:7.1f} points/s ({cluster_s:.2f} s)")
    print(f"ratio:                   {cluster_rate / serial_rate:7.2f} x (aim: >= 1.7 on 2 cores)")
    # On a loaded machine the wall times say how much of the cores the runs got; the CPU
    # times say what the work costs, load or not.
    cpu_ratio = min(args.workers, os.cpu_count()) * serial_cpu_s / cluster_cpu_s
    print(
        f"CPU per point:           serial {serial_cpu_s / points * 1e3:.2f} ms, LocalCluster {cluster_cpu_s / points * 1e3:.2f} ms "
        f"(workers, scheduler and client): with {min(args.workers, os.cpu_count())} cores to itself the cluster would run "
        f"{cpu_ratio:.2f} x the serial rate"
    )
    print(f"load average (1 min) at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")

    print_costs(serial_rows, cluster_rows, cluster_s * args.workers / points)
    print_extrapolation(args, serial_rows, cluster_s * args.workers / points, cluster_cpu_s / points, tasks)


def print_costs(serial_rows, cluster_rows, per_point_on_worker):
    dp, simulation, wall, task_cpu = costs(serial_rows)
    c_dp, c_simulation, c_wall, c_task_cpu = costs(cluster_rows)
    print("\none point, mean (serial | on a worker):")
    print(f"  DP solve (fmi2ExitInitializationMode) {np.mean(dp) * 1e3:7.2f} | {np.mean(c_dp) * 1e3:7.2f} ms")
    print(f"  co-simulation (1 s steps)             {np.mean(simulation) * 1e3:7.2f} | {np.mean(c_simulation) * 1e3:7.2f} ms")
    rest, c_rest = wall - dp - simulation, c_wall - c_dp - c_simulation
    print(f"  rest of the task (reset, parameters)  {np.mean(rest) * 1e3:7.2f} | {np.mean(c_rest) * 1e3:7.2f} ms")
    print(f"  Dask around the task                            {(per_point_on_worker - np.mean(c_wall)) * 1e3:7.2f} ms")
    print(
        f"  CPU time of the task                  {np.mean(task_cpu) * 1e3:7.2f} | {np.mean(c_task_cpu) * 1e3:7.2f} ms "
        "(the same work: a wall time above it is time the task waited for a core)"
    )
    by_mode = {}
    for row in serial_rows:
        by_mode.setdefault(row["mode"], []).append(row["dp_solve_s"])
    print("  DP solve by mode: " + ", ".join(f"{mode} {np.mean(times) * 1e3:.2f} ms" for mode, times in by_mode.items()))


def print_extrapolation(args, serial_rows, per_point_on_worker, cpu_per_point, tasks):
    """10^5 points on N workers: as measured here (wall time per point on a worker, load
    included), with a core per worker (the cluster's CPU time per point), and the latter
    with a DP solve of --dp-solve-s in every dpSchedule point."""
    schedule_share = sum(row["mode"] == "dpSchedule" for row in serial_rows) / len(serial_rows)
    measured_dp = np.mean([row["dp_solve_s"] for row in serial_rows if row["mode"] == "dpSchedule"] or [0.0])
    with_solve = cpu_per_point + schedule_share * max(0.0, args.dp_solve_s - measured_dp)
    print(f"\n{POINTS_AT_SCALE} points on N workers, assuming perfect scaling (minutes):")
    print(f"  {'workers':>8} {'as measured':>12} {'a core each':>12} {f'+ DP solve {args.dp_solve_s:g} s':>18}")
    for workers in (2, 16, 64, 256):
        times = [POINTS_AT_SCALE * cost / workers / 60 for cost in (per_point_on_worker, cpu_per_point, with_solve)]
        print(f"  {workers:>8} {times[0]:12.1f} {times[1]:12.1f} {times[2]:18.1f}")
    per_task = np.mean([len(task) for task in tasks])
    rate = 256 / cpu_per_point
    print(
        f"  (256 workers with a core each: {rate:.0f} points/s, in tasks of {per_task:.0f} points {rate / per_task:.0f} "
        "tasks/s for the scheduler; Dask states about 1 ms of scheduler time per task, so points without a DP "
        "solve want --points-per-task larger than the default on more workers than that)"
    )


if __name__ == "__main__":
    main()
