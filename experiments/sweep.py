"""Batched hyperparameter and physics sweeps: a whole grid as few compiled programs, resumable.

A grid is a cartesian product of settings named as in ``experiments.runner``. Traced settings
(hyperparameters, physics constants) of every configuration are stacked with the seeds into one
leading axis of runs, so a group of configurations that share their static settings (network,
subpopulation size, switches) is one compiled program; each distinct static combination is a group
of its own. Runs are evaluated in batches of at most ``batch_runs`` runs, so memory does not grow
with the grid. Every configuration uses the same seeds (common random numbers), so differences
between configurations are not seed noise.

Files in the output folder (all written atomically; JSON and ``.npz`` only):

- ``sweep.json``: the sweep's specification; ``--resume`` refuses a folder made by another one.
- ``batches/batch-NNNN.json``: the rows of each finished batch.
- ``checkpoint.npz``: the carry of the batch in flight, saved every ``checkpoint_every``
  generations; a stopped sweep (Ctrl-C, SIGKILL) resumes from it with the same results.
- ``results.json``, ``results.csv`` and ``sweep.png`` (one or two numeric axes) at the end.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from experiments import runner
from experiments.io import versions, write_json_atomic, write_text_atomic

FORMAT = "cosyne-jax-sweep"
VERSION = 1


def _number(name: str, text: str):
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"grid {name}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"grid {name}: {text!r} is not finite")
    return value


def parse_axis(text: str) -> tuple[str, list]:
    """``name=v1,v2,...`` or ``name=start:stop:count`` (inclusive linear spacing)."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not name or not values.strip():
        raise ValueError(f"grid axis must look like name=v1,v2,... or name=a:b:n, got {text!r}")
    if name in runner.STATIC_CHOICES:
        out = [v.strip() for v in values.split(",")]
        for v in out:
            if v not in runner.STATIC_CHOICES[name]:
                allowed = ", ".join(runner.STATIC_CHOICES[name])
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
        if count < 1:
            raise ValueError(f"grid {name}: count must be >= 1, got {count}")
        out = [float(v) for v in np.linspace(start, stop, count)]
    else:
        out = [_number(name, v) for v in values.split(",")]
    if name in ("subpop_size", "population_size", "stagnation_gens"):
        if any(v != int(v) for v in out):
            raise ValueError(f"grid {name}: values must be integers, got {values!r}")
        out = [int(v) for v in out]
    return name, out


def parse_grid(items: list[str]) -> dict[str, list]:
    """Axes from ``name=values`` strings, in the order given (the first varies slowest)."""
    if not items:
        raise ValueError("the grid is empty: give at least one axis, e.g. mutation_rate=0.1,0.3")
    grid: dict[str, list] = {}
    for item in items:
        name, values = parse_axis(item)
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


def plan(base: runner.Cell, grid: dict, seeds: int, batch_runs: int) -> Plan:
    """Expand and validate the grid (before any tracing) and cut it into batches."""
    allowed = set(runner.STATIC) | set(runner.traced_names(base.method))
    for name in grid:
        if name not in allowed:
            raise ValueError(
                f"unknown grid parameter {name!r} for {base.method}; known: "
                + ", ".join(sorted(allowed))
            )
    names = list(grid)
    configs = tuple(
        dict(zip(names, combo, strict=True)) for combo in itertools.product(*grid.values())
    )
    groups: dict[tuple, list[int]] = {}
    for i, config in enumerate(configs):
        cell = cell_for(base, config)  # validates static values
        strategy, _, task = runner.build(cell)
        runner.hyperparameters(strategy, cell)  # validates ranges
        runner.physics_params(task, cell.traced)
        key = tuple(sorted((k, str(v)) for k, v in config.items() if k in runner.STATIC))
        groups.setdefault(key, []).append(i)
    per_batch = max(1, batch_runs // seeds)
    batches = []
    for members in groups.values():
        count = math.ceil(len(members) / per_batch)
        size = math.ceil(len(members) / count)  # balanced batches: padding < one batch's worth
        batches += [tuple(members[j : j + size]) for j in range(0, len(members), size)]
    return Plan(configs, tuple(batches))


def cell_for(base: runner.Cell, config: dict) -> runner.Cell:
    static = dict(base.static) | {k: v for k, v in config.items() if k in runner.STATIC}
    traced = dict(base.traced) | {k: v for k, v in config.items() if k not in runner.STATIC}
    return base.replace(static=static, traced=traced)


def _stack(trees):
    import jax
    import jax.numpy as jnp

    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *trees)


