"""One experiment cell (task x fitness x method x settings) from names to a compiled, chunked run.

The command line (``solve``, ``reproduce``, ``sweep``) and the notebooks share this vocabulary:
settings are named as the ``solve`` flags are (``mutation_rate``, ``stagnation_gens``,
``subpop_size``, ...), physics constants by their meaning (``short_pole_half_length``), and a method
is ``"cosyne"`` or ``"evosax:<Strategy>"``. Settings split into *static* ones (they change shapes
or code: one compilation each) and *traced* ones (hyperparameters and physics constants: a grid of
them runs as one compiled program with a leading seed axis).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from experiments import paper
from physics import _validate

FITNESSES = ("standard", "damping")
ROWS = {
    "1a": ("1a", "standard"),
    "1b": ("1b", "standard"),
    "2a": ("2a", "standard"),
    "2b": ("2b", "standard"),
    "2b-damping": ("2b", "damping"),
}
# Static settings (each value compiles its own program) and their defaults.
STATIC = {
    "network": "one-unit",
    "subpop_size": None,  # the paper's m: 20 for one pole, 30 for two
    "loop": "g07",
    "stagnation": "restart",
    "permutation": "all",
    "population_size": None,  # evosax lambda: 4 + floor(3 ln n)
}
STATIC_CHOICES = {
    "network": ("one-unit", "hidden-output"),
    "loop": ("g07", "paper"),
    "stagnation": ("restart", "burst", "none"),
    "permutation": ("all", "eq1"),
}
COSYNE_TRACED = {
    "mutation_rate": "mutation_rate",
    "cauchy_scale": "cauchy_scale",
    "cauchy_cut": "cauchy_cut",
    "init_range": "init_range",
    "burst_scale": "burst_scale",
    "stagnation_gens": "stagnation",
}
# Physics constants: name -> (Params field, pole index or None for a scalar).
PHYSICS = {
    "cart_mass": ("cart_mass", None),
    "gravity": ("gravity", None),
    "cart_friction": ("cart_friction", None),
    "pole_friction": ("pole_friction", None),
    "long_pole_half_length": ("pole_half_lengths", 0),
    "long_pole_mass": ("pole_masses", 0),
    "short_pole_half_length": ("pole_half_lengths", 1),
    "short_pole_mass": ("pole_masses", 1),
}


@dataclasses.dataclass(frozen=True)
class Cell:
    """What to run: a row of the paper's tables, a method, and settings by name."""

    task: str = "2b"
    fitness: str = "standard"
    method: str = "cosyne"
    static: dict = dataclasses.field(default_factory=dict)
    traced: dict = dataclasses.field(default_factory=dict)
    damping_variant: str = "state"
    preset: str = "default"  # cosyne.PRESETS: default, paper, g07, algorithm2

    def __post_init__(self):
        _validate.check_choice("task", self.task, ("1a", "1b", "2a", "2b"))
        _validate.check_choice("fitness", self.fitness, FITNESSES)
        _validate.check_choice("damping_variant", self.damping_variant, ("state", "observation"))
        check_method(self.method)
        from cosyne_jax import cosyne

        _validate.check_choice("preset", self.preset, tuple(cosyne.PRESETS))
        for name, value in self.static.items():
            _validate.check_choice("setting", name, tuple(STATIC))
            if value is None:
                continue
            if name in STATIC_CHOICES:
                _validate.check_choice(name, value, STATIC_CHOICES[name])
            else:
                _validate.check_int(name, value, minimum=2 if name == "population_size" else 4)

    @property
    def row(self) -> str:
        return self.task + ("-damping" if self.fitness == "damping" else "")

    def setting(self, name: str):
        """A static setting: the cell's own, else its preset's, else the global default."""
        from cosyne_jax import cosyne

        if self.static.get(name) is not None:
            return self.static[name]
        return cosyne.PRESETS[self.preset]["switches"].get(name, STATIC[name])

    def replace(self, **changes) -> Cell:
        return dataclasses.replace(self, **changes)


