"""A sweep's grid: axes parsed from ``name=values``, expanded, validated and cut into batches.

A grid is a cartesian product of settings named as in ``experiments.cells``. Every configuration
is validated before anything is traced; configurations that share their static settings form a
group (one compiled program), cut into batches of at most ``batch_runs`` runs.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from experiments import cells, methods

MAX_CONFIGS = 10_000  # beyond this, expanding and checking the grid alone takes minutes
MAX_RUNS = 1_000_000  # configurations x seeds


def _number(name: str, text: str) -> float:
    return cells.parse_number(text, f"grid {name}")


def parse_axis(text: str, method: str = "cosyne") -> tuple[str, list]:
    """``name=v1,v2,...`` or ``name=start:stop:count`` (inclusive linear spacing). A baseline's
    static option (``methods.options``) takes values of its default's type: words and booleans
    as ``--option`` reads them, whole numbers as a list or a range."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not name or not values.strip():
        raise ValueError(f"grid axis must look like name=v1,v2,... or name=a:b:n, got {text!r}")
    whole = name in cells.INTEGER_SETTINGS
    if methods.is_baseline(method):
        options = methods.options(method)
        if name in cells.STATIC and name not in options:  # CoSyNE's, not this method's
            raise unknown_parameter(name, method)
        default = options.get(name, 0.0)
        if isinstance(default, str | bool):  # checked with the rest of the grid (plan)
            values = [v.strip() for v in values.split(",")]
            return name, [cells.parse_option(method, f"{name}={v}", "grid")[1] for v in values]
        whole = whole or (name in options and not isinstance(default, float))
    elif name in cells.STATIC_CHOICES:
        out = [v.strip() for v in values.split(",")]
        for v in out:
            if v not in cells.STATIC_CHOICES[name]:
                allowed = ", ".join(cells.STATIC_CHOICES[name])
                raise ValueError(f"grid {name}: {v!r} is not one of {allowed}")
        return name, out
    if ":" in values:
        parts = values.split(":")
        if len(parts) != 3:
            raise ValueError(f"grid {name}: a range is start:stop:count, got {values!r}")
        start, stop = _number(name, parts[0]), _number(name, parts[1])
        try:
            count = int(parts[2])
        except ValueError:
            raise ValueError(f"grid {name}: count {parts[2]!r} is not an integer") from None
        if not 1 <= count <= MAX_CONFIGS:
            raise ValueError(f"grid {name}: count must be >= 1 and <= {MAX_CONFIGS}, got {count}")
        out = [float(v) for v in np.linspace(start, stop, count)]
    else:
        out = [_number(name, v) for v in values.split(",")]
    if whole:
        if any(v != int(v) for v in out):
            raise ValueError(f"grid {name}: values must be integers, got {values!r}")
        out = [int(v) for v in out]
    return name, out


def unknown_parameter(name: str, method: str) -> ValueError:
    """The error for a grid axis ``method`` has no setting for, listing those it has."""
    known = set(cells.static_names(method)) | set(cells.traced_names(method))
    return ValueError(
        f"unknown grid parameter {name!r} for {method}; known: " + ", ".join(sorted(known))
    )


def parse_grid(items: list[str], method: str = "cosyne") -> dict[str, list]:
    """Axes from ``name=values`` strings, in the order given (the first varies slowest), for
    ``method`` (whose options parse as their own types)."""
    if not items:
        raise ValueError("the grid is empty: give at least one axis, e.g. mutation_rate=0.1,0.3")
    grid: dict[str, list] = {}
    for item in items:
        name, values = parse_axis(item, method)
        if name in grid:
            raise ValueError(f"grid axis {name!r} given twice")
        if len(set(values)) != len(values):
            raise ValueError(f"grid {name}: repeated values in {values}")
        grid[name] = values
    return grid


@dataclasses.dataclass(frozen=True)
class Plan:
    """Configurations, their groups (one per static combination) and batches."""

    configs: tuple[dict, ...]
    batches: tuple[tuple[int, ...], ...]  # configuration indices, all one group each
    method: str = "cosyne"


def plan(base: cells.Cell, grid: dict, seeds: int, batch_runs: int) -> Plan:
    """Expand and validate the grid (before any tracing) and cut it into batches."""
    static = cells.static_names(base.method)
    allowed = set(static) | set(cells.traced_names(base.method))
    for name in grid:
        if name not in allowed:
            raise unknown_parameter(name, base.method)
        if base.static.get(name) is not None or name in base.traced:
            raise ValueError(
                f"{name} is both a grid axis and a fixed setting of the sweep; give it once"
            )
    size = math.prod(len(v) for v in grid.values())
    if size > MAX_CONFIGS or size * seeds > MAX_RUNS:
        raise ValueError(
            f"the grid has {size:,} configurations x {seeds:,} seeds = {size * seeds:,} runs; "
            f"the limit is {MAX_CONFIGS:,} configurations and {MAX_RUNS:,} runs: split the sweep"
        )
    configs = expand(grid)
    groups: dict[tuple, list[int]] = {}
    for i, config in enumerate(configs):
        cells.inputs(cell_for(base, config))  # validates static values and ranges
        key = tuple(sorted((k, str(v)) for k, v in config.items() if k in static))
        groups.setdefault(key, []).append(i)
    per_batch = max(1, batch_runs // seeds)
    batches = []
    for members in groups.values():
        count = math.ceil(len(members) / per_batch)
        size = math.ceil(len(members) / count)  # balanced batches: padding < one batch's worth
        batches += [tuple(members[j : j + size]) for j in range(0, len(members), size)]
    return Plan(configs, tuple(batches), base.method)


def expand(grid: dict) -> tuple[dict, ...]:
    """The grid's configurations, in order (the first axis varies slowest)."""
    names = list(grid)
    return tuple(
        dict(zip(names, combo, strict=True)) for combo in itertools.product(*grid.values())
    )


def cell_for(base: cells.Cell, config: dict) -> cells.Cell:
    names = cells.static_names(base.method)
    static = dict(base.static) | {
        k: cells.as_option(base.method, k, v) for k, v in config.items() if k in names
    }
    traced = dict(base.traced) | {k: v for k, v in config.items() if k not in names}
    return base.replace(static=static, traced=traced)
