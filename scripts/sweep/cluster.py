"""The Dask side of a sweep: the cluster, the FMU shipped to the workers, the tasks.

* No scheduler given: a LocalCluster of worker processes, one thread each.
  A scheduler given: a client of that cluster (``dask scheduler`` and ``dask worker``
  processes anywhere); this package is shipped to it with ``Client.upload_file`` (the
  scheduler and every worker, also those that join later).
* The FMU goes to every worker, also later ones, in a worker plugin that carries its
  bytes: the worker writes it once into its local directory (named by its sha256),
  unpacks it once and keeps one `LoadedFmu`, whose instances the worker's tasks reuse.
* A route is a task of its own whose result is the route (its CSV text is in the graph).
  The points of a route go to tasks on the route's result in chunks, each keyed by the
  hash of its points' keys: a task of a few tenths of a second at least, since Dask's
  own cost per task (some milliseconds, more on a loaded machine) is not small beside a
  point without a DP solve (some tens of milliseconds), and at least a few tasks per
  worker. Every task is a pure function of its inputs, so the scheduler recomputes what a
  lost worker held or ran.
"""

import hashlib
import math
import os
import signal
import tempfile
import threading
import zipfile
from contextlib import contextmanager
from pathlib import Path

import dask
from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker

from .simulate import FmuError, LoadedFmu

PACKAGE_DIR = Path(__file__).resolve().parent
PLUGIN_PREFIX = "phhs-sweep-fmu-"
# A task runs points of about this many 1 s stages in all (some 0.4 s without DP solves)...
STAGES_PER_TASK = 20_000
# ...and the sweep has at least this many tasks per worker, to balance the load.
TASKS_PER_WORKER = 4
# The local cluster's workers do without Dask's statistical profiler: it samples every
# thread's stack every 10 ms, some 8 % of the CPU time of points without a DP solve.
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False}


def plugin_name(fmu_sha256):
    return PLUGIN_PREFIX + fmu_sha256[:16]


class FmuPlugin(WorkerPlugin):
    """Ships an FMU to a worker and loads it there once."""

    # Registering the same FMU again leaves the workers that have it alone.
    idempotent = True

    def __init__(self, fmu_path, fmu_sha256):
        self.name = plugin_name(fmu_sha256)
        self.sha256 = fmu_sha256
        self.data = Path(fmu_path).read_bytes()
        self.fmu = None

    def setup(self, worker):
        directory = Path(worker.local_directory) / "phhs-sweep"
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"{self.sha256}.fmu"
        if not path.is_file():
            temporary = directory / f".{self.sha256}.{os.getpid()}.tmp"
            temporary.write_bytes(self.data)
            temporary.replace(path)
        self.data = None
        self.fmu = LoadedFmu(path, work_dir=tempfile.mkdtemp(dir=directory, prefix="work-"))
        if self.fmu.description.sha256 != self.sha256:
            raise RuntimeError(f"{path}: sha256 {self.fmu.description.sha256}, expected {self.sha256}")

    def teardown(self, worker):
        if self.fmu is not None:
            self.fmu.close()


class IgnoreInterrupts(WorkerPlugin):
    """A local worker leaves Ctrl-C to the sweep, which writes what is done and then
    closes the cluster (the terminal sends SIGINT to every process of the sweep)."""

    name = "phhs-sweep-ignore-interrupts"

    def setup(self, worker):
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def route_task(route):
    """A route's result: the route itself (a task, so that it is recomputed if lost)."""
    return route


def points_task(fmu_sha256, points, route):
    """The rows of points on one route, on the worker's loaded FMU, and the points the FMU
    failed on: (rows, [(key, message)])."""
    fmu = get_worker().plugins[plugin_name(fmu_sha256)].fmu
    rows, failures = [], []
    for point in points:
        try:
            rows.append(fmu.run(point, route))
        except FmuError as err:
            failures.append((point.key, str(err)))
    return rows, failures


def chunks(plan, points, workers, points_per_task=None):
    """The points in tasks: per route, `points_per_task` points each, or by default as many
    as make STAGES_PER_TASK stages, fewer if the sweep would have less than
    TASKS_PER_WORKER tasks per worker."""
    by_route = {}
    for point in points:
        by_route.setdefault(point.route_id, []).append(point)
    balanced = math.ceil(len(points) / (TASKS_PER_WORKER * max(1, workers)))
    tasks = []
    for route_id, route_points in by_route.items():
        size = points_per_task or max(1, min(STAGES_PER_TASK // plan.routes[route_id].stages, balanced))
        tasks.extend(route_points[start : start + size] for start in range(0, len(route_points), size))
    return tasks


def task_key(points):
    digest = hashlib.sha256("".join(point.key for point in points).encode()).hexdigest()
    return f"phhs-points-{digest[:32]}"


def package_zip(directory):
    """This package as a zip that Client.upload_file can ship."""
    path = Path(directory) / "sweep.zip"
    with zipfile.ZipFile(path, "w") as archive:
        for source in sorted(PACKAGE_DIR.glob("*.py")):
            archive.write(source, f"{PACKAGE_DIR.name}/{source.name}")
    return path


@contextmanager
def client_for(scheduler=None, workers=None, dashboard_address="127.0.0.1:8787", log=print):
    """A Dask client: of a new LocalCluster, or of the cluster at `scheduler`."""
    if scheduler is None:
        count = workers or os.cpu_count() or 1
        with dask.config.set(LOCAL_CLUSTER_CONFIG), LocalCluster(
            n_workers=count,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=dashboard_address,
        ) as cluster, Client(cluster) as client:
            client.register_plugin(IgnoreInterrupts())
            log(f"Dask LocalCluster of {count} worker processes; dashboard {client.dashboard_link}")
            yield client
        return
    with Client(scheduler) as client:
        log(f"Dask scheduler {scheduler}; dashboard {client.dashboard_link}")
        with tempfile.TemporaryDirectory(prefix="phhs-sweep-") as directory:
            client.upload_file(str(package_zip(directory)))
        if workers:
            log(f"waiting for {workers} workers")
            client.wait_for_workers(workers)
        yield client


def run(client, plan, points, on_row, on_error, points_per_task=None):
    """Runs `points` on the cluster; calls on_row(row) as each completes and
    on_error(point, message) for a point that failed. An interruption cancels what is
    left."""
    description = plan.description
    client.register_plugin(FmuPlugin(description.path, description.sha256))
    workers = len(client.scheduler_info(n_workers=-1)["workers"])
    tasks = chunks(plan, points, workers, points_per_task)
    route_futures = {
        route_id: client.submit(route_task, route, key=f"phhs-route-{route_id}", pure=False)
        for route_id, route in plan.routes.items()
        if any(task[0].route_id == route_id for task in tasks)
    }
    futures = client.map(
        points_task,
        [description.sha256] * len(tasks),
        tasks,
        [route_futures[task[0].route_id] for task in tasks],
        key=[task_key(task) for task in tasks],
        pure=False,
    )
    by_key = {future.key: task for future, task in zip(futures, tasks)}
    try:
        for future in as_completed(futures):
            task = by_key[future.key]
            if future.status == "error":
                message = f"{type(future.exception()).__name__}: {future.exception()}"
                for point in task:
                    on_error(point, message)
            else:
                rows, failures = future.result()
                points_by_key = {point.key: point for point in task}
                for row in rows:
                    on_row(row)
                for key, message in failures:
                    on_error(points_by_key[key], message)
            future.release()
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.cancel(list(route_futures.values()))
