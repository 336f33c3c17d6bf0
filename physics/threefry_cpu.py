"""Threefry compiled as straight-line code on the CPU: the same random bits, a fraction of the
compile time.

Every random draw of the strategies (``jax.random.uniform``, ``randint``, ``split``, ...) is one
Threefry-2x32 hash (Salmon et al. 2011, "Parallel random numbers: as easy as 1, 2, 3"): 20
rounds of 32-bit add, rotate and xor in five groups of four, with a key injection after each
group. JAX lowers it on the CPU as a five-trip ``while`` loop over one group (on accelerators,
straight-line). On XLA's CPU backend that loop, not the arithmetic, is what costs: measured on
this project's 2-core machine, one core, JAX 0.10.2 (``python benchmarks/prng_compile.py``),
the loop form against the straight-line form of the same rounds:

* ``jax.random.bits`` of (100, 20): 0.59 s against 0.06 s to compile; ``randint`` of (1000, 9)
  1.51 s against 0.21 s; a uniform of 100,000 runs in 0.59 ms against 0.29 ms;
* a whole 2b solve program (five runs): ESP 27.1 s against 12.7 s to compile, CoSyNE 8.2 s
  against 5.3 s, CNE within noise (11.7 / 12.2 s); the runs took the same evaluations and time.

A strategy's generation holds a few dozen such draws (breeding, mutation, bursts, the lesion
test), and each loop is compiled on its own, so this is most of the compile time of a
neuron-level baseline. The straight-line form is JAX's own (``use_rolled_loops=False``, what it
emits for GPUs); only where it is emitted changes, so every draw keeps its bits (checked
against the published test vectors and against JAX's loop form in
``tests/physics/test_threefry_cpu.py``).

``import physics`` calls :func:`apply`; it registers that lowering for the CPU platform, for
every program lowered afterwards. It touches private JAX modules, so where they have moved
(another JAX) it does nothing and :func:`in_effect` says so. ``COSYNE_JAX_THREEFRY=loop`` keeps
JAX's loop form (for comparisons), and ``COSYNE_JAX_XLA_TUNING=off`` (the switch of
``physics.xla_cpu``) leaves JAX as installed.
"""

from __future__ import annotations

import functools
import inspect
import os

from physics import xla_cpu

_state = {"in_effect": False}


def _jax_parts():
    """JAX's Threefry primitive, its lowering function and the MLIR registry, or None."""
    try:
        from jax._src.interpreters import mlir
        from jax._src.random import threefry2x32 as threefry
    except ImportError:
        return None
    primitive = getattr(threefry, "threefry2x32_p", None)
    lowering = getattr(threefry, "_threefry2x32_lowering", None)
    if primitive is None or lowering is None:
        return None
    try:
        if "use_rolled_loops" not in inspect.signature(lowering).parameters:
            return None
    except (TypeError, ValueError):
        return None
    if not hasattr(mlir, "register_lowering") or not hasattr(mlir, "lower_fun"):
        return None
    return primitive, lowering, mlir


def apply() -> bool:
    """Lower Threefry straight-line on the CPU from now on; returns :func:`in_effect`."""
    if xla_cpu.turned_off() or os.environ.get("COSYNE_JAX_THREEFRY", "").lower() == "loop":
        return _state["in_effect"]
    if _state["in_effect"]:
        return True
    parts = _jax_parts()
    if parts is None:
        return False
    primitive, lowering, mlir = parts
    straight = functools.partial(lowering, use_rolled_loops=False)
    rule = mlir.lower_fun(straight, multiple_results=True)
    mlir.register_lowering(primitive, rule, platform="cpu")
    _state["in_effect"] = True
    return True


def in_effect() -> bool:
    """Whether this process lowers Threefry straight-line on the CPU."""
    return _state["in_effect"]
