"""The Dask side of a sweep: the cluster, the FMU shipped to the workers, the tasks.

* No scheduler given: a LocalCluster of worker processes, one thread each.
  A scheduler given: a client of that cluster (``dask scheduler`` and ``dask worker``
  processes anywhere); this package is shipped to it with ``Client.upload_file`` (the
  scheduler and every worker, also those that join later).
* The FMU goes to every worker, also later ones, in a worker plugin that carries its
  bytes: the worker writes it once into its local directory (named by its sha256),
  unpacks it once and keeps one `LoadedFmu`, whose instances the worker's tasks reuse.
* A route is a task of its own whose result is the route (its CSV text is in the graph),
  and each point a task on the route's result, keyed by the point's hash. Every task is a
  pure function of its inputs, so the scheduler recomputes what a lost worker held or ran.
"""

import os
import tempfile
import zipfile
from contextlib import contextmanager
from pathlib import Path

from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker

from .simulate import LoadedFmu

PACKAGE_DIR = Path(__file__).resolve().parent
PLUGIN_PREFIX = "phhs-sweep-fmu-"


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


def route_task(route):
    """A route's result: the route itself (a task, so that it is recomputed if lost)."""
    return route


def point_task(fmu_sha256, point, route):
    """One point's row, on the worker's loaded FMU."""
    return get_worker().plugins[plugin_name(fmu_sha256)].fmu.run(point, route)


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
        with LocalCluster(
            n_workers=count,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=dashboard_address,
        ) as cluster, Client(cluster) as client:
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


def run(client, plan, points, on_row, on_error):
    """Runs `points` on the cluster; calls on_row(row) as each completes and
    on_error(point, message) for a point whose task failed. An interruption cancels what
    is left."""
    description = plan.description
    client.register_plugin(FmuPlugin(description.path, description.sha256))
    needed = {point.route_id for point in points}
    route_futures = {
        route_id: client.submit(route_task, route, key=f"phhs-route-{route_id}", pure=False)
        for route_id, route in plan.routes.items()
        if route_id in needed
    }
    futures = client.map(
        point_task,
        [description.sha256] * len(points),
        points,
        [route_futures[point.route_id] for point in points],
        key=[f"phhs-point-{point.key}" for point in points],
        pure=False,
    )
    by_key = {future.key: point for future, point in zip(futures, points)}
    try:
        for future in as_completed(futures):
            if future.status == "error":
                on_error(by_key[future.key], f"{type(future.exception()).__name__}: {future.exception()}")
            else:
                on_row(future.result())
            future.release()
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.cancel(list(route_futures.values()))