def check_method(method: str) -> str:
    if method == "cosyne":
        return method
    if method.startswith("evosax:") and len(method) > len("evosax:"):
        from cosyne_jax import evosax_adapter

        name = method.split(":", 1)[1]
        if name not in evosax_adapter.available():
            raise ValueError(
                f"unknown method {method!r}: evosax strategies are "
                + ", ".join(evosax_adapter.available())
            )
        return method
    raise ValueError(f"unknown method {method!r}: use 'cosyne' or 'evosax:<Strategy>'")


def traced_names(method: str) -> tuple[str, ...]:
    """The names a grid may vary without recompiling, for this method."""
    hp = tuple(COSYNE_TRACED) if method == "cosyne" else ("init_range", *_evosax_fields(method))
    return (*hp, *PHYSICS)


def _evosax_fields(method: str) -> tuple[str, ...]:
    from cosyne_jax import evosax_adapter

    es = evosax_adapter.EvosaxStrategy(method.split(":", 1)[1], 5, 8)
    return tuple(f.name for f in dataclasses.fields(es.default_params().inner))


def build(cell: Cell):
    """(strategy, network, task) for a cell (static settings only)."""
    from cosyne_jax import cosyne, evosax_adapter, networks
    from physics import tasks

    task = tasks.make(cell.task)
    net = networks.for_task(task, cell.setting("network"))
    if cell.method == "cosyne":
        m = cell.setting("subpop_size") or paper.SUBPOP_SIZE[cell.task]
        strategy = cosyne.make(
            net,
            m,
            loop=cell.setting("loop"),
            stagnation=cell.setting("stagnation"),
            permutation=cell.setting("permutation"),
        )
    else:
        strategy = evosax_adapter.make(
            net, cell.method.split(":", 1)[1], cell.setting("population_size")
        )
    return strategy, net, task


def hyperparameters(strategy, cell: Cell, values: dict | None = None):
    """The strategy's hyperparameters with the cell's (or ``values``') traced overrides."""
    values = cell.traced if values is None else values
    hp_values = {k: v for k, v in values.items() if k not in PHYSICS}
    allowed = traced_names(cell.method)
    for name in hp_values:
        if name not in allowed:
            raise ValueError(
                f"unknown hyperparameter {name!r} for {cell.method}; known: "
                + ", ".join(n for n in allowed if n not in PHYSICS)
            )
    if cell.method == "cosyne":
        from cosyne_jax import cosyne

        _, preset_hp = cosyne.preset(cell.preset)
        changes = preset_hp | {COSYNE_TRACED[k]: v for k, v in hp_values.items()}
        return strategy.default_params().replace(**changes)
    init_range = hp_values.pop("init_range", 0.0)
    return strategy.default_params(init_range=init_range, **hp_values)


def physics_params(task, values: dict):
    """The task's physics constants with overrides by name (validated by ``Params``)."""
    params = task.default_params()
    changes: dict[str, Any] = {}
    for name, value in values.items():
        if name not in PHYSICS:
            continue
        field, pole = PHYSICS[name]
        if pole is None:
            changes[field] = float(value)
            continue
        if pole >= task.num_poles:
            raise ValueError(f"{name} needs a two-pole task; {task.name} has one pole")
        arr = np.array(changes.get(field, getattr(params, field)), np.float64)
        arr[pole] = float(value)
        changes[field] = arr
    if not changes:
        return params
    try:
        return params.replace(**changes)
    except ValueError as err:
        given = ", ".join(f"{k}={v}" for k, v in values.items() if k in PHYSICS)
        raise ValueError(f"physics setting(s) {given}: {err}") from None


_COMPILED: dict = {}
_LOCK = threading.Lock()


def _signature(x):
    dtype = x.dtype if hasattr(x, "dtype") else np.result_type(x)
    return np.shape(x), str(dtype), bool(getattr(x, "weak_type", False))


