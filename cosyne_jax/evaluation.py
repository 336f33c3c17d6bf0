"""One generation's episodes: fitness, evaluation counting and the solve test (Section 5.3).

``evaluate(spec, params, pops, valid, done, env_keys)`` runs every seed's population (S, P, n) as
one flat batch of lanes (``physics.episode.run``; a gymnax task runs per seed) and returns the
fitness (S, P), the evaluations to count (S,), whether the seed solved the task this generation
(S,) and its solver's weights (S, n). ``spec`` is a ``cosyne_jax.solve.SolveSpec``.

Counting (docs/conventions.md): every episode of a valid lane counts, up to and including the
first solver in ask order. With the damping fitness (Table 4) the generation's best network takes
the standard 100,000-step test, which is not counted (as in NEAT's code; the paper does not say).

The solver check (``SolveSpec.verify``, on by default): a network that balances 100,000 steps in
the batch is a solver only once it balances them again alone (a batch of one, as ``cosyne-jax
replay`` runs it) in float64 from the start state. A float32 batch can keep a network on the
edge of balance alive by one pattern of rounding; the paper's simulator is double precision. The
candidates of a generation are checked in ask order until one passes, each rejected candidate is
counted (``rejected``), and if none passes the whole generation counts and the run goes on. The
check's episodes are not counted as evaluations (they repeat an episode already counted).
Physics constants that equal the task's defaults in the run's precision are replaced by their
exact float64 values; other constants are widened as they are.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from physics import cartpole, episode, gymnax_task
from physics import fitness as fitness_lib


def _lane_params(params, members: int):
    """Per-seed physics (S, ...) -> per-lane (S * P, ...); shared physics is left alone."""
    if not cartpole.is_batched(params):
        return params
    return jax.tree.map(lambda x: jnp.repeat(x, members, axis=0), params)


def count(pops, fit, first, valid):
    """Counting: valid rows up to and including row ``first`` (-1: none, all valid rows count).

    Returns the fitness with invalid rows at -inf, evaluations (S,), solved (S,) and the solver's
    weights (S, n).
    """
    seeds = jnp.arange(pops.shape[0])
    solved = first >= 0
    at = jnp.maximum(first, 0)
    counted = jnp.cumsum(valid, axis=1)[seeds, at]
    evals = jnp.where(solved, counted, jnp.sum(valid, axis=1))
    return jnp.where(valid, fit, -jnp.inf), evals, solved, pops[seeds, at]


def first_hit(hit):
    """The first True column of each row (S,), or -1 where there is none."""
    return jnp.where(jnp.any(hit, axis=1), jnp.argmax(hit, axis=1), -1)


def _exact_params(task, params):
    """``params`` in float64, constants equal to the task's defaults (at their own precision)
    replaced by the exact float64 defaults. Call under ``jax.enable_x64(True)``."""
    default = task.default_params()

    def leaf(x, d):
        x = jnp.asarray(x)
        d = jnp.broadcast_to(jnp.asarray(d, jnp.float64), x.shape)
        return jnp.where(x == d.astype(x.dtype), d, x.astype(jnp.float64))

    return jax.tree.map(leaf, params, default)


def balances_alone(spec, params, weights) -> jax.Array:
    """Whether one network (n,) balances the task's 100,000 steps alone, in float64.

    ``params``: the physics of its seed (shared constants, pole arrays (N,)).
    """
    net, task = spec.network, spec.task
    with jax.enable_x64(True):
        f64 = jnp.float64
        w = jnp.asarray(weights, f64)[None]
        carry = net.init_carry(f64)[None]
        config = dataclasses.replace(spec.standard_config, compaction="none")
        stats = episode.run(
            net.apply, w, carry, task, _exact_params(task, params), config, dtype=f64
        )
        return stats.balanced[0] >= task.solve_steps


def verify(spec, params, pops, hit):
    """The first candidate per seed (in ask order) that passes the float64 check alone.

    ``pops`` (S, K, n) and ``hit`` (S, K): a generation's networks and which balanced in the
    batch; ``params`` per seed or shared. Returns (index (S,), -1 where none passed; rejected
    (S,), the candidates before it, or all of them, that failed). Candidates are checked one
    at a time, so a generation without any costs nothing.
    """
    s = pops.shape[0]
    per_seed = cartpole.is_batched(params)

    def cond(c):
        tried, chosen, _ = c
        return jnp.any(hit & ~tried & (chosen < 0)[:, None])

    def body(c):
        tried, chosen, rejected = c
        todo = hit & ~tried & (chosen < 0)[:, None]
        seed = jnp.argmax(jnp.any(todo, axis=1))
        member = jnp.argmax(todo[seed])
        seed_params = jax.tree.map(lambda x: x[seed], params) if per_seed else params
        ok = balances_alone(spec, seed_params, pops[seed, member])
        return (
            tried.at[seed, member].set(True),
            chosen.at[seed].set(jnp.where(ok, member, -1)),
            rejected.at[seed].add((~ok).astype(jnp.int32)),
        )

    init = (jnp.zeros(hit.shape, bool), jnp.full((s,), -1, jnp.int32), jnp.zeros((s,), jnp.int32))
    _, chosen, rejected = jax.lax.while_loop(cond, body, init)
    return chosen, rejected


def _evaluate_env(spec, params, pops, carry0, valid, env_keys):
    """A gymnax task: one episode per network, then the first to reach the target is verified.

    Per seed, with the seed's own key, so its episodes do not depend on the seeds beside it. The
    first network (in ask order) whose return reaches the target plays ``verify_episodes`` more
    episodes from fresh starts; the run is solved only if their mean return reaches the target
    too (the verification episodes are not counted as evaluations). Otherwise the generation
    counts in full, the candidate counts as rejected and the run goes on.
    """
    net, task = spec.network, spec.task
    keys = jax.vmap(lambda k: jax.random.split(k))(env_keys)
    run = lambda w, c, k, a: (
        gymnax_task.run(net.apply, w, c, task, params, k, a, chunk=spec.episode_chunk).returns
    )
    returns = jax.vmap(run)(pops, carry0, keys[:, 0], valid)
    first = first_hit((returns >= task.target) & valid)
    fit, evals, solved, candidate = count(pops, returns, first, valid)
    none = jnp.zeros(solved.shape, jnp.int32)
    if task.verify_episodes == 0 or not spec.verify:
        return fit, evals, solved, candidate, none
    v = task.verify_episodes
    trials = jnp.broadcast_to(candidate[:, None], (*candidate.shape[:1], v, candidate.shape[1]))
    trial_carry = jnp.broadcast_to(carry0[:, :1], (carry0.shape[0], v, *carry0.shape[2:]))
    active = jnp.broadcast_to(solved[:, None], (solved.shape[0], v))
    verified = jnp.mean(jax.vmap(run)(trials, trial_carry, keys[:, 1], active), axis=1)
    verified = solved & (verified >= task.target)
    evals = jnp.where(verified, evals, jnp.sum(valid, axis=1))
    return fit, evals, verified, candidate, (solved & ~verified).astype(jnp.int32)


def evaluate(spec, params, pops, valid, done, env_keys=None):
    """One generation of every seed.

    Returns fitness (S, P), evaluations to count (S,), solved (S,), the solver's weights (S, n)
    and the candidate solvers rejected by the check (S,).
    """
    s, p, n = pops.shape
    net, task = spec.network, spec.task
    carry0 = jnp.broadcast_to(net.init_carry(), (s, p, *net.init_carry().shape))
    if spec.is_env:
        return _evaluate_env(spec, params, pops, carry0, valid, env_keys)
    seed_params, params = params, _lane_params(params, p)
    flat, carry0 = pops.reshape(s * p, n), carry0.reshape(s * p, *carry0.shape[2:])
    if spec.fitness == "standard":
        stats = episode.run(
            net.apply, flat, carry0, task, params, spec.standard_config, active=valid.reshape(-1)
        )
        fit = fitness_lib.standard(stats).reshape(s, p)
        hit = (stats.balanced >= task.solve_steps).reshape(s, p) & valid
        if not spec.verify:
            return (*count(pops, fit, first_hit(hit), valid), jnp.zeros((s,), jnp.int32))
        first, rejected = verify(spec, seed_params, pops, hit)
        return (*count(pops, fit, first, valid), rejected)
    stats = episode.run(
        net.apply, flat, carry0, task, params, spec.damping_config, active=valid.reshape(-1)
    )
    fit = jnp.where(valid, fitness_lib.damping(stats, spec.damping_variant).reshape(s, p), -jnp.inf)
    champions = pops[jnp.arange(s), jnp.argmax(fit, axis=1)]
    test = episode.run(
        net.apply, champions, carry0[:s], task, seed_params, spec.standard_config, active=~done
    )
    solved = (test.balanced >= task.solve_steps) & ~done
    rejected = jnp.zeros((s,), jnp.int32)
    if spec.verify:
        first, rejected = verify(spec, seed_params, champions[:, None], solved[:, None])
        solved = first >= 0
    return fit, jnp.sum(valid, axis=1), solved, champions, rejected
