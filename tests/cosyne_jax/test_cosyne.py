"""The CoSyNE strategy (Algorithm 2, G07 loop): init / ask / tell against their definitions."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import cosyne, networks

NET = networks.FullyRecurrent(4, 2)  # 12 weights, two 6-weight neuron segments


def strategy(**kw):
    return cosyne.make(NET, kw.pop("m", 20), **kw)


def test_init_shapes_and_first_generation():
    s = strategy()
    hp = s.default_params().replace(init_range=10.0)  # the paper's U[-10, 10]
    st = s.init(jax.random.key(0), hp)
    assert st.population.shape == (30, 12)  # m + l = 20 + 10
    assert int(st.evaluate.sum()) == 20  # generation 1 evaluates the m initial networks
    assert not bool(st.has_fitness.any())
    assert 9.0 < float(jnp.abs(st.population).max()) <= 10.0


def test_ask_permutes_only_entries_with_fitness():
    s = strategy()
    hp = s.default_params()
    st = s.init(jax.random.key(0), hp)
    fit = jnp.arange(30.0)
    st = s.tell(jax.random.key(1), st, st.population, fit, hp)
    before = np.asarray(st.population)
    pop, st2 = s.ask(jax.random.key(2), st, hp)
    after = np.asarray(pop)
    has = np.asarray(st.has_fitness)
    assert has.sum() == 20 and not has[20:].any()
    np.testing.assert_array_equal(after[~has], before[~has])  # new offspring are not moved
    for i in range(12):  # each subpopulation is a permutation of itself
        assert sorted(after[has, i]) == sorted(before[has, i])
    assert not np.array_equal(after[has], before[has])
    # Columns are permuted independently: rows are not moved as whole networks.
    moved_rows = {tuple(r) for r in after[has]} & {tuple(r) for r in before[has]}
    assert len(moved_rows) < 5
    np.testing.assert_array_equal(np.asarray(st2.population), after)


def test_tell_keeps_best_m_and_breeds_from_top_quarter():
    s = strategy()
    hp = s.default_params().replace(mutation_rate=0.0)
    st = s.init(jax.random.key(0), hp)
    st = cosyne.CosyneState(**{**st.__dict__, "evaluate": jnp.ones(30, bool)})
    fit = jax.random.permutation(jax.random.key(5), 30).astype(jnp.float32)
    new = s.tell(jax.random.key(1), st, st.population, fit, hp)
    order = np.argsort(-np.asarray(fit), kind="stable")
    ranked = np.asarray(st.population)[order]
    np.testing.assert_array_equal(np.asarray(new.population[:20]), ranked[:20])
    np.testing.assert_array_equal(np.asarray(new.fitness[:20]), np.asarray(fit)[order][:20])
    kids = np.asarray(new.population[20:])
    parents = ranked[:5]
    for k in kids:  # every child gene is the same position of one of the 5 parents
        assert all(np.any(parents[:, i] == k[i]) for i in range(12))
    assert float(new.best_fitness) == 29.0
    np.testing.assert_array_equal(np.asarray(new.best_weights), ranked[0])


def test_mutation_rate_and_parents_untouched():
    s = strategy(m=40)
    hp = s.default_params().replace(cauchy_scale=0.3)  # the paper's alpha
    st = s.init(jax.random.key(0), hp)
    st = cosyne.CosyneState(**{**st.__dict__, "evaluate": jnp.ones(60, bool)})
    fit = jnp.arange(60.0)[::-1]  # already sorted: ranked == population
    hp0 = hp.replace(mutation_rate=0.0)
    base = s.tell(jax.random.key(1), st, st.population, fit, hp0)
    mut = s.tell(jax.random.key(1), st, st.population, fit, hp)
    changed = np.asarray(base.population != mut.population)
    assert not changed[:10].any()  # the nb = 10 parents are never mutated
    rate = changed[10:].mean()
    assert rate == pytest.approx(0.3, abs=0.04)
    d = np.asarray(mut.population - base.population)[changed]
    assert np.all(np.abs(d) <= 10.0 + 1e-5)
    assert np.median(np.abs(d)) == pytest.approx(0.3, rel=0.25)  # |Cauchy(0.3)| median = 0.3


def test_nan_fitness_is_worst():
    s = strategy()
    hp = s.default_params().replace(mutation_rate=0.0)
    st = s.init(jax.random.key(0), hp)
    st = cosyne.CosyneState(**{**st.__dict__, "evaluate": jnp.ones(30, bool)})
    fit = jnp.ones(30).at[0].set(jnp.nan).at[1].set(5.0)
    new = s.tell(jax.random.key(1), st, st.population, fit, hp)
    np.testing.assert_array_equal(np.asarray(new.population[0]), np.asarray(st.population[1]))
    assert float(new.best_fitness) == 5.0
    assert not np.any(np.all(np.asarray(new.population[:20]) == np.asarray(st.population[0]), 1))


def test_paper_loop_replaces_least_fit():
    s = strategy(loop="algorithm2")
    hp = s.default_params().replace(mutation_rate=0.0)
    st = s.init(jax.random.key(0), hp)
    assert st.population.shape == (20, 12) and bool(st.evaluate.all())
    fit = jnp.arange(20.0)
    new = s.tell(jax.random.key(1), st, st.population, fit, hp)
    ranked = np.asarray(st.population)[::-1]
    np.testing.assert_array_equal(np.asarray(new.population[:10]), ranked[:10])
    assert not bool(new.has_fitness[10:].any())  # 10 offspring replaced the 10 least fit


@pytest.mark.parametrize("mode", ["restart", "burst"])
def test_stagnation_resets_population(mode):
    s = strategy(stagnation=mode)
    hp = s.default_params().replace(stagnation_gens=3)
    st = s.init(jax.random.key(0), hp)
    tell = jax.jit(s.tell)
    for g in range(4):
        pop, st = s.ask(jax.random.key(10 + g), st, hp)
        st = tell(jax.random.key(g), st, pop, jnp.ones(30), hp)
    # Generation 1 improves on -inf, then 3 flat generations trigger the reset.
    assert int(st.resets) == 1 and not bool(st.has_fitness.any())
    if mode == "burst":
        spread = np.median(np.abs(np.asarray(st.population - st.best_weights[None, :])))
        assert spread < 0.2  # best-ever + Cauchy(0.05)
    else:
        assert float(jnp.abs(st.population).max()) > 5.0


def test_tell_jit_equals_nojit():
    s = strategy(permutation="eq1")
    hp = s.default_params()
    st = s.init(jax.random.key(0), hp)
    fit = jnp.arange(30.0)
    a = s.tell(jax.random.key(1), st, st.population, fit, hp)
    b = jax.jit(s.tell)(jax.random.key(1), st, st.population, fit, hp)
    chex.assert_trees_all_close(a, b, rtol=1e-5, atol=1e-5)  # tan may fuse differently
    pa, _ = s.ask(jax.random.key(2), a, hp)
    pb, _ = jax.jit(s.ask)(jax.random.key(2), b, hp)
    chex.assert_trees_all_close(pa, pb, rtol=1e-5, atol=1e-5)


def test_hparams_vmap_for_sweeps():
    s = strategy()
    rates = jnp.array([0.0, 0.3, 1.0])
    hp = s.default_params().replace(mutation_rate=rates)
    hp = jax.tree.map(lambda x: jnp.broadcast_to(x, (3,)), hp)
    st = jax.vmap(s.init, (None, 0))(jax.random.key(0), hp)
    assert st.population.shape == (3, 30, 12)
    pops, st = jax.vmap(s.ask, (None, 0, 0))(jax.random.key(1), st, hp)
    st = cosyne.CosyneState(**{**st.__dict__, "evaluate": jnp.ones((3, 30), bool)})
    fit = jnp.broadcast_to(jnp.arange(30.0)[::-1], (3, 30))
    new = jax.vmap(s.tell, (None, 0, 0, 0, 0))(jax.random.key(2), st, pops, fit, hp)
    changed = np.asarray(new.population[:, 7:20] != pops[:, 7:20]).mean(axis=(1, 2))
    assert changed[0] == 0.0 and 0.15 < changed[1] < 0.45 and changed[2] == 1.0


# Variants beyond the paper (issue 13) ------------------------------------------------------


def _evaluated(s, hp):
    st = s.init(jax.random.key(0), hp)
    return cosyne.CosyneState(**{**st.__dict__, "evaluate": jnp.ones(30, bool)})


def test_offspring_first_holds_the_same_networks_in_another_order():
    fit = jax.random.permutation(jax.random.key(5), 30).astype(jnp.float32)
    rows = {}
    for order in cosyne.ORDERS:
        s = strategy(order=order)
        hp = s.default_params().replace(mutation_rate=0.0)
        st = _evaluated(s, hp)
        rows[order] = s.tell(jax.random.key(1), st, st.population, fit, hp)
    a, b = rows["survivors-first"], rows["offspring-first"]
    # The same survivors and children (same keys), the offspring rows moved to the front.
    np.testing.assert_array_equal(np.asarray(b.population[10:]), np.asarray(a.population[:20]))
    np.testing.assert_array_equal(np.asarray(b.population[:10]), np.asarray(a.population[20:]))
    np.testing.assert_array_equal(np.asarray(b.has_fitness), np.arange(30) >= 10)
    # The parents (the top quarter) are now rows 10-14, and they stay unmutated.
    order = np.argsort(-np.asarray(fit), kind="stable")
    s = strategy(order="offspring-first")
    st = _evaluated(s, s.default_params())
    b = s.tell(jax.random.key(1), st, st.population, fit, s.default_params())
    np.testing.assert_array_equal(
        np.asarray(b.population[10:15]), np.asarray(st.population)[order][:5]
    )
    # ask then permutes the survivors only, and hands the offspring out first.
    pop, _ = s.ask(jax.random.key(2), b, s.default_params())
    np.testing.assert_array_equal(np.asarray(pop[:10]), np.asarray(b.population[:10]))


def test_self_adapted_scales_travel_with_their_entries():
    s = strategy(mutation="self-adaptive")
    hp = s.default_params()
    st = s.init(jax.random.key(0), hp)
    assert st.scales.shape == (30, 12) and bool(jnp.all(st.scales == hp.cauchy_scale))
    assert strategy().init(jax.random.key(0), hp).scales.shape == (30, 0)
    # Tag every entry's scale with its value, then check that ask moves the two together.
    st = s.tell(jax.random.key(1), _evaluated(s, hp), st.population, jnp.arange(30.0), hp)
    tagged = cosyne.CosyneState(**{**st.__dict__, "scales": st.population + 1000.0})
    pop, asked = s.ask(jax.random.key(2), tagged, hp)
    np.testing.assert_array_equal(np.asarray(asked.scales), np.asarray(pop) + 1000.0)
    assert not np.array_equal(np.asarray(pop), np.asarray(st.population))


def test_self_adaptation_mutates_scales_log_normally_where_weights_mutate():
    s = strategy(m=40, mutation="self-adaptive")
    hp = s.default_params().replace(scale_learning_rate=0.5)
    st = s.init(jax.random.key(0), hp)
    st = cosyne.CosyneState(**{**st.__dict__, "evaluate": jnp.ones(60, bool)})
    fit = jnp.arange(60.0)[::-1]  # already sorted
    new = s.tell(jax.random.key(1), st, st.population, fit, hp)
    moved = np.asarray(
        new.population
        != s.tell(
            jax.random.key(1), st, st.population, fit, hp.replace(mutation_rate=0.0)
        ).population
    )
    ratio = np.asarray(new.scales) / hp.cauchy_scale
    np.testing.assert_array_equal(ratio[~moved], 1.0)  # unmutated entries keep their scale
    logs = np.log(ratio[moved])
    assert logs.std() == pytest.approx(0.5, rel=0.15) and abs(logs.mean()) < 0.1
    assert not moved[:10].any()  # parents keep weights and scales


def test_a_restart_resets_the_self_adapted_scales():
    s = strategy(mutation="self-adaptive")
    hp = s.default_params().replace(stagnation_gens=1)
    st = _evaluated(s, hp)
    st = cosyne.CosyneState(
        **{**st.__dict__, "scales": st.scales * 7.0, "reset_best": jnp.float32(100.0)}
    )
    new = s.tell(jax.random.key(1), st, st.population, jnp.zeros(30), hp)
    assert int(new.resets) == 1
    np.testing.assert_array_equal(np.asarray(new.scales), hp.cauchy_scale)


def _forced_restart(s, st, hp):
    """One tell that restarts: the reference best is out of reach and patience is 1."""
    st = cosyne.CosyneState(**{**st.__dict__, "reset_best": jnp.float32(1e9)})
    p = s.population_size
    return s.tell(jax.random.key(7), st, st.population, jnp.zeros(p), hp)


def test_a_growing_subpopulation_doubles_at_each_restart_up_to_its_cap():
    s = strategy(m=20, grow_restarts=1)
    hp = s.default_params().replace(stagnation_gens=1)
    assert s.population_size == 60  # rows for m = 40: 40 + 20
    st = s.init(jax.random.key(0), hp)
    assert int(st.subpop) == 20 and int(st.evaluate.sum()) == 20
    # A generation without a restart: m = 20 as before, the rows of a larger m unused.
    fit = jnp.where(st.evaluate, jnp.arange(60.0), -jnp.inf)
    st = s.tell(jax.random.key(1), st, st.population, fit, hp.replace(stagnation_gens=99))
    np.testing.assert_array_equal(np.asarray(st.evaluate), np.arange(60) < 30)
    np.testing.assert_array_equal(np.asarray(st.has_fitness), np.arange(60) < 20)
    pop, asked = s.ask(jax.random.key(2), st, hp)
    np.testing.assert_array_equal(np.asarray(pop[30:]), np.asarray(st.population[30:]))
    # Restarts: m doubles once, then stays at the cap; every fresh row of the new size runs.
    st = _forced_restart(s, asked, hp)
    assert int(st.resets) == 1 and int(st.subpop) == 40 and int(st.evaluate.sum()) == 60
    st = _forced_restart(s, st, hp)
    assert int(st.subpop) == 40 and int(st.evaluate.sum()) == 60


def test_a_grown_subpopulation_keeps_its_best_m_and_breeds_its_top_quarter():
    s = strategy(m=20, grow_restarts=1, order="offspring-first")
    hp = s.default_params().replace(mutation_rate=0.0)
    st = s.init(jax.random.key(0), hp)
    st = cosyne.CosyneState(**{**st.__dict__, "subpop": jnp.int32(40)})
    st = cosyne.CosyneState(**{**st.__dict__, "evaluate": jnp.ones(60, bool)})
    fit = jax.random.permutation(jax.random.key(5), 60).astype(jnp.float32)
    new = s.tell(jax.random.key(1), st, st.population, fit, hp)
    ranked = np.asarray(st.population)[np.argsort(-np.asarray(fit), kind="stable")]
    np.testing.assert_array_equal(np.asarray(new.population[20:60]), ranked[:40])
    kids = np.asarray(new.population[:20])
    for k in kids:  # children of the top quarter, nb = 10
        assert all(np.any(ranked[:10, i] == k[i]) for i in range(12))
    assert int(new.evaluate.sum()) == 60 and int(new.has_fitness.sum()) == 40


def test_growth_needs_restarts():
    with pytest.raises(ValueError, match="grow_restarts needs stagnation='restart'"):
        strategy(grow_restarts=1, stagnation="burst")
