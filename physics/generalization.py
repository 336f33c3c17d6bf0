"""Gruau, Whitley & Pyeatt (1996)'s generalization test, as Stanley's NEAT code runs it.

Not part of the CoSyNE paper's tables; it is the classic robustness check of a 2b solution
(docs/conventions.md). Each of x, x_dot, theta_1, theta_1_dot takes the five
values v in {0.05, 0.25, 0.5, 0.75, 0.95} of its range (5^4 = 625 starts, short pole vertical):

    x0 = 4.32 v - 2.16,  x_dot0 = 2.70 v - 1.35,
    theta_1 = 0.12566304 v - 0.06283152,  theta_1_dot = 0.30019504 v - 0.15009752.

From each start, with the controller's recurrent state reset, the network must keep the system in
bounds for 1,000 decisions; a start counts when at least 999 are balanced (NEAT's
``balanced_sum >= 999``, G07's ``score >= 1000``: the same rule). Passing needs >= 200 of 625.
"""

from __future__ import annotations

import itertools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from physics import cartpole, episode
from physics.tasks import Task

Array = jax.Array

GRID = (0.05, 0.25, 0.5, 0.75, 0.95)
STEPS = 1000
SUCCESS_STEPS = 999
PASS_SCORE = 200
_SCALE = ((4.32, -2.16), (2.70, -1.35), (0.12566304, -0.06283152), (0.30019504, -0.15009752))


def starts(task: Task, dtype=None) -> Array:
    """The 625 start states, shape (625, S), x varying slowest."""
    rows = []
    for vs in itertools.product(GRID, repeat=4):
        s = np.zeros(task.state_size)
        s[:4] = [a * v + b for v, (a, b) in zip(vs, _SCALE, strict=True)]
        rows.append(s)
    return jnp.asarray(np.array(rows), dtype=jnp.zeros((), dtype).dtype)


def score(
    policy: episode.Policy,
    policy_params: Any,
    carry: Any,
    task: Task,
    params: cartpole.Params | None = None,
    *,
    dtype=None,
    chunk: int = 64,
) -> Array:
    """Number of the 625 starts that each of P networks balances for 999+ of 1,000 decisions.

    Args:
      policy: as in ``physics.episode``.
      policy_params: leaves with leading axis P (networks).
      carry: initial carry for one network (broadcast to every start).
      task: the task; its observation and bounds are used.
      params: physics (default: the task's).
    Returns:
      int32 array (P,) of successes out of 625.
    """
    params = task.default_params() if params is None else params
    grid = starts(task, dtype)
    n_starts = grid.shape[0]
    n_nets = int(np.shape(jax.tree.leaves(policy_params)[0])[0])
    tile = lambda x: jnp.repeat(x, n_starts, axis=0)
    flat_params = jax.tree.map(tile, policy_params)
    flat_carry = jax.tree.map(lambda c: jnp.broadcast_to(c, (n_nets * n_starts, *c.shape)), carry)
    config = episode.EpisodeConfig(max_steps=STEPS, chunk=chunk)
    stats = episode.run(
        policy,
        flat_params,
        flat_carry,
        task,
        params,
        config,
        initial_state=jnp.tile(grid, (n_nets, 1)),
    )
    ok = (stats.balanced >= SUCCESS_STEPS).reshape(n_nets, n_starts)
    return jnp.sum(ok, axis=1).astype(jnp.int32)
