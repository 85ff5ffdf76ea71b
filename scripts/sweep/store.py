"""DIR/results.parquet: the rows of a sweep, written as it goes.

A Parquet dataset directory (readable whole with ``pyarrow.parquet.read_table`` or
``pandas.read_parquet``): every flush adds one part file, written under a hidden name and
renamed into place, so that a crash leaves either the whole part or nothing. A key is
written only if no part holds it yet, and one sweep at a time holds DIR (a lock file), so
that nothing is written twice; a rerun reads the keys that are there and skips them.
"""

import fcntl
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

PART_PREFIX = "part-"
LOCK_NAME = ".sweep.lock"

ARROW_TYPES = {
    "Real": pa.float64(),
    "Integer": pa.int64(),
    "Enumeration": pa.string(),
    "String": pa.string(),
    "Boolean": pa.bool_(),
}
IDENTITY_COLUMNS = ("key", "fmu_sha256", "route", "route_sha256", "mode")
RESULT_COLUMNS = {
    "battery_J": pa.float64(),
    "ev_alone_battery_J": pa.float64(),
    "battery_saving": pa.float64(),
    "stages": pa.int64(),
    "dp_solve_s": pa.float64(),
    "simulation_s": pa.float64(),
    "wall_s": pa.float64(),
    "cpu_s": pa.float64(),
    "warning": pa.string(),
}


class StoreBusy(RuntimeError):
    pass


def schema(description, parameter_names):
    """The columns of a sweep's rows: identity, parameters, the FMU's recorded outputs at
    the end, the battery and the timings."""
    fields = [pa.field(name, pa.string()) for name in IDENTITY_COLUMNS]
    fields += [pa.field(name, ARROW_TYPES[description.parameters[name].type]) for name in parameter_names]
    fields += [pa.field(name, pa.float64()) for name in description.recorded_outputs]
    fields += [pa.field(name, kind) for name, kind in RESULT_COLUMNS.items()]
    return pa.schema(fields)


class ResultStore:
    def __init__(self, out_dir, row_schema=None):
        self.out_dir = Path(out_dir)
        self.directory = self.out_dir / "results.parquet"
        self.directory.mkdir(parents=True, exist_ok=True)
        self.schema = row_schema
        self._lock = open(self.out_dir / LOCK_NAME, "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise StoreBusy(f"another sweep is writing into {self.out_dir}; wait for it or choose another --out") from None
        for leftover in self.directory.glob(f".{PART_PREFIX}*"):
            leftover.unlink()
        self.keys = self._read_keys()
        self._next_part = 1 + max((int(p.stem[len(PART_PREFIX) :]) for p in self._parts()), default=0)

    def close(self):
        self._lock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _parts(self):
        return sorted(self.directory.glob(f"{PART_PREFIX}*.parquet"))

    def _read_keys(self):
        keys = set()
        for part in self._parts():
            keys.update(pq.read_table(part, columns=["key"]).column("key").to_pylist())
        return keys

    def append(self, rows):
        """Writes the rows whose keys are new, as one part; returns how many."""
        fresh = {}
        for row in rows:
            if row["key"] not in self.keys:
                fresh.setdefault(row["key"], row)
        if not fresh:
            return 0
        table = pa.Table.from_pylist(list(fresh.values()), schema=self.schema)
        name = f"{PART_PREFIX}{self._next_part:06d}.parquet"
        temporary = self.directory / f".{name}"
        pq.write_table(table, temporary)
        with open(temporary, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(temporary, self.directory / name)
        self._next_part += 1
        self.keys.update(fresh)
        return len(fresh)

    def read(self, keys=None):
        """The rows (a pyarrow Table), only those of `keys` when given."""
        tables = [pq.read_table(part) for part in self._parts()]
        if not tables:
            return pa.table({"key": pa.array([], pa.string())})
        table = pa.concat_tables(tables, promote_options="default")
        if keys is not None:
            wanted = pa.array(sorted(keys), pa.string())
            table = table.filter(pc.is_in(table.column("key"), value_set=wanted))
        return table
