"""One XLA CPU setting that halves the cost of an episode step: compile small loops whole.

XLA's CPU runtime runs a loop body as a sequence of separately dispatched kernels, about 50 for
one control step of the two-pole cart (two RK4 steps of four derivatives each, the network, the
bounds test). With a few lanes that dispatch, not the arithmetic, is the cost. XLA compiles a
``while`` loop whose buffers total less than ``xla_cpu_small_while_loop_byte_threshold`` bytes
into one function instead; the default threshold leaves the episode's chunk loop out. Raising it
to 100 kB takes in the chunk loop of a group of lanes (``physics.episode``, "groups") and nothing
that is large: a lone cart's step goes from about 1.0 to 0.5 us
(``python benchmarks/physics_throughput.py``), a 2b solve's run time about halves.

XLA reads ``XLA_FLAGS`` once, when JAX starts its CPU backend, so this must run before the first
JAX computation: ``import physics`` (and so ``import cosyne_jax``) calls :func:`apply` at import.
Set ``COSYNE_JAX_XLA_TUNING=off`` to leave ``XLA_FLAGS`` alone; a value the user gave for the
threshold is never changed. :func:`in_effect` says whether the setting holds in this process
(``physics.episode`` picks its CPU compaction by it). The setting changes how XLA emits code, not
what it computes: float32 results can differ in the last bits from a run without it.
"""

from __future__ import annotations

import os
import sys

OPTION = "xla_cpu_small_while_loop_byte_threshold"
THRESHOLD = 100_000  # bytes
_EXTRA = "--xla_backend_extra_options="
_state = {"in_effect": False}


def with_threshold(flags: str, threshold: int = THRESHOLD) -> str:
    """``flags`` (an ``XLA_FLAGS`` value) with the small-loop threshold added, unless it is set.

    The threshold is one of XLA's backend extra options (a comma-separated ``key=value`` list);
    an existing ``--xla_backend_extra_options`` flag gets it appended, otherwise one is added.
    """
    tokens = flags.split()
    for i, token in enumerate(tokens):
        if token.startswith(_EXTRA):
            options = token[len(_EXTRA) :]
            if any(o.split("=", 1)[0] == OPTION for o in options.split(",")):
                return flags
            tokens[i] = token + ("," if options else "") + f"{OPTION}={threshold}"
            return " ".join(tokens)
    return " ".join([*tokens, f"{_EXTRA}{OPTION}={threshold}"])


def _backend_started() -> bool:
    # JAX keeps its started backends in a private dict; if that ever moves, assume not started.
    bridge = sys.modules.get("jax._src.xla_bridge")
    return bool(getattr(bridge, "_backends", None))


def _threshold_set(flags: str) -> bool:
    return any(
        token.startswith(_EXTRA)
        and any(o.split("=", 1)[0] == OPTION for o in token[len(_EXTRA) :].split(","))
        for token in flags.split()
    )


def apply() -> bool:
    """Add the threshold to ``os.environ["XLA_FLAGS"]`` if JAX's backend has not started yet.

    Returns :func:`in_effect`. Does nothing when ``COSYNE_JAX_XLA_TUNING=off`` or when a JAX
    computation already ran in this process (XLA has read its flags by then).
    """
    if os.environ.get("COSYNE_JAX_XLA_TUNING", "").lower() in ("off", "0", "false", "no"):
        _state["in_effect"] = False
    elif _backend_started():
        _state["in_effect"] = _state["in_effect"] or _threshold_set(os.environ.get("XLA_FLAGS", ""))
    else:
        os.environ["XLA_FLAGS"] = with_threshold(os.environ.get("XLA_FLAGS", ""))
        _state["in_effect"] = True
    return _state["in_effect"]


def in_effect() -> bool:
    """Whether XLA's CPU backend compiles small loops whole in this process (as far as known)."""
    return _state["in_effect"]
