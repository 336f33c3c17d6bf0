"""The solve loop: a real solve of task 1a, and the JAX contract (seeds, chunks, retracing)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import cosyne, networks, solve
from physics import tasks

TASK = tasks.make("1a")
NET = networks.for_task(TASK)
STRAT = cosyne.make(NET, 20)
KEYS = solve.seed_keys(0, 4)


@pytest.fixture(scope="module")
def fused():
    return solve.solve(KEYS, STRAT, NET, TASK, max_evaluations=5_000)


def test_small_solve_of_1a(fused):
    ev = np.asarray(fused.evaluations)
    assert bool(fused.solved.all())
    assert np.all(ev >= 1) and np.all(ev < 5_000)
    assert np.all(np.asarray(fused.best_fitness) == TASK.solve_steps + 1)
    # The reported solver really balances 100,000 steps (float64 replay).
    from physics import episode

    with jax.enable_x64(True):
        w = jnp.asarray(np.asarray(fused.best_weights), jnp.float64)
        stats = episode.run(NET.apply, w, jnp.zeros((4, 0)), TASK, TASK.default_params())
    assert np.all(np.asarray(stats.balanced) >= 99_000)


def test_evaluations_count_up_to_first_solver(fused):
    # m = 20 in generation 1, then m + l = 30 per generation until the solver's position.
    ev, gens = np.asarray(fused.evaluations), np.asarray(fused.generations)
    assert np.all(ev > 20 + 30 * (gens - 2))
    assert np.all(ev <= 20 + 30 * (gens - 1))


def test_same_seed_same_numbers_and_no_retrace(fused):
    before = solve.run_jit._cache_size()
    again = solve.solve(KEYS, STRAT, NET, TASK, max_evaluations=5_000)
    assert solve.run_jit._cache_size() == before
    np.testing.assert_array_equal(np.asarray(again.evaluations), np.asarray(fused.evaluations))


def test_seed_batch_equals_python_loop(fused):
    for i in range(2):
        one = solve.solve(KEYS[i : i + 1], STRAT, NET, TASK, max_evaluations=5_000)
        assert int(one.evaluations[0]) == int(fused.evaluations[i])
        np.testing.assert_array_equal(
            np.asarray(one.best_weights[0]), np.asarray(fused.best_weights[i])
        )


def test_chunked_equals_fused(fused):
    seen = []
    chunked = solve.solve(
        KEYS, STRAT, NET, TASK, max_evaluations=5_000, chunk_generations=2, progress=seen.append
    )
    np.testing.assert_array_equal(np.asarray(chunked.evaluations), np.asarray(fused.evaluations))
    np.testing.assert_array_equal(np.asarray(chunked.best_weights), np.asarray(fused.best_weights))
    assert len(seen) >= 2


def test_budget_stops_unsolved_seeds():
    res = solve.solve(KEYS[:2], STRAT, NET, TASK, max_evaluations=25)
    # Generation 1 (20) is under budget, generation 2 (30 more) passes it.
    assert np.all(np.asarray(res.evaluations) <= 50)
    assert np.all(~np.asarray(res.solved) | (np.asarray(res.evaluations) <= 50))


def test_bad_solve_arguments():
    with pytest.raises(ValueError, match="unknown fitness"):
        solve.solve(KEYS, STRAT, NET, TASK, fitness="speed")
    with pytest.raises(ValueError, match="max_evaluations"):
        solve.solve(KEYS, STRAT, NET, TASK, max_evaluations=0)
    with pytest.raises(ValueError, match="num_inputs"):
        solve.solve(KEYS, STRAT, networks.SingleLayer(4), TASK)
    with pytest.raises(ValueError, match="keys"):
        solve.solve(jnp.zeros(3), STRAT, NET, TASK)
    with pytest.raises(ValueError, match="strategy evolves"):
        solve.solve(KEYS, cosyne.make(networks.SingleLayer(7)), NET, TASK)


def test_damping_fitness_solve_counts_whole_generations():
    # Task 1a keeps the test fast; the damping path (1,000-step fitness, then an uncounted
    # 100,000-step test of each generation's best) is the same as for 2b.
    res = solve.solve(KEYS[:2], STRAT, NET, TASK, fitness="damping", max_evaluations=20_000)
    ev, gens = np.asarray(res.evaluations), np.asarray(res.generations)
    assert bool(res.solved.all())
    np.testing.assert_array_equal(ev, 20 + 30 * (gens - 1))  # no partial generation counted
    assert np.all(np.asarray(res.best_fitness) <= 1.0)


def test_per_seed_physics_equal_to_shared_when_equal(fused):
    base = TASK.default_params()
    stacked = jax.tree.map(lambda x: jnp.stack([jnp.asarray(x)] * 4), base)
    res = solve.solve(KEYS, STRAT, NET, TASK, max_evaluations=5_000, params=stacked)
    np.testing.assert_array_equal(np.asarray(res.evaluations), np.asarray(fused.evaluations))


def test_per_seed_physics_change_only_their_seed(fused):
    # Seed 1 gets a heavier cart; the other seeds' runs must not notice.
    base = TASK.default_params()
    masses = jnp.asarray([1.0, 3.0, 1.0, 1.0])
    params = solve.per_seed_params(base.replace(cart_mass=masses), 4)
    res = solve.solve(KEYS, STRAT, NET, TASK, max_evaluations=5_000, params=params)
    ev, ref = np.asarray(res.evaluations), np.asarray(fused.evaluations)
    np.testing.assert_array_equal(ev[[0, 2, 3]], ref[[0, 2, 3]])
    assert ev[1] != ref[1]


def test_inactive_seeds_do_not_run_or_disturb_the_others(fused):
    active = jnp.asarray([True, False, True, False])
    res = solve.solve(KEYS, STRAT, NET, TASK, max_evaluations=5_000, active=active)
    ev = np.asarray(res.evaluations)
    np.testing.assert_array_equal(ev[[1, 3]], [0, 0])
    np.testing.assert_array_equal(ev[[0, 2]], np.asarray(fused.evaluations)[[0, 2]])


def test_bad_per_seed_shapes_are_named():
    hp = STRAT.default_params().replace(mutation_rate=jnp.full((3,), 0.3))
    with pytest.raises(ValueError, match="hyperparameter leaf of shape"):
        solve.prepare(KEYS, solve.SolveSpec(STRAT, NET, TASK), hparams=hp)
    params = TASK.default_params().replace(
        pole_masses=jnp.ones((3, 1)) * 0.1, pole_half_lengths=jnp.ones((3, 1)) * 0.5
    )
    with pytest.raises(ValueError, match="need leading axis 4: pole_masses"):
        solve.prepare(KEYS, solve.SolveSpec(STRAT, NET, TASK), params=params)
    with pytest.raises(ValueError, match="active must have shape"):
        solve.prepare(KEYS, solve.SolveSpec(STRAT, NET, TASK), active=jnp.ones((3,), bool))


def test_solver_check_changes_nothing_when_no_candidate_is_rejected(fused):
    off = solve.solve(KEYS, STRAT, NET, TASK, max_evaluations=5_000, verify=False)
    assert np.all(np.asarray(fused.rejected) == 0) and np.all(np.asarray(off.rejected) == 0)
    np.testing.assert_array_equal(np.asarray(off.evaluations), np.asarray(fused.evaluations))
    np.testing.assert_array_equal(np.asarray(off.best_weights), np.asarray(fused.best_weights))


# Budgets past 1a's first solvers (about 90 evaluations; a few hundred with damping fitness).
@pytest.mark.parametrize("fitness, budget", [("standard", 300), ("damping", 600)])
def test_a_rejected_candidate_lets_the_run_go_on(monkeypatch, fitness, budget):
    from cosyne_jax import evaluation

    # Every candidate fails the check: the runs never solve, each rejection is counted, and
    # the generations it happened in count in full, so the runs spend the whole budget.
    monkeypatch.setattr(evaluation, "balances_alone", lambda spec, p, w: jnp.array(False))
    # Solvers at 2,000 steps: once found they balance every generation, and at 100,000 steps
    # those episodes were most of the suite's time for this test.
    short = tasks.make("1a", solve_steps=2_000)
    spec = solve.SolveSpec(STRAT, NET, short, fitness, episode_chunk=32)  # a program of its own
    run = solve.prepare(KEYS[:2], spec, max_evaluations=budget)
    carry = solve.run_jit(spec, *run.args, jnp.int32(solve.GEN_LIMIT))
    solve.run_jit.clear_cache()
    res = solve.result(carry)
    assert not bool(res.solved.any())
    assert np.all(np.asarray(res.rejected) >= 1)
    ev, gens = np.asarray(res.evaluations), np.asarray(res.generations)
    np.testing.assert_array_equal(ev, 20 + 30 * (gens - 1))
    assert np.all(ev >= budget)


def test_verify_must_be_a_bool():
    with pytest.raises(TypeError, match="verify must be True or False"):
        solve.SolveSpec(STRAT, NET, TASK, verify="yes")


def test_seed_ranges_are_slices_of_one_stream():
    whole = jax.random.key_data(solve.seed_keys(7, 6))
    part = jax.random.key_data(solve.seed_keys(7, 3, first=2))
    np.testing.assert_array_equal(part, whole[2:5])
    far = jax.random.key_data(solve.seed_keys(7, 2, first=10_000))
    assert not np.any(np.all(far[:, None] == whole[None], axis=-1))
    with pytest.raises(ValueError, match="first"):
        solve.seed_keys(0, 2, first=-1)
    with pytest.raises(ValueError, match="num_seeds"):
        solve.seed_keys(0, -1)


def test_the_tasks_own_constants_are_compiled_in_and_others_passed():
    # Passed as arguments, the defaults let 2 of 1,500 long 2b episodes end elsewhere in a
    # batch of 6,000 (measured); compiled in, a run's episodes ignore the batch's size.
    task = tasks.make("2b")
    net = networks.for_task(task)
    spec = solve.SolveSpec(cosyne.make(net, 10), net, task)
    keys = solve.seed_keys(0, 2)
    assert solve.prepare(keys, spec).params is None
    assert solve.prepare(keys, spec, params=task.default_params()).params is None
    heavier = task.default_params().replace(cart_mass=1.5)
    assert solve.prepare(keys, spec, params=heavier).params is heavier
