"""A generation's counting and the float64 solver check (cosyne_jax.evaluation)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import cosyne, evaluation, networks, solve
from physics import cartpole, episode, tasks

TASK = tasks.make("1a")
NET = networks.for_task(TASK)
SPEC = solve.SolveSpec(cosyne.make(NET, 20), NET, TASK)


@pytest.fixture(scope="module")
def solver():
    res = solve.solve(solve.seed_keys(3, 1), SPEC.strategy, NET, TASK, max_evaluations=5_000)
    assert bool(res.solved[0])
    return np.asarray(res.best_weights[0])


def test_first_hit_and_count_follow_ask_order():
    hit = jnp.array([[False, True, True], [False, False, False], [True, False, False]])
    first = evaluation.first_hit(hit)
    np.testing.assert_array_equal(first, [1, -1, 0])
    valid = jnp.array([[True, True, True], [True, False, True], [False, True, True]])
    pops = jnp.arange(3 * 3 * 2, dtype=jnp.float32).reshape(3, 3, 2)
    fit = jnp.ones((3, 3))
    fit_out, evals, solved, weights = evaluation.count(pops, fit, first, valid)
    # Up to and including the first solver; all valid rows where there is none; row 0 of seed 2
    # was not valid, so its count is 0 up to it.
    np.testing.assert_array_equal(evals, [2, 2, 0])
    np.testing.assert_array_equal(solved, [True, False, True])
    np.testing.assert_array_equal(weights[0], pops[0, 1])
    np.testing.assert_array_equal(fit_out[1], [1.0, -np.inf, 1.0])


def test_exact_params_restores_float64_defaults_and_widens_the_rest():
    params32 = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), TASK.default_params())
    params32 = params32.replace(gravity=jnp.float32(-9.81))
    with jax.enable_x64(True):
        out = evaluation._exact_params(TASK, params32)
        assert out.cart_friction.dtype == jnp.float64
        assert float(out.cart_friction) == 0.0005  # exact, not float32's 0.000500000024
        assert float(out.tau) == 0.01
        np.testing.assert_array_equal(out.pole_half_lengths, [0.5])
        assert float(out.gravity) == float(np.float32(-9.81))  # a non-default is widened


def _replay(weights):
    """cosyne-jax replay's float64 episode of one network, outside any jit."""
    with jax.enable_x64(True):
        w = jnp.asarray(weights, jnp.float64)[None]
        stats = episode.run(
            NET.apply, w, jnp.zeros((1, 0)), TASK, TASK.default_params(), dtype=jnp.float64
        )
    return int(stats.balanced[0])


def test_balances_alone_agrees_with_the_float64_replay(solver):
    check = jax.jit(lambda p, w: evaluation.balances_alone(SPEC, p, w))
    params = TASK.default_params()
    assert bool(check(params, solver)) and _replay(solver) >= TASK.solve_steps
    weak = np.asarray(solver) * np.float32(0.05)
    assert _replay(weak) < TASK.solve_steps
    assert not bool(check(params, weak))
    # Different physics (a 4 m pole) is a different task: the check uses the run's constants.
    heavy = params.replace(pole_half_lengths=np.array([2.0]), pole_masses=np.array([1.0]))
    assert bool(check(heavy, solver)) == (_replay_with(solver, heavy) >= TASK.solve_steps)


def _replay_with(weights, params):
    with jax.enable_x64(True):
        w = jnp.asarray(weights, jnp.float64)[None]
        return int(episode.run(NET.apply, w, jnp.zeros((1, 0)), TASK, params).balanced[0])


@pytest.mark.parametrize("per_seed", [False, True])
def test_verify_takes_the_first_candidate_that_passes(solver, per_seed):
    weak = solver * np.float32(0.05)
    pops = jnp.asarray(
        np.stack([[weak, solver, solver], [solver, solver, weak], [weak, weak, solver]])
    )
    hit = jnp.array([[True, True, True], [False, False, False], [True, True, False]])
    params = TASK.default_params()
    if per_seed:
        params = cartpole.broadcast(params, 3)
    chosen, rejected = jax.jit(lambda p, x, h: evaluation.verify(SPEC, p, x, h))(params, pops, hit)
    # Seed 0: the weak network is rejected, the solver behind it passes; seed 1 had no
    # candidate (its solvers were not hits, so they are not looked at); seed 2: both rejected.
    np.testing.assert_array_equal(chosen, [1, -1, -1])
    np.testing.assert_array_equal(rejected, [1, 0, 2])


def _every_network_family():
    """One (strategy, network, task) per network class any method evolves, on a task it is for."""
    from cosyne_jax import cmaes, cne, ep, esp, rwg, sane

    seen, out = set(), []
    builds = [(m.make, t, {}) for m in (rwg, cne, esp, sane, cmaes) for t in ("1a", "1b", "2b")]
    builds += [(ep.make, "2a", {}), (cmaes.make, "2b", {"network": "hidden"})]
    builds += [(rwg.make, "1b", {"network": "esp"}), (sane.make, "2b", {})]
    for make, name, options in builds:
        task = tasks.make(name)
        strategy, net = make(task, **options)
        key = (type(net).__name__, name[0], getattr(net, "num_hidden", None))
        if key not in seen:
            seen.add(key)
            out.append(pytest.param(strategy, net, task, id=f"{type(net).__name__}-{name}"))
    return out


@pytest.mark.parametrize(("strategy", "net", "task"), _every_network_family())
def test_the_check_lowers_for_every_network_family(strategy, net, task):
    # The check traces the network under jax.enable_x64 inside a float32 program: an integer
    # index there (a[argmax(mask)] in the recurrent neuron network) failed to lower, and every
    # ESP / CNE / SANE run on 1b and 2b stopped at its first compile.
    spec = solve.SolveSpec(strategy, net, task)
    weights = jnp.zeros((net.num_weights,), jnp.float32)
    check = jax.jit(lambda p, w: evaluation.balances_alone(spec, p, w))
    check.lower(task.default_params(), weights)
