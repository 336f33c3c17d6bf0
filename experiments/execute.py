"""Compile a solve once (ahead of time, timed apart) and run it in chunks of generations.

``execute`` is where every job of the command line spends its time: it takes a prepared solve
(``cosyne_jax.solve.prepare``), fetches or compiles its program, and runs it with
``cosyne_jax.solve.run_chunks``, calling back after each chunk for progress lines and
checkpoints. ``enable_compilation_cache`` turns on JAX's persistent cache for the command line.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import os
import threading
import time
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from cosyne_jax import solve

_COMPILED: dict = {}
_LOCK = threading.Lock()


def _signature(x):
    dtype = x.dtype if hasattr(x, "dtype") else np.result_type(x)
    return np.shape(x), str(dtype), bool(getattr(x, "weak_type", False))


def compiled(prepared: solve.Prepared):
    """(executable, compile seconds) of the solve's program (``solve.program``) for these
    shapes, compiled once per process.

    A sweep's batches of one group share it, and ``reproduce`` compiles the next cells on a
    second thread while the current one runs; a caller that asks for an executable another
    thread is compiling waits for it instead of compiling it twice.
    """
    import jax.numpy as jnp

    leaves, treedef = jax.tree.flatten(prepared.args)
    key = (prepared.spec, treedef, tuple(_signature(x) for x in leaves))
    with _LOCK:
        future = _COMPILED.get(key)
        owner = future is None
        if owner:
            future = _COMPILED[key] = concurrent.futures.Future()
    if owner:
        t0 = time.perf_counter()
        try:
            fn = solve.program(prepared.spec, prepared.params)
            exe = fn.lower(*prepared.args, jnp.int32(0)).compile()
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
    prepared: solve.Prepared,
    *,
    carry=None,
    chunk_generations: int = 20,
    on_chunk: Callable[[Any, float], None] | None = None,
    compile_only: bool = False,
) -> Run:
    """Compile once and run to the end in chunks of K generations.

    ``carry`` resumes a stopped run (a checkpoint of the same prepared solve);
    ``on_chunk(carry, elapsed)`` is called after each chunk. ``compile_only`` compiles and
    returns without running (to compile ahead on another thread). ``compile_s`` is the XLA
    compile time of the program, whichever thread compiled it.
    """
    carry = prepared.carry if carry is None else carry
    exe, compile_s = compiled(prepared)
    if compile_only:
        return Run(carry, compile_s, 0.0)
    _, hparams, params, budget = prepared.args
    t1 = time.perf_counter()
    report = None if on_chunk is None else lambda c: on_chunk(c, time.perf_counter() - t1)
    advance = lambda c, limit: exe(c, hparams, params, budget, limit)
    carry = solve.run_chunks(advance, carry, chunk_generations, report)
    return Run(carry, compile_s, time.perf_counter() - t1)


def enable_compilation_cache() -> str | None:
    """Turn on JAX's persistent compilation cache for the command line; returns its folder.

    ``COSYNE_JAX_CACHE`` names the folder (default ``~/.cache/cosyne-jax/xla``); ``off`` disables
    it. A ``JAX_COMPILATION_CACHE_DIR`` the user set is left alone. A second run of the same
    cells then loads its programs instead of compiling them.
    """
    choice = os.environ.get("COSYNE_JAX_CACHE", "")
    if choice.lower() == "off":
        return None
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return os.environ["JAX_COMPILATION_CACHE_DIR"]
    folder = os.path.expanduser(choice or "~/.cache/cosyne-jax/xla")
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return folder
