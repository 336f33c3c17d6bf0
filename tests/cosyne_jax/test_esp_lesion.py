"""cosyne_jax.esp_lesion and ESP's lesion test (Gomez 2003; Section 5.2): the rows of a lesion
generation against their definition, and what a test decides (remove a unit, add one, the unit
limits), through the strategy's tell.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from cosyne_jax import esp_lesion
from tests.cosyne_jax.esp_helpers import (
    FR,
    FR_NET,
    HP,
    constant_fitness,
    jitted,
    small,
    start,
    told,
)


def test_rows_mark_the_intact_network_and_one_row_per_active_slot():
    active = jnp.array([True, False, True, True, False])
    evaluate, masks = esp_lesion.rows(active, 12)
    assert evaluate.shape == (12,) and masks.shape == (12, 5)
    # Row 0 intact; row 1 + k lesions slot k, evaluated only for active k; rows past 1 + Z never.
    np.testing.assert_array_equal(
        evaluate, [True, True, False, True, True, False, False, False, False, False, False, False]
    )
    np.testing.assert_array_equal(masks[0], active)
    for k in range(5):
        expected = np.asarray(active).copy()
        expected[k] = False
        np.testing.assert_array_equal(masks[1 + k], expected)
    for r in range(6, 12):
        np.testing.assert_array_equal(masks[r], active)


def test_rows_of_a_one_unit_network():
    evaluate, masks = esp_lesion.rows(jnp.array([True, False, False]), 4)
    np.testing.assert_array_equal(evaluate, [True, True, False, False])
    assert not bool(masks[1].any())  # the only unit lesioned: an empty network


def _to_lesion_test(strategy=FR, b=3, active=None):
    """Flat fitness: a burst at generation b (a gain over -inf), a lesion test due after 2 b."""
    st = start(strategy)
    flat = constant_fitness(strategy)
    for g in range(2 * b - 1):
        st = told(strategy, st, flat, key=g)
        assert not bool(st.lesioning)
    assert int(st.resets) == 1
    st = told(strategy, st, flat, key=2 * b)
    assert bool(st.lesioning) and int(st.resets) == 1
    if active is not None:  # first slots active: row 0 and one row per active unit evaluated
        rows = jnp.arange(strategy.population_size) <= sum(active)
        st = dataclasses.replace(st, active=jnp.asarray(active, bool), evaluate=rows)
    pop, st = jitted(strategy)[1](jax.random.key(5), st, strategy.default_params())
    return pop, st


def _lesion_tell(strategy, pop, st, intact, lesioned, hp=None):
    fit = np.full(strategy.population_size, -np.inf, np.float32)
    fit[0] = intact
    fit[1 : 1 + len(lesioned)] = lesioned
    hp = strategy.default_params() if hp is None else hp
    return jitted(strategy)[2](jax.random.key(6), st, pop, jnp.asarray(fit), hp)


def test_lesion_generation_evaluates_the_best_network_intact_and_without_each_unit():
    pop, st = _to_lesion_test()
    assert np.flatnonzero(np.asarray(st.evaluate)).tolist() == [0, 1, 2, 3]  # 1 + 3 active
    genes, mask = FR_NET.split(np.asarray(pop))
    for r in range(4):
        np.testing.assert_array_equal(genes[r], np.asarray(st.center))
    want = [[1, 1, 1, 0, 0, 0], [0, 1, 1, 0, 0, 0], [1, 0, 1, 0, 0, 0], [1, 1, 0, 0, 0, 0]]
    np.testing.assert_array_equal(mask[:4], want)
    # FR: the output is the first active unit, so lesioning slot 0 hands the output to slot 1.
    carry, y = FR_NET.apply(jnp.asarray(pop[1]), FR_NET.init_carry(), jnp.array([0.3, -0.2, 0.0]))
    assert float(y) == float(carry[1]) and float(carry[0]) == 0.0


def test_lesion_that_keeps_the_fitness_removes_the_unit_then_bursts():
    pop, st = _to_lesion_test()
    new = _lesion_tell(FR, pop, st, 100.0, [30.0, 85.0, 90.0])  # slot 2 is dispensable
    np.testing.assert_array_equal(np.asarray(new.active), [1, 1, 0, 0, 0, 0])
    assert int(new.units_removed) == 1 and int(new.units_added) == 0
    assert int(new.resets) == 2 and not bool(new.lesioning) and bool(new.evaluate.all())
    assert float(new.center_fitness) == 90.0  # the center is now the lesioned network
    assert float(new.phase_best) == -np.inf and int(new.perf_count) == 0
    delta = np.asarray(new.neurons[:2]) - np.asarray(new.center[:2])[:, None, :]
    assert np.median(np.abs(delta)) < 0.6  # burst around the center
    # A threshold above 0.9 keeps the unit: a subpopulation is added instead.
    keep = _lesion_tell(FR, pop, st, 100.0, [30.0, 85.0, 90.0], HP.replace(lesion_threshold=0.95))
    np.testing.assert_array_equal(np.asarray(keep.active), [1, 1, 1, 1, 0, 0])


def test_lesion_that_hurts_adds_a_fresh_subpopulation():
    pop, st = _to_lesion_test()
    new = _lesion_tell(FR, pop, st, 100.0, [10.0, 50.0, 79.0])  # every unit matters
    np.testing.assert_array_equal(np.asarray(new.active), [1, 1, 1, 1, 0, 0])
    assert int(new.units_added) == 1 and int(new.resets) == 2
    fresh = np.asarray(new.neurons[3])
    assert np.abs(fresh).max() <= 6.0 and fresh.std() > 2.0  # random, not burst around anything
    center, old = np.asarray(new.center), np.asarray(st.center)
    np.testing.assert_array_equal(center[3], fresh[0])
    # FR: every unit gets a new random weight from the new unit (gene position 3 + slot 3).
    assert not np.any(center[:3, 6] == old[:3, 6])
    np.testing.assert_array_equal(np.delete(center[:3], 6, axis=1), np.delete(old[:3], 6, axis=1))
    delta = np.asarray(new.neurons[:3]) - center[:3, None, :]
    assert np.median(np.abs(delta)) < 0.6
    assert float(new.center_fitness) == 100.0


def test_unit_limits_min_one_max_units():
    pop, st = _to_lesion_test(active=[1, 0, 0, 0, 0, 0])
    new = _lesion_tell(FR, pop, st, 10.0, [10.0])  # dispensable, but the last unit stays
    np.testing.assert_array_equal(np.asarray(new.active), [1, 1, 0, 0, 0, 0])
    pop, st = _to_lesion_test(active=[1] * 6)
    new = _lesion_tell(FR, pop, st, 10.0, [0.0] * 6)  # indispensable, but no slot is free
    assert bool(new.active.all()) and int(new.units_added) == 0 and int(new.resets) == 2


def test_without_grow_stagnation_only_bursts():
    strategy, _ = small(grow=False)
    st = start(strategy)
    for g in range(9):
        st = told(strategy, st, constant_fitness(strategy), key=g)
        assert not bool(st.lesioning) and bool(st.evaluate.all())
    assert int(st.resets) == 3 and int(st.units_added + st.units_removed) == 0
