#!/usr/bin/env python3
"""The Rust DP solve against the numpy reference, measured in the same run.

Runs `cargo xtask dp` (the Rust optimiser; it reports the wall time of the
backward recursion) and scripts/dp_numpy_baseline.py (the same recursion as
plain vectorised numpy) in turns, keeps the best time of each, checks that
both find the same optimum, and prints the ratio.

Usage: dp_bench_compare.py [--cycle data/cycles/udds.csv] [--grid 1000]
       [--objective reused] [--repeat 3] [--threads N]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))

import dp_numpy_baseline  # noqa: E402


def rust_solve(args, out):
    command = ["cargo", "xtask", "dp", "--cycle", args.cycle, "--grid", str(args.grid),
               "--objective", args.objective, "--json", out]
    if args.threads:
        command += ["--threads", str(args.threads)]
    subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    with open(out) as f:
        report = json.load(f)
    return report["solve_time_s"], report["value_from_empty_j"], report["threads"]


def numpy_solve(args, stages):
    speed, torque, dt = stages
    start = time.perf_counter()
    cost, _ = dp_numpy_baseline.solve(speed, torque, dt, args.grid, args.objective)
    return time.perf_counter() - start, float(cost[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycle", default="data/cycles/udds.csv")
    parser.add_argument("--grid", type=int, default=1000)
    parser.add_argument("--objective", default="reused")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--threads", type=int, default=0)
    args = parser.parse_args()
    stages = dp_numpy_baseline.stages_from_csv(os.path.join(ROOT, args.cycle))
    # Build once, outside the timing.
    subprocess.run(["cargo", "build", "--quiet", "--release", "-p", "fmu-build"], cwd=ROOT, check=True)
    rust_times, numpy_times = [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "report.json")
        for _ in range(args.repeat):
            t, rust_value, threads = rust_solve(args, out)
            rust_times.append(t)
            t, numpy_value = numpy_solve(args, stages)
            numpy_times.append(t)
    agree = abs(rust_value - numpy_value) <= 1e-6 * abs(numpy_value)
    result = {
        "cycle": args.cycle, "grid": args.grid, "objective": args.objective,
        "rust_threads": threads, "rust_best_s": min(rust_times), "numpy_best_s": min(numpy_times),
        "numpy_over_rust": min(numpy_times) / min(rust_times),
        "rust_times_s": rust_times, "numpy_times_s": numpy_times,
        "rust_value_j": rust_value, "numpy_value_j": numpy_value, "values_agree": agree,
        "load_average": os.getloadavg(),
    }
    print(json.dumps(result, indent=1))
    print(f"numpy {min(numpy_times):.3f} s, Rust {min(rust_times):.3f} s on {threads} threads: "
          f"Rust is {result['numpy_over_rust']:.1f} times faster; optima agree: {agree}")
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