def _batch_inputs(base, plan_: Plan, index: int, seeds: int, seed: int):
    """(strategy, net, task, keys, hparams, params, active, cells) for one batch, padded."""
    import jax.numpy as jnp

    from cosyne_jax import solve

    members = plan_.batches[index]
    width = max(len(b) for b in plan_.batches if _same_group(plan_, b, members))
    cells = [cell_for(base, plan_.configs[i]) for i in members]
    strategy, net, task = runner.build(cells[0])
    padded = cells + [cells[-1]] * (width - len(cells))
    hps, params = [], []
    for cell in padded:
        hp = runner.hyperparameters(strategy, cell)
        ph = runner.physics_params(task, cell.traced)
        hps += [hp] * seeds
        params += [ph] * seeds
    keys = jnp.tile(solve.seed_keys(seed, seeds), width)
    active = jnp.arange(width * seeds) < len(cells) * seeds
    # A grid that leaves the physics alone shares one set of constants: per-lane constants cost
    # about 1.2x the simulation time and compilation (measured on 2b) for nothing. Decided for
    # the whole grid, so that its batches share one compiled program.
    varies_physics = any(name in runner.PHYSICS for c in plan_.configs for name in c)
    params = _stack(params) if varies_physics else params[0]
    return strategy, net, task, keys, _stack(hps), params, active, cells


def _same_group(plan_: Plan, a, b) -> bool:
    static = lambda i: {k: v for k, v in plan_.configs[i].items() if k in runner.STATIC}
    return static(a[0]) == static(b[0])


def save_carry(path: Path, batch: int, carry) -> None:
    """The carry of a batch in flight as ``.npz`` (PRNG keys as their raw data)."""
    import jax

    leaves = jax.tree.leaves(carry)
    arrays = {}
    for i, leaf in enumerate(leaves):
        if jax.numpy.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            leaf = jax.random.key_data(leaf)
        arrays[f"leaf_{i:03d}"] = np.asarray(leaf)
    arrays["batch"] = np.asarray(batch)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(buf.getvalue())
    os.replace(tmp, path)


def load_carry(path: Path, batch: int, fresh):
    """A saved carry for ``batch``, or None; shapes and dtypes must match a fresh carry."""
    import jax

    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as data:
        if int(data["batch"]) != batch:
            return None
        leaves, treedef = jax.tree.flatten(fresh)
        out = []
        for i, leaf in enumerate(leaves):
            saved = data[f"leaf_{i:03d}"]
            if jax.numpy.issubdtype(leaf.dtype, jax.dtypes.prng_key):
                saved = jax.random.wrap_key_data(saved, impl=jax.random.key_impl(leaf))
            if saved.shape != leaf.shape or saved.dtype != leaf.dtype:
                raise ValueError(f"{path} does not match this sweep's batch {batch}")
            out.append(jax.numpy.asarray(saved))
    return jax.tree.unflatten(treedef, out)


def _spec(base, grid, seeds, seed, max_evals, batch_runs) -> dict:
    return dict(
        task=base.task,
        fitness=base.fitness,
        method=base.method,
        static=base.static,
        traced=base.traced,
        damping_variant=base.damping_variant,
        preset=base.preset,
        grid=grid,
        seeds=seeds,
        seed=seed,
        max_evaluations=max_evals,
        batch_runs=batch_runs,
    )


def _prepare_folder(out: Path, spec: dict, resume: bool) -> None:
    meta = out / "sweep.json"
    if meta.exists():
        saved = json.loads(meta.read_text())
        if not resume:
            raise ValueError(f"{out} already holds a sweep; use --resume or another --out")
        if saved.get("spec") != json.loads(json.dumps(spec)):
            raise ValueError(
                f"--resume: {out} was made by a different sweep (task, grid, seeds or budget "
                "differ); nothing was changed"
            )
        return
    if resume and out.exists() and any(out.iterdir()):
        raise ValueError(f"--resume: {out} holds no sweep.json; nothing was changed")
    write_json_atomic(meta, dict(format=FORMAT, version=VERSION, spec=spec, versions=versions()))


