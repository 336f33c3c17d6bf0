"""cosyne_jax.solve_spec: the static spec's checks and the per-seed layout of settings."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import cosyne, networks, solve_spec
from physics import tasks

TASK = tasks.make("1a")
NET = networks.for_task(TASK)
STRAT = cosyne.make(NET, 20)


def test_spec_is_hashable_and_checked_on_creation():
    a, b = solve_spec.SolveSpec(STRAT, NET, TASK), solve_spec.SolveSpec(STRAT, NET, TASK)
    assert a == b and hash(a) == hash(b)  # one compilation per spec
    with pytest.raises(ValueError, match="fitness"):
        solve_spec.SolveSpec(STRAT, NET, TASK, fitness="speed")
    with pytest.raises(ValueError, match="episode_chunk"):
        solve_spec.SolveSpec(STRAT, NET, TASK, episode_chunk=0)
    with pytest.raises(TypeError, match="verify"):
        solve_spec.SolveSpec(STRAT, NET, TASK, verify=1)
    with pytest.raises(ValueError, match="strategy evolves"):
        solve_spec.SolveSpec(cosyne.make(networks.SingleLayer(7)), NET, TASK)


def test_episode_configs_follow_the_spec():
    spec = solve_spec.SolveSpec(STRAT, NET, TASK, episode_chunk=32)
    assert spec.standard_config.max_steps == TASK.solve_steps
    assert spec.standard_config.chunk == spec.damping_config.chunk == 32
    assert not spec.is_env


def test_hparams_shared_leaves_are_broadcast_and_per_seed_leaves_kept():
    hp = STRAT.default_params()
    rates = jnp.array([0.1, 0.2, 0.3])
    out = solve_spec.per_seed_hparams(dataclasses.replace(hp, mutation_rate=rates), 3, hp)
    np.testing.assert_array_equal(out.mutation_rate, rates)
    np.testing.assert_array_equal(out.cauchy_scale, np.full(3, hp.cauchy_scale, np.float32))
    with pytest.raises(ValueError, match=r"hyperparameter leaf of shape \(2,\)"):
        solve_spec.per_seed_hparams(dataclasses.replace(hp, mutation_rate=rates[:2]), 3, hp)


def test_a_vector_hyperparameter_of_length_s_stays_shared():
    # e.g. evosax CMA-ES's recombination weights: with as many seeds as weights, a leaf shaped
    # like the default is shared, not read as one value per seed.
    reference = {"weights": jnp.array([0.5, 0.3, 0.2]), "rate": jnp.float32(0.1)}
    out = solve_spec.per_seed_hparams(reference, 3, reference)
    assert out["weights"].shape == (3, 3) and out["rate"].shape == (3,)
    np.testing.assert_array_equal(out["weights"][2], reference["weights"])
    per_seed = {"weights": jnp.ones((3, 3)), "rate": jnp.array([0.1, 0.2, 0.3])}
    kept = solve_spec.per_seed_hparams(per_seed, 3, reference)
    np.testing.assert_array_equal(kept["rate"], per_seed["rate"])
    with pytest.raises(ValueError, match="structure of the strategy's default_params"):
        solve_spec.per_seed_hparams({"weights": reference["weights"]}, 3, reference)


def test_task_defaults_are_recognised_leaf_for_leaf():
    default = TASK.default_params()
    assert solve_spec.are_task_defaults(TASK, default)
    assert not solve_spec.are_task_defaults(TASK, default.replace(gravity=-9.7))
    assert not solve_spec.are_task_defaults(TASK, tasks.make("2a").default_params())


def test_physics_gain_a_seed_axis_only_when_one_leaf_has_it():
    default = TASK.default_params()
    assert solve_spec.per_seed_params(default, 4) is default
    per_seed = solve_spec.per_seed_params(default.replace(gravity=jnp.array([-9.8, -9.7])), 2)
    assert np.shape(per_seed.pole_masses) == (2, 1) and np.shape(per_seed.cart_mass) == (2,)
    np.testing.assert_array_equal(per_seed.gravity, np.array([-9.8, -9.7], np.float32))
