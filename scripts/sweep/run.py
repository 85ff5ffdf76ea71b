"""A whole sweep: plan and check, skip what DIR already holds, run the rest, write as it
goes, report."""

import signal
import sys
import time
from dataclasses import dataclass, field

from tqdm import tqdm

from . import cluster, plan as plan_module, report as report_module, spec as spec_module, store as store_module
from .simulate import FmuError, LoadedFmu

EXIT_FAILED = 1
EXIT_BAD_SPEC = 2
EXIT_INTERRUPTED = 130
SHOWN_FAILURES = 20


@dataclass
class Options:
    scheduler: str | None = None  # a Dask scheduler's address; None: a LocalCluster
    workers: int | None = None  # LocalCluster processes (default: the cores); with a scheduler, wait for them
    serial: bool = False  # in this process, without Dask
    dashboard_address: str = "127.0.0.1:8787"  # the LocalCluster's dashboard
    progress: bool = True
    report: bool = True
    flush_s: float = 2.0  # rows done are written at least this often
    points_per_task: int | None = None  # default: cluster.chunks decides


@dataclass
class Outcome:
    points: int = 0
    skipped: int = 0
    written: int = 0
    failures: list = field(default_factory=list)  # (point, message)
    interrupted: bool = False
    elapsed_s: float = 0.0


class Writer:
    """Rows into the store in batches: at most `flush_s` seconds or `flush_rows` rows of
    work are held in memory."""

    def __init__(self, store, bar, outcome, flush_s, after_row=None, flush_rows=1000):
        self.store, self.bar, self.outcome = store, bar, outcome
        self.flush_s, self.flush_rows = flush_s, flush_rows
        self.after_row = after_row
        self.buffer = []
        self.last_flush = time.monotonic()

    def row(self, row):
        self.buffer.append(row)
        self.bar.update(1)
        if len(self.buffer) >= self.flush_rows or time.monotonic() - self.last_flush >= self.flush_s:
            self.flush()
        if self.after_row is not None:
            self.after_row(row)

    def error(self, point, message):
        self.outcome.failures.append((point, message))
        self.bar.update(1)

    def flush(self):
        self.outcome.written += self.store.append(self.buffer)
        self.buffer.clear()
        self.last_flush = time.monotonic()


def parameter_names(plan):
    names = {}
    for design in plan.designs:
        names.update(dict.fromkeys(design))
    return list(names)


def _interrupt_on_sigterm():
    def handler(_signum, _frame):
        raise KeyboardInterrupt

    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, handler)


def sweep(spec_path, out_dir, default_fmu=None, log=print, after_row=None, **options):
    """Runs a sweep (`options`: the fields of Options); returns its Outcome. SpecError
    before anything runs if the spec is bad; StoreBusy if another sweep writes into
    `out_dir`. `after_row(row)` is called after each row (for tests)."""
    options = Options(**options)
    started = time.monotonic()
    spec = spec_module.load(spec_path, default_fmu)
    try:
        fmu = LoadedFmu(spec.fmu)
    except (OSError, ValueError) as err:
        raise spec_module.SpecError(spec.path, [f"fmu: {err}"]) from None
    try:
        plan = plan_module.make(spec, fmu, progress=options.progress)
        outcome = Outcome(points=len(plan.points))
        columns = store_module.schema(plan.description, parameter_names(plan))
        with store_module.ResultStore(out_dir, columns) as store:
            pending = [point for point in plan.points if point.key not in store.keys]
            outcome.skipped = outcome.points - len(pending)
            log(
                f"sweep: {len(plan.designs)} designs x {len(plan.routes)} routes x {len(spec.modes)} modes = "
                f"{outcome.points} points; {outcome.skipped} already in {store.directory}, {len(pending)} to run "
                f"(FMU {plan.description.path.name}, sha256 {plan.description.sha256[:12]})"
            )
            if pending:
                _run(plan, pending, fmu, store, outcome, options, log, after_row)
            if options.report and not outcome.interrupted:
                path = report_module.write(out_dir, plan, store.read({point.key for point in plan.points}))
                log(f"sweep: report {path}")
    finally:
        fmu.close()
    outcome.elapsed_s = time.monotonic() - started
    return outcome


def _run(plan, pending, fmu, store, outcome, options, log, after_row):
    """Runs the pending points, serially here or on Dask; the rows done are written
    however it ends."""
    _interrupt_on_sigterm()
    bar = tqdm(
        total=outcome.points,
        initial=outcome.skipped,
        unit="point",
        desc="sweep",
        disable=not options.progress,
        smoothing=0.05,
        file=sys.stderr,
    )
    if options.progress:
        log = bar.write
    writer = Writer(store, bar, outcome, options.flush_s, after_row)
    try:
        if options.serial:
            for point in pending:
                try:
                    writer.row(fmu.run(point, plan.route(point)))
                except FmuError as err:
                    writer.error(point, str(err))
        else:
            with cluster.client_for(options.scheduler, options.workers, options.dashboard_address, log) as client:
                cluster.run(client, plan, pending, writer.row, writer.error, options.points_per_task)
    except KeyboardInterrupt:
        outcome.interrupted = True
    finally:
        writer.flush()
        bar.close()
    if outcome.interrupted:
        log(f"sweep: interrupted; {len(store.keys)} rows in {store.directory}: rerun the same command to resume")
    for point, message in outcome.failures[:SHOWN_FAILURES]:
        log(f"sweep: point {point.key[:12]} ({point.mode}, {point.parameters}) failed: {message}")
    if outcome.failures:
        log(f"sweep: {len(outcome.failures)} points failed; they are not written, a rerun tries them again")