def run(
    base: runner.Cell,
    grid: dict,
    *,
    seeds: int = 20,
    seed: int = 0,
    max_evaluations: int = 100_000,
    out: str | os.PathLike,
    resume: bool = False,
    batch_runs: int = 1024,
    checkpoint_every: int = 20,
    log: Callable[[str], None] = print,
) -> list[dict]:
    """Run (or finish) a sweep; returns one row per configuration, in grid order."""
    import jax

    from cosyne_jax import solve

    out = Path(out)
    plan_ = plan(base, grid, seeds, batch_runs)
    spec = _spec(base, grid, seeds, seed, max_evaluations, batch_runs)
    _prepare_folder(out, spec, resume)
    ckpt = out / "checkpoint.npz"
    rows: dict[int, dict] = {}
    for b, members in enumerate(plan_.batches):
        done_file = out / "batches" / f"batch-{b:04d}.json"
        if done_file.exists():
            for row in json.loads(done_file.read_text())["rows"]:
                rows[row["index"]] = row
            log(f"batch {b + 1}/{len(plan_.batches)}: done earlier, skipped")
            continue
        strategy, net, task, keys, hps, params, active, cells = _batch_inputs(
            base, plan_, b, seeds, seed
        )
        _, fresh, *_ = solve.prepare(
            keys,
            strategy,
            net,
            task,
            fitness=base.fitness,
            max_evaluations=max_evaluations,
            hparams=hps,
            params=params,
            damping_variant=base.damping_variant,
            active=active,
        )
        carry = load_carry(ckpt, b, fresh)
        if carry is not None:
            gen = int(carry.loop_count)
            log(f"batch {b + 1}/{len(plan_.batches)}: resuming at generation {gen}")

        def on_chunk(c, elapsed, b=b):
            save_carry(ckpt, b, c)
            log(
                f"batch {b + 1}/{len(plan_.batches)}: {len(members)} configs x {seeds} seeds, "
                f"generation {int(c.loop_count)}, {int(np.asarray(c.done).sum())}/"
                f"{c.done.shape[0]} runs finished, {elapsed:.1f} s"
            )

        result = runner.execute(
            keys,
            strategy,
            net,
            task,
            fitness=base.fitness,
            max_evaluations=max_evaluations,
            hparams=hps,
            params=params,
            damping_variant=base.damping_variant,
            active=active,
            carry=carry,
            chunk_generations=checkpoint_every,
            on_chunk=on_chunk,
        )
        res = jax.device_get(solve.result(result.carry))
        evals = np.asarray(res.evaluations).reshape(-1, seeds)
        solved = np.asarray(res.solved).reshape(-1, seeds)
        batch_rows = []
        for j, i in enumerate(members):
            row = dict(index=i, config=plan_.configs[i], **runner.summarize(evals[j], solved[j]))
            row.update(evaluations=evals[j].tolist(), solved=solved[j].tolist())
            batch_rows.append(row)
            rows[i] = row
        write_json_atomic(
            done_file,
            dict(rows=batch_rows, wall_s=result.wall_s, compile_s=result.compile_s),
        )
    ordered = [rows[i] for i in range(len(plan_.configs))]
    write_json_atomic(out / "results.json", dict(spec=spec, rows=ordered, versions=versions()))
    write_text_atomic(out / "results.csv", to_csv(grid, ordered))
    if ckpt.exists():
        ckpt.unlink()
    return ordered


def to_csv(grid: dict, rows: list[dict]) -> str:
    stats = ["mean_evaluations", "median_evaluations", "sd_evaluations", "solved_count", "runs"]
    stats += ["success_rate", "ert"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*grid, *stats, "evaluations"])
    for row in rows:
        evals = " ".join(str(v) for v in row["evaluations"])
        w.writerow([*(row["config"][k] for k in grid), *(row[s] for s in stats), evals])
    return buf.getvalue()
