"""Design-space sweeps of the PHHS FMU on Dask.

A spec (TOML) names the FMU, the routes, the control modes and a design space over the
FMU's own parameters (a full grid or a seeded Latin hypercube). Every design x route x mode
is one pure task: the FMU, instantiated in fixed, dpSchedule or dpPolicy mode with the
design's parameters, driven over the route's 1 s stages with the stage inputs the DP
solves for. The tasks run on a Dask cluster (a LocalCluster by default, or the scheduler
named on the command line); the rows land in DIR/results.parquet as they come, keyed by a
hash of what determines them, so that a rerun skips what is done; DIR/report.html sums
the sweep up for a sizing study.

Modules, in the order a sweep uses them:

* ``description``: the FMU file, its sha256 and its modelDescription.xml (parameter
  names, types, ranges, units, enumeration items, outputs);
* ``spec``: the TOML spec, its design space and the checks against the description;
* ``routes``: the routes (baked cycles or CSV files) and their stage inputs (eq. 8);
* ``simulate``: one FMU loaded per process, instances reused with fmi2Reset, one point
  run and one design checked;
* ``plan``: the points of a spec and their keys;
* ``store``: DIR/results.parquet, append-only;
* ``cluster``: the Dask side: the cluster, the worker plugin that ships the FMU, the tasks;
* ``report``: DIR/report.html and its figures;
* ``cli``: ``python -m sweep``.
"""
