"""DIR/report.html and its figures: what a sizing study needs from a sweep.

* Heat maps per route and mode of the energy reused at the wheels and of the EV battery
  saving over the two axes of the spec's [report] (default: pump size
  `pump.maxDisplacement` x accumulator volume `accumulator.prechargeVolume`); where more
  parameters vary, a cell shows the best design among those that share its axes' values.
* The DP's gain over the fixed rule on the same design (dpSchedule and dpPolicy against
  fixed): reused energy and battery saving, over the same axes (mean over the rest).
* The Pareto front of battery saving against accumulator volume, per route.
* The best design per route (highest battery saving, any mode) and per route and mode.
"""

import html
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# Axes with at most this many distinct values get one cell per value; others are binned.
MAX_CELLS = 16
BINS = 10
REFERENCE_MODE = "fixed"
METRICS = (
    ("energy.reused", "energy reused at the wheels", "kJ", 1e-3),
    ("battery_saving", "EV battery saving", "%", 100.0),
)


def _slug(text):
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()


def _route_title(label):
    return Path(label).stem if label.lower().endswith(".csv") else label


class Rows:
    """The report's view of the results table: columns as numpy arrays, parameters that
    a design left at the FMU's default filled in."""

    def __init__(self, plan, table):
        self.plan = plan
        self.description = plan.description
        self.count = table.num_rows
        self.columns = {name: table.column(name).to_pylist() for name in table.column_names}
        self.swept = plan.spec.swept()

    def values(self, name):
        if name in self.columns:
            values = self.columns[name]
        else:
            values = [self.description.parameters[name].start] * self.count if name in self.description.parameters else [None] * self.count
        return np.array(values, dtype=object)

    def numbers(self, name):
        return np.array([np.nan if v is None else float(v) for v in self.values(name)])

    def select(self, **conditions):
        mask = np.ones(self.count, dtype=bool)
        for name, value in conditions.items():
            mask &= self.values(name) == value
        return mask

    def design_id(self):
        """One label per row for its design (its parameters), to pair modes."""
        names = [name for name in self.plan.designs[0]] if self.plan.designs else []
        columns = [self.values(name) for name in names]
        return np.array([repr(tuple(column[i] for column in columns)) for i in range(self.count)], dtype=object)


class Axis:
    """One axis of the heat maps: its cells, in the parameter's display unit."""

    def __init__(self, rows, name):
        self.name = name
        parameter = rows.description.parameters.get(name)
        self.numeric = parameter is not None and parameter.type in ("Real", "Integer")
        self.unit = _in_display_unit(rows, name, 0.0)[1]
        if self.numeric:
            values = np.array([np.nan if v is None else _in_display_unit(rows, name, float(v))[0] for v in rows.values(name)])
        else:
            values = np.array([str(v) for v in rows.values(name)], dtype=object)
        distinct = sorted(set(values.tolist()))
        if not self.numeric or len(distinct) <= MAX_CELLS:
            self.labels = [f"{v:.4g}" if self.numeric else str(v) for v in distinct]
            index = {v: i for i, v in enumerate(distinct)}
            self.cell = np.array([index[v] for v in values.tolist()])
        else:
            edges = np.linspace(min(distinct), max(distinct), BINS + 1)
            self.labels = [f"{(a + b) / 2:.4g}" for a, b in zip(edges[:-1], edges[1:])]
            self.cell = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, BINS - 1)

    @property
    def title(self):
        return _title(self.name, self.unit)


def _aggregate(x, y, mask, values, reduce):
    grid = np.full((len(y.labels), len(x.labels)), np.nan)
    for j in range(len(y.labels)):
        for i in range(len(x.labels)):
            cell = mask & (x.cell == i) & (y.cell == j) & ~np.isnan(values)
            if cell.any():
                grid[j, i] = reduce(values[cell])
    return grid


def _heat_map(ax, grid, x, y, title, unit, diverging=False):
    if np.isnan(grid).all():
        ax.set_axis_off()
        ax.set_title(f"{title}\n(no rows)", fontsize=9)
        return
    limit = np.nanmax(np.abs(grid)) or 1.0
    options = {"cmap": "RdBu", "vmin": -limit, "vmax": limit} if diverging else {"cmap": "viridis"}
    image = ax.imshow(grid, origin="lower", aspect="auto", **options)
    ax.set_xticks(range(len(x.labels)), x.labels, rotation=45, fontsize=7)
    ax.set_yticks(range(len(y.labels)), y.labels, fontsize=7)
    ax.set_xlabel(x.title, fontsize=8)
    ax.set_ylabel(y.title, fontsize=8)
    ax.set_title(title, fontsize=9)
    if grid.size <= 64:
        for (j, i), value in np.ndenumerate(grid):
            if not np.isnan(value):
                shade = image.norm(value)
                light = (0.25 < shade < 0.75) if diverging else shade > 0.6
                ax.text(i, j, _short(value), ha="center", va="center", fontsize=7, color="black" if light else "white")
    plt.colorbar(image, ax=ax, label=unit, shrink=0.85)