def _compiled(spec, carry, hps, params, budget):
    """(executable, compile seconds) of ``run_jit`` for these shapes, compiled once per process.

    A sweep's batches of one group share it, and ``reproduce`` compiles the next cells on a
    second thread while the current one runs; a caller that asks for an executable another
    thread is compiling waits for it instead of compiling it twice.
    """
    import jax
    import jax.numpy as jnp

    from cosyne_jax import solve

    args = (carry, hps, params, budget)
    leaves, treedef = jax.tree.flatten(args)
    key = (spec, treedef, tuple(_signature(x) for x in leaves))
    with _LOCK:
        future = _COMPILED.get(key)
        owner = future is None
        if owner:
            future = _COMPILED[key] = concurrent.futures.Future()
    if owner:
        t0 = time.perf_counter()
        try:
            exe = solve.run_jit.lower(spec, *args, jnp.int32(0)).compile()
        except BaseException as err:
            with _LOCK:
                del _COMPILED[key]
            future.set_exception(err)
            raise
        future.set_result((exe, time.perf_counter() - t0))
    return future.result()


@dataclasses.dataclass
class Run:
    """A finished (or stopped) batch of runs: the carry and how long it took."""

    carry: Any
    compile_s: float
    wall_s: float


def execute(
    keys,
    strategy,
    network,
    task,
    *,
    fitness: str,
    max_evaluations: int,
    hparams,
    params=None,
    damping_variant: str = "state",
    active=None,
    carry=None,
    chunk_generations: int = 20,
    on_chunk: Callable[[Any, float], None] | None = None,
    compile_only: bool = False,
) -> Run:
    """Compile once (ahead of time, timed apart) and run in chunks of K generations.

    ``carry`` resumes a stopped run (a checkpoint of the same spec); ``on_chunk(carry, elapsed)``
    is called after each chunk, for progress lines and checkpoints. ``compile_only`` compiles and
    returns without running (to compile ahead on another thread). ``compile_s`` is the XLA
    compile time of the program, whichever thread compiled it.
    """
    import jax.numpy as jnp

    from cosyne_jax import solve

    spec, fresh, hps, params, budget = solve.prepare(
        keys,
        strategy,
        network,
        task,
        fitness=fitness,
        max_evaluations=max_evaluations,
        hparams=hparams,
        params=params,
        damping_variant=damping_variant,
        active=active,
    )
    carry = fresh if carry is None else carry
    compiled, compile_s = _compiled(spec, carry, hps, params, budget)
    if compile_only:
        return Run(carry, compile_s, 0.0)
    t1 = time.perf_counter()
    while bool(jnp.any(~carry.done)):
        limit = jnp.int32(min(int(carry.loop_count) + chunk_generations, solve.GEN_LIMIT))
        carry = compiled(carry, hps, params, budget, limit)
        if on_chunk is not None:
            on_chunk(carry, time.perf_counter() - t1)
    return Run(carry, compile_s, time.perf_counter() - t1)


def summarize(evals, solved) -> dict:
    """Paper-style statistics of one cell, with ERT (COCO: all evaluations / successes)."""
    evals, solved = np.asarray(evals), np.asarray(solved, bool)
    ok = evals[solved]
    return dict(
        mean_evaluations=float(evals.mean()),
        mean_evaluations_solved=float(ok.mean()) if ok.size else None,
        median_evaluations=float(np.median(evals)),
        sd_evaluations=float(evals.std(ddof=1)) if evals.size > 1 else 0.0,
        max_evaluations=int(evals.max()),
        solved_count=int(solved.sum()),
        runs=int(evals.size),
        success_rate=float(solved.mean()),
        ert=float(evals.sum() / solved.sum()) if solved.any() else None,
    )


def enable_compilation_cache() -> str | None:
    """Turn on JAX's persistent compilation cache for the command line; returns its folder.

    ``COSYNE_JAX_CACHE`` names the folder (default ``~/.cache/cosyne-jax/xla``); ``off`` disables
    it. A ``JAX_COMPILATION_CACHE_DIR`` the user set is left alone. A second run of the same
    cells then loads its programs instead of compiling them.
    """
    import os

    import jax

    choice = os.environ.get("COSYNE_JAX_CACHE", "")
    if choice.lower() == "off":
        return None
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return os.environ["JAX_COMPILATION_CACHE_DIR"]
    folder = os.path.expanduser(choice or "~/.cache/cosyne-jax/xla")
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return folder
