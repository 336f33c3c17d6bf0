"""One generation's episodes: fitness, evaluation counting and the solve test (Section 5.3).

``evaluate(spec, params, pops, valid, done, env_keys)`` runs every seed's population (S, P, n) as
one flat batch of lanes (``physics.episode.run``; a gymnax task runs per seed) and returns the
fitness (S, P), the evaluations to count (S,), whether the seed solved the task this generation
(S,) and its solver's weights (S, n). ``spec`` is a ``cosyne_jax.solve.SolveSpec``.

Counting (docs/conventions.md): every episode of a valid lane counts, up to and including the
first solver in ask order. With the damping fitness (Table 4) the generation's best network takes
the standard 100,000-step test, which is not counted (as in NEAT's code; the paper does not say).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from physics import cartpole, episode, gymnax_task
from physics import fitness as fitness_lib


def _lane_params(params, members: int):
    """Per-seed physics (S, ...) -> per-lane (S * P, ...); shared physics is left alone."""
    if not cartpole.is_batched(params):
        return params
    return jax.tree.map(lambda x: jnp.repeat(x, members, axis=0), params)


def count(pops, fit, hit, valid):
    """Standard counting: valid rows up to and including the first solver, in ask order."""
    seeds = jnp.arange(pops.shape[0])
    first = jnp.argmax(hit, axis=1)
    counted = jnp.cumsum(valid, axis=1)[seeds, first]
    solved = jnp.any(hit, axis=1)
    evals = jnp.where(solved, counted, jnp.sum(valid, axis=1))
    return jnp.where(valid, fit, -jnp.inf), evals, solved, pops[seeds, first]


def _evaluate_env(spec, params, pops, carry0, valid, env_keys):
    """A gymnax task: one episode per network, then the first to reach the target is verified.

    Per seed, with the seed's own key, so its episodes do not depend on the seeds beside it. The
    first network (in ask order) whose return reaches the target plays ``verify_episodes`` more
    episodes from fresh starts; the run is solved only if their mean return reaches the target
    too (the verification episodes are not counted as evaluations). Otherwise the generation
    counts in full and the run goes on.
    """
    net, task = spec.network, spec.task
    keys = jax.vmap(lambda k: jax.random.split(k))(env_keys)
    run = lambda w, c, k, a: (
        gymnax_task.run(net.apply, w, c, task, params, k, a, chunk=spec.episode_chunk).returns
    )
    returns = jax.vmap(run)(pops, carry0, keys[:, 0], valid)
    hit = (returns >= task.target) & valid
    fit, evals, solved, candidate = count(pops, returns, hit, valid)
    if task.verify_episodes == 0:
        return fit, evals, solved, candidate
    v = task.verify_episodes
    trials = jnp.broadcast_to(candidate[:, None], (*candidate.shape[:1], v, candidate.shape[1]))
    trial_carry = jnp.broadcast_to(carry0[:, :1], (carry0.shape[0], v, *carry0.shape[2:]))
    active = jnp.broadcast_to(solved[:, None], (solved.shape[0], v))
    verified = jnp.mean(jax.vmap(run)(trials, trial_carry, keys[:, 1], active), axis=1)
    verified = solved & (verified >= task.target)
    return fit, jnp.where(verified, evals, jnp.sum(valid, axis=1)), verified, candidate


def evaluate(spec, params, pops, valid, done, env_keys=None):
    """Fitness (S, P), evaluations this generation (S,), solved (S,), solver weights (S, n)."""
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
        return count(pops, fit, hit, valid)
    stats = episode.run(
        net.apply, flat, carry0, task, params, spec.damping_config, active=valid.reshape(-1)
    )
    fit = jnp.where(valid, fitness_lib.damping(stats, spec.damping_variant).reshape(s, p), -jnp.inf)
    champions = pops[jnp.arange(s), jnp.argmax(fit, axis=1)]
    test = episode.run(
        net.apply, champions, carry0[:s], task, seed_params, spec.standard_config, active=~done
    )
    solved = (test.balanced >= task.solve_steps) & ~done
    return fit, jnp.sum(valid, axis=1), solved, champions