def _short(value):
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.3g}"


def _save(fig, out_dir, name):
    path = Path(out_dir) / name
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return name


def heat_maps(rows, x, y, route, out_dir):
    modes = rows.plan.spec.modes
    fig, axes = plt.subplots(len(modes), len(METRICS), figsize=(5.2 * len(METRICS), 3.6 * len(modes)), squeeze=False)
    for m, mode in enumerate(modes):
        mask = rows.select(route=route, mode=mode)
        for c, (column, what, unit, factor) in enumerate(METRICS):
            grid = _aggregate(x, y, mask, rows.numbers(column) * factor, np.max)
            _heat_map(axes[m][c], grid, x, y, f"{_route_title(route)}, {mode}: {what}", unit)
    return _save(fig, out_dir, f"heatmap-{_slug(_route_title(route))}.png")


def dp_gain(rows, x, y, route, out_dir):
    """The gain of each DP mode over the fixed rule, design by design."""
    modes = [mode for mode in rows.plan.spec.modes if mode != REFERENCE_MODE]
    if REFERENCE_MODE not in rows.plan.spec.modes or not modes:
        return None
    design = rows.design_id()
    reference = {}
    base = rows.select(route=route, mode=REFERENCE_MODE)
    for column, *_ in METRICS:
        values = rows.numbers(column)
        reference[column] = {design[i]: values[i] for i in np.flatnonzero(base)}
    fig, axes = plt.subplots(len(modes), len(METRICS), figsize=(5.2 * len(METRICS), 3.6 * len(modes)), squeeze=False)
    for m, mode in enumerate(modes):
        mask = rows.select(route=route, mode=mode)
        for c, (column, what, unit, factor) in enumerate(METRICS):
            values = rows.numbers(column)
            gain = np.array([values[i] - reference[column].get(design[i], np.nan) for i in range(rows.count)]) * factor
            grid = _aggregate(x, y, mask, gain, np.mean)
            unit_text = "percentage points" if unit == "%" else unit
            _heat_map(axes[m][c], grid, x, y, f"{_route_title(route)}: {mode} - fixed, {what}", unit_text, diverging=True)
    return _save(fig, out_dir, f"dp-gain-{_slug(_route_title(route))}.png")


def pareto_front(volume, saving):
    """Indices of the points that no other beats: no smaller-or-equal volume with a
    higher-or-equal saving (one of them strictly); ordered by volume."""
    order = np.lexsort((-saving, volume))
    front, best = [], -np.inf
    for i in order:
        if saving[i] > best:
            front.append(i)
            best = saving[i]
    return front


