"""Fitness measures of the paper's pole-balancing experiments (Section 5.3, Table 4).

* ``standard``: decisions until failure, the failing one counted, capped; a network that survives
  K = 100,000 decisions scores K + 1 and solves the task.
* ``damping``: Gruau, Whitley & Pyeatt (1996)'s fitness for task 2b, 0.1 f1 + 0.9 f2 over a
  1,000-step episode, where f1 = t / 1000 and f2 = 0.75 / (sum of the last 100 "jiggle" terms)
  once t >= 100 (0 before). The paper's written sum has 101 terms; every code uses 100, and so do we
  (docs/conventions.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from physics import checks
from physics.episode import JIGGLE_WINDOW, EpisodeConfig, EpisodeStats

Array = jax.Array

FITNESSES = ("standard", "damping")
DAMPING_STEPS = 1000
DAMPING_VARIANTS = ("state", "observation")


def standard(stats: EpisodeStats) -> Array:
    """Decisions until failure (failing one counted); survivors of K decisions get K + 1."""
    return (stats.balanced + 1).astype(jnp.float32)


def damping(stats: EpisodeStats, variant: str = "state") -> Array:
    """Gruau et al.'s damping fitness from a 1,000-step episode run with ``damping_config``.

    ``variant="state"`` (default; Gruau and NEAT): t counts in-bounds steps and the jiggle terms are
    |x| + |x_dot| + |theta_1| + |theta_1_dot| of the true post-action state. ``"observation"``
    (G07): t counts decisions made, failing one included, and the terms are the first four network
    inputs before each decision.
    """
    checks.check_choice("damping variant", variant, DAMPING_VARIANTS)
    t = stats.balanced if variant == "state" else stats.balanced + stats.failed.astype(jnp.int32)
    t = t.astype(jnp.float32)
    f1 = t / DAMPING_STEPS
    jiggle = stats.jiggle.astype(jnp.float32)
    full = (t >= JIGGLE_WINDOW) & (stats.recorded >= JIGGLE_WINDOW)
    f2 = jnp.where(full, 0.75 / jnp.where(full, jiggle, 1.0), 0.0)
    return 0.1 * f1 + 0.9 * f2


def damping_config(variant: str = "state", **overrides) -> EpisodeConfig:
    """The episode settings the damping fitness needs (1,000 steps, jiggle recorded)."""
    checks.check_choice("damping variant", variant, DAMPING_VARIANTS)
    return EpisodeConfig(**{"max_steps": DAMPING_STEPS, "jiggle": variant, **overrides})
