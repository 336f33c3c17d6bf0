"""Batched episodes that stop early and whose cost follows the live lanes.

A policy is any function ``policy(policy_params, carry, observation) -> (carry, output)`` for one
controller, ``output`` a scalar in (0, 1) that the task maps to a force (Section 5.3). ``run``
simulates one flat batch of B lanes (callers flatten seeds x members into it) until every lane has
failed or reached the cap:

* the time loop is a ``lax.while_loop`` over fixed-length ``lax.scan`` chunks;
* between chunks the live lanes are compacted, so one lane balancing 100,000 steps in a batch of
  2,048 costs about as much as that lane alone. Two ways, one choice per backend
  (``EpisodeConfig.compaction``): on an accelerator the live lanes are gathered into the smallest
  of a few static power-of-two batch sizes ("buckets": one wide batch, one compiled copy of the
  dynamics per size); on the CPU they are packed first and simulated in groups of 16, 4 or 1
  lanes ("groups": three copies of the dynamics whatever the batch, so a solve compiles in about
  half the time, and runs no slower, because a CPU step costs nearly the same per lane at 16
  lanes as at 1,024). A CPU batch wider than ``group_batch`` (a sweep's) first runs as wide
  batches halving with the live lanes, where XLA spreads a step over the cores, and goes to
  groups below ``group_batch`` live lanes. Either way the index is a ``lax.switch`` operand,
  never vmapped.

A non-finite state or output fails the lane at that step; it never crashes or poisons the batch.
Only per-lane statistics come back; ``trajectory`` records one episode when it is wanted.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from physics import _validate, cartpole, xla_cpu
from physics.tasks import SOLVE_STEPS, Task

Array = jax.Array
Policy = Callable[[Any, Any, Array], tuple[Any, Array]]

JIGGLE_MODES = ("none", "state", "observation")
COMPACTIONS = ("auto", "buckets", "groups")
GROUP_OVERHEAD = 1  # a group step's fixed cost, in lane steps ("groups" compaction, measured)
JIGGLE_WINDOW = 100  # Gruau et al.'s damping term looks at the last 100 steps


@dataclasses.dataclass(frozen=True)
class EpisodeConfig:
    """Static episode settings.

    Attributes:
      max_steps: the cap on decisions per episode (100,000 solves a task; 1,000 for damping).
      chunk: decisions per ``lax.scan`` chunk between early-exit and compaction checks.
      jiggle: what the damping fitness needs recorded: ``"none"``; ``"state"`` (post-action
        |x| + |x_dot| + |theta_1| + |theta_1_dot| of each in-bounds step, Gruau/NEAT); or
        ``"observation"`` (sum of |first four inputs| before each decision, G07's variant).
      min_bucket: the smallest compacted batch size.
      bucket_factor: ratio between successive compacted batch sizes (a power of two >= 2).
      compact: gather live lanes into smaller batches after each chunk (off: plain early exit).
      compaction: how live lanes are gathered: ``"buckets"`` (the live lanes as one batch of the
        smallest of a few static sizes, ``min_bucket`` and ``bucket_factor``: wide batches for an
        accelerator, one compiled copy of the dynamics per size), ``"groups"`` (the live lanes
        packed first and simulated a group of ``group_sizes[i]`` lanes at a time: a few copies
        whatever the batch, for the CPU, where a step costs about the same per lane at any
        width above a few lanes), or ``"auto"`` (groups on the CPU backend when
        ``physics.xla_cpu`` is in effect, else buckets).
      group_sizes: the group widths, widest first, each dividing the widest; after each repacking
        the one with the least estimated cost for the live lanes is used (``GROUP_OVERHEAD``).
      group_batch: with ``"groups"``, a batch of more lanes first runs as wide batches while
        its live lanes fill them (B, then the powers of two below it down to the smallest that
        is at least ``group_batch``; the group loop takes the lanes of that last size): on a
        wide batch XLA spreads each step over the CPU's cores, which a group loop does not.
      unroll: decisions per iteration of the chunk's ``lax.scan`` loop (``chunk`` must be a
        multiple); larger values cut the loop's per-step overhead, which dominates small batches.
    """

    max_steps: int = SOLVE_STEPS
    chunk: int = 64
    jiggle: str = "none"
    min_bucket: int = 1
    bucket_factor: int = 4
    compact: bool = True
    unroll: int = 1
    compaction: str = "auto"
    group_sizes: tuple[int, ...] = (16, 4, 1)
    group_batch: int = 2048

    def __post_init__(self):
        _validate.check_int("max_steps", self.max_steps, minimum=1)
        _validate.check_int("chunk", self.chunk, minimum=1)
        _validate.check_int("min_bucket", self.min_bucket, minimum=1)
        _validate.check_int("bucket_factor", self.bucket_factor, minimum=2)
        _validate.check_choice("jiggle", self.jiggle, JIGGLE_MODES)
        _validate.check_int("unroll", self.unroll, minimum=1)
        _validate.check_choice("compaction", self.compaction, COMPACTIONS)
        sizes = self.group_sizes
        if (
            not isinstance(sizes, tuple)
            or not sizes
            or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in sizes)
            or list(sizes) != sorted(set(sizes), reverse=True)
            or any(sizes[0] % w for w in sizes)
        ):
            raise ValueError(
                "group_sizes must be a non-empty tuple of distinct positive ints, widest first, "
                f"each dividing the first, got {sizes!r}"
            )
        _validate.check_int("group_batch", self.group_batch, minimum=1)
        if self.group_batch < sizes[0]:
            raise ValueError(
                f"group_batch ({self.group_batch}) must be at least the widest group size "
                f"({sizes[0]})"
            )
        if self.chunk % self.unroll:
            raise ValueError(f"chunk ({self.chunk}) must be a multiple of unroll ({self.unroll})")


@dataclasses.dataclass(frozen=True)
class EpisodeStats:
    """Per-lane results, each of shape (B,).

    Attributes:
      balanced: decisions after which the system was still in bounds (t). The standard fitness is
        ``balanced + 1`` (the failing decision counted; a survivor of K decisions gets K + 1).
      failed: the lane left the bounds (or went non-finite) before the cap.
      jiggle: sum of the last ``JIGGLE_WINDOW`` recorded damping terms (0 when not recorded).
      recorded: how many damping terms were recorded.
    """

    balanced: Array
    failed: Array
    jiggle: Array
    recorded: Array


jax.tree_util.register_dataclass(
    EpisodeStats, data_fields=["balanced", "failed", "jiggle", "recorded"], meta_fields=[]
)


def bucket_sizes(batch: int, min_bucket: int, factor: int = 2) -> tuple[int, ...]:
    """Static batch sizes live lanes are compacted into: B, then powers of `factor` below it."""
    sizes = [batch]
    size = 1
    while size * factor < batch:
        size *= factor
    while size >= min_bucket:
        if size < sizes[-1]:
            sizes.append(size)
        size //= factor
    return tuple(sizes)


def _lane_step(policy, task, config, shared_params, lane, _):
    """One decision for one lane; a lane that is done is carried through unchanged."""
    state, carry = lane["state"], lane["carry"]
    params = lane["params"] if shared_params is None else shared_params
    obs = task.observe(state)
    new_carry, y = policy(lane["policy_params"], carry, obs)
    y = jnp.asarray(y, state.dtype).reshape(())
    force = task.output_to_force(y)
    safe_force = jnp.where(jnp.isfinite(force), force, 0.0)
    nxt = cartpole.decision(params, state, safe_force)
    ok = task.in_bounds(nxt) & jnp.isfinite(y)
    live = ~lane["done"]
    advance = live & ok
    out = dict(lane)
    out["balanced"] = lane["balanced"] + advance.astype(jnp.int32)
    out["failed"] = lane["failed"] | (live & ~ok)
    out["done"] = lane["done"] | out["failed"] | (out["balanced"] >= config.max_steps)
    out["state"] = jnp.where(advance, nxt, state)
    out["carry"] = jax.tree.map(lambda a, b: jnp.where(advance, a, b), new_carry, carry)
    if config.jiggle != "none":
        if config.jiggle == "state":
            term, record = jnp.sum(jnp.abs(nxt[:4])), advance
        else:
            term, record = jnp.sum(jnp.abs(obs[:4])), live
        slot = lane["recorded"] % JIGGLE_WINDOW
        buf = lane["window"]
        out["window"] = buf.at[slot].set(jnp.where(record, term.astype(buf.dtype), buf[slot]))
        out["recorded"] = lane["recorded"] + record.astype(jnp.int32)
    return out, None


def resolve_compaction(config: EpisodeConfig) -> str:
    """``"buckets"`` or ``"groups"``: what ``run`` does with this config here."""
    if config.compaction != "auto":
        return config.compaction
    # Groups pay only where XLA compiles a group's chunk loop whole (physics.xla_cpu); without
    # that setting they run about 3x slower than buckets.
    cpu = jax.default_backend() == "cpu"
    return "groups" if cpu and xla_cpu.in_effect() else "buckets"


def _chunk(policy, task, config, shared_params, lanes):
    """Run `config.chunk` decisions on a batch of lanes (vmapped over lanes)."""

    def one(lane):
        step = lambda ln, x: _lane_step(policy, task, config, shared_params, ln, x)
        return jax.lax.scan(step, lane, None, length=config.chunk, unroll=config.unroll)[0]

    return jax.vmap(one)(lanes)


def _live(ln):
    return jnp.sum(~ln["done"]).astype(jnp.int32)


def _run_buckets(chunk, lanes, sizes, last=None):
    """Run to the end, live lanes gathered into the smallest static size that holds them.

    ``last``, if given, runs the lanes of the smallest size to the end in its own way.
    """
    batch = sizes[0]
    size_arr = jnp.asarray(sizes, jnp.int32)

    def branch(i):
        k = sizes[i]
        floor = sizes[i + 1] if i + 1 < len(sizes) else 0

        def keep_going(ln):
            # Stay in this bucket until its lanes would fit the next smaller one.
            n_live = _live(ln)
            return (n_live > 0) & (n_live > floor)

        def run_bucket(ln):
            if last is not None and i == len(sizes) - 1:
                return last(ln)
            return jax.lax.while_loop(keep_going, chunk, ln)

        if k == batch:
            return run_bucket

        def compacted(ln):
            sel = jnp.argsort(ln["done"], stable=True)[:k]  # live lanes first
            sub = run_bucket(jax.tree.map(lambda x: x[sel], ln))
            return jax.tree.map(lambda x, s: x.at[sel].set(s), ln, sub)

        return compacted

    branches = [branch(i) for i in range(len(sizes))]

    def body(ln):
        if len(branches) == 1:
            return branches[0](ln)
        index = jnp.sum(size_arr >= _live(ln)) - 1  # smallest bucket holding every live lane
        return jax.lax.switch(index, branches, ln)

    return jax.lax.while_loop(lambda ln: jnp.any(~ln["done"]), body, lanes)


def _run_groups(chunk, lanes, batch, widths):
    """Run to the end, live lanes packed first and simulated in groups of a few static widths.

    The lanes are padded to whole groups of the widest width (padding lanes are done from the
    start) and carry their original index. After each repacking the width of least estimated
    cost is chosen, and chunks run over the first ceil(live / width) groups until the live lanes
    would fit one group fewer (or, with fewer live lanes than the widest group, until one more
    lane finishes). The dynamics are compiled once per width, whatever the batch.
    """
    widest = widths[0]
    padded = -(-batch // widest) * widest

    def pad(x, fill):
        extra = jnp.broadcast_to(fill, (padded - batch, *x.shape[1:])).astype(x.dtype)
        return jnp.concatenate([x, extra]) if padded > batch else x

    lanes = jax.tree.map(lambda x: pad(x, x[0]), lanes)
    lanes["done"] = pad(lanes["done"][:batch], True)
    lanes["index"] = jnp.arange(padded, dtype=jnp.int32)
    width_arr = jnp.asarray(widths, jnp.int32)

    def branch(width):
        def run_width(ln):
            n_live = _live(ln)
            needed = (n_live + width - 1) // width
            # Repack once one group fewer would do; below one widest group, at every finished
            # lane (a narrower width may then be cheaper; few lanes are left to finish).
            floor = jnp.where(n_live > widest, (needed - 1) * width, n_live - 1)

            def one_group(g, ln):
                start = g * width
                sub = jax.tree.map(lambda x: jax.lax.dynamic_slice_in_dim(x, start, width), ln)
                sub = chunk(sub)
                return jax.tree.map(
                    lambda x, s: jax.lax.dynamic_update_slice_in_dim(x, s, start, 0), ln, sub
                )

            return jax.lax.while_loop(
                lambda ln: _live(ln) > floor,
                lambda ln: jax.lax.fori_loop(0, needed, one_group, ln),
                ln,
            )

        return run_width

    branches = [branch(w) for w in widths]

    def repack(ln):
        order = jnp.argsort(ln["done"], stable=True)  # live lanes first
        ln = jax.tree.map(lambda x: x[order], ln)
        if len(branches) == 1:
            return branches[0](ln)
        # The width with the least estimated cost: a group step costs about GROUP_OVERHEAD + w
        # lane steps (measured on the CPU, 2b network: 0.15 us + 0.15 us per lane).
        groups = (_live(ln) + width_arr - 1) // width_arr
        index = jnp.argmin(groups * (GROUP_OVERHEAD + width_arr))
        return jax.lax.switch(index, branches, ln)

    lanes = jax.lax.while_loop(lambda ln: jnp.any(~ln["done"]), repack, lanes)
    inverse = jnp.argsort(lanes.pop("index"))
    return jax.tree.map(lambda x: x[inverse][:batch], lanes)


def run(
    policy: Policy,
    policy_params: Any,
    carry: Any,
    task: Task,
    params: cartpole.Params,
    config: EpisodeConfig = EpisodeConfig(),
    *,
    initial_state: Array | None = None,
    active: Array | None = None,
    dtype=None,
) -> EpisodeStats:
    """Simulate a flat batch of B episodes to failure or to ``config.max_steps``.

    Args:
      policy: ``(policy_params, carry, observation) -> (carry, output)`` for one controller.
      policy_params: pytree whose leaves have leading axis B.
      carry: the policy's initial carry, leaves with leading axis B (reset state per episode).
      task: the task (observation, bounds, force mapping).
      params: physics constants, shared (pole arrays of shape (N,)) or per lane ((B, N)).
      config: static episode settings.
      initial_state: (S,) or (B, S); the task's initial state when omitted.
      active: bool (B,); inactive lanes are not simulated and report 0 balanced, not failed.
      dtype: simulation dtype when `initial_state` is not given (default: JAX's default float).
    Returns:
      EpisodeStats with fields of shape (B,).
    """
    leaves = jax.tree.leaves(policy_params)
    if not leaves:
        raise ValueError("policy_params must have at least one array leaf with a batch axis")
    batch = int(np.shape(leaves[0])[0]) if np.ndim(leaves[0]) else 0
    if batch < 1 or any(np.ndim(x) == 0 or np.shape(x)[0] != batch for x in leaves):
        raise ValueError("every policy_params leaf needs the same leading batch axis B >= 1")
    if any(np.ndim(x) == 0 or np.shape(x)[0] != batch for x in jax.tree.leaves(carry)):
        raise ValueError(f"every carry leaf needs the leading batch axis B = {batch}")
    if not isinstance(task, Task):
        raise TypeError(f"task must be a physics.tasks.Task, got {type(task).__name__}")
    if params.num_poles != task.num_poles:
        raise ValueError(
            f"params has {params.num_poles} pole(s), task {task.name} needs {task.num_poles}"
        )
    size = task.state_size
    if initial_state is None:
        dtype = jnp.zeros((), dtype).dtype
        state0 = jnp.broadcast_to(task.initial_state(dtype), (batch, size))
    else:
        state0 = jnp.asarray(initial_state)
        if state0.shape not in ((size,), (batch, size)):
            raise ValueError(
                f"initial_state must have shape ({size},) or ({batch}, {size}), got {state0.shape}"
            )
        if not jnp.issubdtype(state0.dtype, jnp.floating):
            state0 = state0.astype(jnp.zeros((), dtype).dtype)
        state0 = jnp.broadcast_to(state0, (batch, size))
    float_dtype = state0.dtype
    shared = np.ndim(params.pole_masses) == 1
    if not shared and np.shape(params.pole_masses)[0] != batch:
        raise ValueError(f"per-lane params need leading axis B = {batch}")
    act = jnp.ones((batch,), bool) if active is None else jnp.asarray(active, bool)
    if act.shape != (batch,):
        raise ValueError(f"active must have shape ({batch},), got {act.shape}")

    lanes = dict(
        state=state0,
        carry=carry,
        policy_params=policy_params,
        balanced=jnp.zeros((batch,), jnp.int32),
        failed=jnp.zeros((batch,), bool),
        done=~act,
    )
    if not shared:
        # Scalar constants may be shared or per lane; give every leaf the lane axis.
        lanes["params"] = jax.tree.map(
            lambda x: (
                jnp.broadcast_to(x, (batch, *np.shape(x)[1:]))
                if np.ndim(x)
                else jnp.broadcast_to(x, (batch,))
            ),
            params,
        )
    if config.jiggle != "none":
        lanes["window"] = jnp.zeros((batch, JIGGLE_WINDOW), float_dtype)
        lanes["recorded"] = jnp.zeros((batch,), jnp.int32)
    shared_params = params if shared else None
    chunk = lambda sub: _chunk(policy, task, config, shared_params, sub)

    mode = resolve_compaction(config)
    if not config.compact:
        lanes = _run_buckets(chunk, lanes, (batch,))
    elif mode == "groups" and batch > config.group_batch:
        sizes = bucket_sizes(batch, config.group_batch, 2)
        grouped = lambda ln: _run_groups(chunk, ln, sizes[-1], config.group_sizes)
        lanes = _run_buckets(chunk, lanes, sizes, grouped)
    elif mode == "groups":
        lanes = _run_groups(chunk, lanes, batch, config.group_sizes)
    else:
        sizes = bucket_sizes(batch, config.min_bucket, config.bucket_factor)
        lanes = _run_buckets(chunk, lanes, sizes)
    if config.jiggle != "none":
        jiggle, recorded = jnp.sum(lanes["window"], axis=-1), lanes["recorded"]
    else:
        jiggle, recorded = jnp.zeros((batch,), float_dtype), jnp.zeros((batch,), jnp.int32)
    return EpisodeStats(lanes["balanced"], lanes["failed"], jiggle, recorded)


def trajectory(
    policy: Policy,
    policy_params: Any,
    carry: Any,
    task: Task,
    params: cartpole.Params,
    steps: int,
    *,
    initial_state: Array | None = None,
    dtype=None,
) -> dict[str, Array]:
    """Record one episode of `steps` decisions (a full-length masked ``lax.scan``).

    Returns ``states`` (steps + 1, S) with the initial state first, ``forces`` (steps,), and
    ``alive`` (steps,): True where the state after that decision was in bounds and every earlier
    one was too. After a failure the state is held.
    """
    steps = _validate.check_int("steps", steps, minimum=1)
    s0 = (
        task.initial_state(jnp.zeros((), dtype).dtype)
        if initial_state is None
        else jnp.asarray(initial_state)
    )
    if s0.shape != (task.state_size,):
        raise ValueError(f"initial_state must have shape ({task.state_size},), got {s0.shape}")

    def body(c, _):
        state, pc, alive = c
        obs = task.observe(state)
        new_pc, y = policy(policy_params, pc, obs)
        force = task.output_to_force(jnp.asarray(y, state.dtype).reshape(()))
        safe = jnp.where(jnp.isfinite(force), force, 0.0)
        nxt = cartpole.decision(params, state, safe)
        ok = alive & task.in_bounds(nxt) & jnp.isfinite(force)
        state = jnp.where(ok, nxt, state)
        pc = jax.tree.map(lambda a, b: jnp.where(ok, a, b), new_pc, pc)
        return (state, pc, ok), (state, force, ok)

    _, (states, forces, alive) = jax.lax.scan(
        body, (s0, carry, jnp.array(True)), None, length=steps
    )
    return dict(states=jnp.concatenate([s0[None], states]), forces=forces, alive=alive)