def pareto(rows, y, out_dir):
    route_labels = list(dict.fromkeys(route.label for route in rows.plan.routes.values()))
    fig, axes = plt.subplots(1, len(route_labels), figsize=(5.0 * len(route_labels), 3.8), squeeze=False)
    volume_all = np.array([np.nan if v is None else _in_display_unit(rows, y.name, float(v))[0] for v in rows.values(y.name)])
    saving_all = rows.numbers("battery_saving") * 100.0
    fronts = {}
    for ax, route in zip(axes[0], route_labels):
        mask = rows.select(route=route) & ~np.isnan(saving_all) & ~np.isnan(volume_all)
        for mode in rows.plan.spec.modes:
            chosen = mask & rows.select(mode=mode)
            ax.scatter(volume_all[chosen], saving_all[chosen], s=14, alpha=0.6, label=mode)
        indices = np.flatnonzero(mask)
        if len(indices):
            front = indices[pareto_front(volume_all[indices], saving_all[indices])]
            fronts[route] = front
            ax.plot(volume_all[front], saving_all[front], "k-", lw=1.2, label="Pareto front")
        ax.set_xlabel(y.title, fontsize=8)
        ax.set_ylabel("EV battery saving [%]", fontsize=8)
        ax.set_title(f"{_route_title(route)}: saving against {y.name}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, out_dir, "pareto.png"), fronts


def _cell(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    return html.escape(str(value))


def _table(headers, lines):
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{_cell(v)}</td>" for v in line) + "</tr>" for line in lines)
    return f"<table><tr>{head}</tr>{body}</table>"


def best_designs(rows):
    """(route, mode or 'any', index of the row with the highest battery saving)."""
    saving = rows.numbers("battery_saving")
    best = []
    for route in dict.fromkeys(route.label for route in rows.plan.routes.values()):
        for mode in [None, *rows.plan.spec.modes]:
            mask = rows.select(route=route) if mode is None else rows.select(route=route, mode=mode)
            mask &= ~np.isnan(saving)
            if mask.any():
                candidates = np.flatnonzero(mask)
                best.append((route, mode or "any", candidates[np.argmax(saving[candidates])]))
    return best


def _in_display_unit(rows, name, value):
    """(value, unit) of a parameter's value in the XML's display unit (L/rev, L, MPa)."""
    parameter = rows.description.parameters.get(name)
    if parameter is None or parameter.type not in ("Real", "Integer") or value is None:
        return value, ""
    return parameter.displayed(value)


def _title(name, unit):
    return f"{name} [{unit}]" if unit else name


def _design_table(rows, lines, first):
    """A table of chosen rows: (route, label, row index) -> swept parameters in display
    units, reused energy, battery saving."""
    names = rows.swept
    headers = ["route", first, *(_title(n, _in_display_unit(rows, n, 0.0)[1]) for n in names), "reused kJ", "battery saving %"]
    reused, saving = rows.numbers("energy.reused"), rows.numbers("battery_saving")
    body = [
        [_route_title(route), label, *(_in_display_unit(rows, n, rows.values(n)[i])[0] for n in names), reused[i] / 1e3, saving[i] * 100]
        for route, label, i in lines
    ]
    return _table(headers, body)


def _summary(rows, plan):
    constants = ", ".join(
        f"{name} = {_cell(shown)} {unit}".rstrip()
        for name, (shown, unit) in ((n, _in_display_unit(rows, n, v)) for n, v in plan.spec.constants.items())
    )
    wall, dp = rows.numbers("wall_s"), rows.numbers("dp_solve_s")
    alone = {
        _route_title(route.label): rows.numbers("ev_alone_battery_J")[rows.select(route=route.label)]
        for route in plan.routes.values()
    }
    ev = ", ".join(f"{route} {np.nanmean(values) / 3.6e6:.4f} kWh" for route, values in alone.items() if len(values))
    return (
        f"<p>{rows.count} of {len(plan.points)} points ({len(plan.designs)} designs x {len(plan.routes)} routes x "
        f"{len(plan.spec.modes)} modes) from <code>{html.escape(str(plan.spec.path))}</code>, FMU "
        f"<code>{html.escape(plan.description.path.name)}</code> (sha256 <code>{plan.description.sha256[:16]}</code>); "
        f"the rows are in <code>results.parquet</code>.{f' Held in every design: {constants}.' if constants else ''}</p>"
        f"<p>EV battery energy of the EV alone (no PHHS), the reference of the savings: {ev}.</p>"
        f"<p>Per point: {np.mean(wall) * 1e3:.1f} ms wall time on average, of which fmi2ExitInitializationMode "
        f"(where the DP is solved) {np.mean(dp) * 1e3:.2f} ms; {np.sum(wall):.1f} s of work in all.</p>"
    )


def write(out_dir, plan, table):
    """Writes DIR/report.html and its PNGs; returns the page's path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = Rows(plan, table)
    sections = [_summary(rows, plan) if rows.count else "<p>No rows yet.</p>"]
    if rows.count == 0:
        return _page(out_dir, sections)
    x_name, y_name = plan.spec.axes
    x, y = Axis(rows, x_name), Axis(rows, y_name)
    others = [name for name in rows.swept if name not in (x_name, y_name)]
    route_labels = list(dict.fromkeys(route.label for route in plan.routes.values()))
    sections.append(f"<h2>Reused energy and battery saving over {html.escape(x.title)} x {html.escape(y.title)}</h2>")
    if others:
        sections.append(f"<p>Other swept parameters ({html.escape(', '.join(others))}): the best design of each cell.</p>")
    sections.extend(_image(heat_maps(rows, x, y, route, out_dir)) for route in route_labels)
    gains = [name for name in (dp_gain(rows, x, y, route, out_dir) for route in route_labels) if name]
    if gains:
        sections.append(
            "<h2>The DP's gain over the fixed rule</h2><p>Each design in a DP mode against the same design in "
            f"<code>fixed</code>.{' Mean over the other swept parameters.' if others else ''}</p>"
        )
        sections.extend(_image(name) for name in gains)
    image, fronts = pareto(rows, y, out_dir)
    sections.append(f"<h2>Pareto front: battery saving against {html.escape(y.title)}</h2>")
    sections.append(_image(image))
    sections.append("<p>The designs on the front, by route (no design saves more with a smaller value):</p>")
    front_lines = [(route, rows.values("mode")[i], i) for route, front in fronts.items() for i in front]
    sections.append(_design_table(rows, front_lines, "mode"))
    sections.append("<h2>Best design per route</h2><p>Highest EV battery saving, over all modes and per mode.</p>")
    sections.append(_design_table(rows, best_designs(rows), "among"))
    warned = [w for w in rows.values("warning") if w]
    if warned:
        sections.append(
            f"<h2>FMU warnings</h2><p>{len(warned)} of {rows.count} rows ran with a warning from the FMU "
            f"(column <code>warning</code>), such as: <code>{html.escape(warned[0])}</code></p>"
        )
    return _page(out_dir, sections)


def _image(name):
    return f'<p><img src="{html.escape(name)}" alt="{html.escape(name)}"></p>'


def _page(out_dir, sections):
    page = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>PHHS design sweep</title><style>"
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse;font-size:85%}"
        "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}img{max-width:100%}"
        "</style></head><body><h1>PHHS design sweep</h1>" + "\n".join(sections) + "</body></html>\n"
    )
    path = out_dir / "report.html"
    path.write_text(page)
    return path
