"""``python -m sweep --spec FILE --out DIR [--scheduler ADDRESS] [--workers N]``.

Exit status: 0 when every point is in DIR/results.parquet, 1 when some failed, 2 for a
spec that cannot run (nothing ran), 130 when interrupted (rerun to resume).
"""

import argparse
import sys
from pathlib import Path

from . import plan as plan_module, report, run, spec as spec_module, store

DEFAULT_FMU = Path(__file__).resolve().parents[2] / "target" / "fmu" / "phhs.fmu"


def parser():
    p = argparse.ArgumentParser(prog="python -m sweep", description="Design-space sweeps of the PHHS FMU on Dask.")
    p.add_argument("--spec", required=True, type=Path, help="the sweep spec (TOML)")
    p.add_argument("--out", required=True, type=Path, help="where results.parquet and report.html go")
    p.add_argument("--scheduler", help="address of a Dask scheduler (default: a LocalCluster on this machine)")
    p.add_argument(
        "--workers",
        type=int,
        help="worker processes of the LocalCluster (default: the cores); with --scheduler, wait for this many",
    )
    p.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help="the FMU when the spec names none (default: %(default)s)")
    p.add_argument("--serial", action="store_true", help="run the points one after the other in this process, without Dask")
    p.add_argument("--check", action="store_true", help="check the spec and print the plan; run nothing")
    p.add_argument("--report-only", action="store_true", help="rewrite DIR/report.html from the rows in DIR; run nothing")
    p.add_argument("--no-report", action="store_true", help="do not write DIR/report.html")
    p.add_argument("--dashboard-address", default="127.0.0.1:8787", help="the LocalCluster's dashboard (default: %(default)s)")
    p.add_argument(
        "--flush-seconds",
        type=float,
        default=2.0,
        help="write the rows done at least this often: what a crash can lose (default: %(default)s)",
    )
    p.add_argument(
        "--points-per-task",
        type=int,
        help="points in one Dask task (default: some 20 000 stages' worth, at least 4 tasks per worker)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def main(argv=None):
    args = parser().parse_args(argv)
    for name in ("workers", "points_per_task"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser().error(f"--{name.replace('_', '-')} must be at least 1")
    try:
        if args.check or args.report_only:
            return _without_running(args)
        outcome = run.sweep(
            args.spec,
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            default_fmu=args.fmu,
            serial=args.serial,
            dashboard_address=args.dashboard_address,
            progress=not args.quiet,
            report=not args.no_report,
            flush_s=args.flush_seconds,
            points_per_task=args.points_per_task,
        )
    except spec_module.SpecError as err:
        print(f"error: {err}", file=sys.stderr)
        return run.EXIT_BAD_SPEC
    except store.StoreBusy as err:
        print(f"error: {err}", file=sys.stderr)
        return run.EXIT_FAILED
    except KeyboardInterrupt:
        print("sweep: interrupted before any point ran", file=sys.stderr)
        return run.EXIT_INTERRUPTED
    if outcome.interrupted:
        return run.EXIT_INTERRUPTED
    if outcome.failures:
        return run.EXIT_FAILED
    print(f"sweep: {outcome.points} points in {args.out / 'results.parquet'} ({outcome.written} new, {outcome.elapsed_s:.1f} s)")
    return 0


def _without_running(args):
    spec = spec_module.load(args.spec, args.fmu)
    plan = plan_module.make(spec, progress=not args.quiet)
    if args.check:
        print(
            f"{args.spec}: ok: {len(plan.designs)} designs x {len(plan.routes)} routes x {len(spec.modes)} modes "
            f"= {len(plan.points)} points on {plan.description.path}"
        )
        return 0
    with store.ResultStore(args.out) as results:
        table = results.read({point.key for point in plan.points})
    print(f"sweep: report {report.write(args.out, plan, table)}")
    return 0
