"""The shared GA kernels against their definitions (seeded keys)."""

import jax
import jax.numpy as jnp
import numpy as np

from cosyne_jax import ga
from cosyne_jax.operators import truncated_cauchy

KEY = jax.random.key(7)


def test_rank_is_stable_best_first_and_nan_is_worst():
    fit = jnp.array([3.0, jnp.nan, 5.0, 3.0, -jnp.inf, 5.0])
    np.testing.assert_array_equal(ga.rank(fit), [2, 5, 0, 3, 1, 4])


def test_find_mates_draws_better_ranks():
    mates = jax.vmap(lambda k: ga.find_mates(k, 6))(jax.random.split(KEY, 4000))
    mates = np.asarray(mates)
    assert mates[:, 0].min() == 0 and mates[:, 0].max() == 5  # j = 0: any of the top nb
    for j in range(1, 6):
        assert mates[:, j].max() == j - 1 and mates[:, j].min() == 0  # a better rank
        counts = np.bincount(mates[:, j], minlength=j)
        assert counts.min() > 4000 / j * 0.8  # uniform


def test_one_point_crossover_swaps_tails_at_one_cut():
    a, b = jnp.arange(6.0), -jnp.arange(1.0, 7.0)
    cuts = []
    for key in jax.random.split(KEY, 300):
        c1, c2 = ga.one_point_crossover(key, a, b)
        head = np.asarray(c1 == a)
        cut = int(head.sum())
        np.testing.assert_array_equal(head, np.arange(6) < cut)  # one cut, head from a
        np.testing.assert_array_equal(np.asarray(c2), np.where(np.arange(6) < cut, b, a))
        cuts.append(cut)
    assert set(cuts) == set(range(6))  # c in {0, ..., G - 1}


def test_crossover_cut_stays_inside_the_used_length():
    a, b = jnp.zeros(8), jnp.ones(8)
    for key in jax.random.split(KEY, 200):
        c1, _ = ga.one_point_crossover(key, a, b, length=3)
        assert float(c1[3:].sum()) == 5.0  # genes from the cut on are b's
        assert int((np.asarray(c1) == 0).sum()) < 3


def test_breed_and_overwrite_bottom():
    ranked = jnp.arange(8.0)[:, None] * jnp.ones((8, 4))
    children = ga.breed(KEY, ranked, 2)
    assert children.shape == (4, 4)
    # Parent 0 mates a parent in {0, 1}, parent 1 mates parent 0: every child gene is 0 or 1.
    assert set(np.unique(np.asarray(children))) <= {0.0, 1.0}
    out = ga.overwrite_bottom(ranked, children)
    np.testing.assert_array_equal(out[:4], ranked[:4])
    np.testing.assert_array_equal(out[7], children[0])
    np.testing.assert_array_equal(out[4], children[3])


def test_mutate_one_gene_moves_one_gene_of_hit_rows_only():
    genomes = jnp.zeros((2000, 5))
    rows = jnp.arange(2000) >= 1000
    out = np.asarray(ga.mutate_one_gene(KEY, genomes, 0.4, 0.3, 10.0, rows=rows, length=3))
    moved = out != 0
    assert not moved[:1000].any()  # rows not selected never move
    assert moved.sum(axis=1).max() == 1  # one gene at most
    assert not moved[:, 3:].any()  # only the leading `length` genes
    rate = moved[1000:].any(axis=1).mean()
    assert abs(rate - 0.4) < 0.05
    assert np.abs(out).max() <= 10.0  # the cut


def test_mutate_per_gene_moves_each_allowed_gene_at_the_rate():
    genomes = jnp.zeros((4000, 6))
    rows = jnp.arange(4000) >= 1000
    genes = jnp.array([True, True, True, True, False, False])
    out = np.asarray(ga.mutate_per_gene(KEY, genomes, 0.25, 0.3, 10.0, rows=rows, genes=genes))
    moved = out != 0
    assert not moved[:1000].any()  # rows not selected never move
    assert not moved[:, 4:].any()  # masked genes never move
    # Each allowed gene on its own: the rate per gene, and so several genes in some rows.
    np.testing.assert_allclose(moved[1000:, :4].mean(axis=0), 0.25, atol=0.03)
    counts = np.bincount(moved[1000:].sum(axis=1), minlength=5) / 3000
    np.testing.assert_allclose(counts, [0.75**4, 4 * 0.25 * 0.75**3, 6 * 0.25**2 * 0.75**2,
                                        4 * 0.25**3 * 0.75, 0.25**4], atol=0.03)  # fmt: skip
    noise = out[moved]
    assert np.abs(noise).max() <= 10.0  # the cut
    np.testing.assert_allclose(np.median(np.abs(noise)), 0.3, rtol=0.1)  # Cauchy(0.3)


def test_mutate_per_gene_draws_its_hits_then_its_noise_from_one_split():
    # The draws CNE's per-weight mutation made before it called this kernel: its runs keep their
    # numbers only while the kernel splits and draws in this order.
    genomes = jax.random.normal(jax.random.key(3), (40, 6))
    rows, genes = jnp.arange(40) >= 20, jnp.arange(6) < 4
    key_hit, key_noise = jax.random.split(KEY)
    hit = (jax.random.uniform(key_hit, genomes.shape) < 0.3) & rows[:, None] & genes[None, :]
    noise = truncated_cauchy(key_noise, genomes.shape, 0.3, 10.0, genomes.dtype)
    expected = jnp.where(hit, genomes + noise, genomes)
    out = ga.mutate_per_gene(KEY, genomes, 0.3, 0.3, 10.0, rows=rows, genes=genes)
    np.testing.assert_array_equal(np.asarray(out), np.asarray(expected))


def test_deltify_is_best_plus_cut_cauchy():
    best = jnp.array([1.0, -2.0, 3.0])
    out = np.asarray(ga.deltify(KEY, best, 4000, 0.3, 10.0))
    noise = out - np.asarray(best)
    assert out.shape == (4000, 3) and np.abs(noise).max() <= 10.0
    # Cauchy(0.3): the median of |d| is the scale.
    np.testing.assert_allclose(np.median(np.abs(noise)), 0.3, rtol=0.1)


def test_kernels_jit_equals_no_jit():
    ranked = jax.random.normal(KEY, (12, 5))
    np.testing.assert_array_equal(
        jax.jit(ga.breed, static_argnums=2)(KEY, ranked, 3), ga.breed(KEY, ranked, 3)
    )
    f = lambda k, g: ga.mutate_one_gene(k, g, 0.5, 0.3)
    # Same draws; XLA's fused tan may differ from the eager one in the last bit.
    np.testing.assert_allclose(jax.jit(f)(KEY, ranked), f(KEY, ranked), rtol=1e-6)


def test_distinct_draws_every_ordered_subset_equally_often():
    # 5 choose 2 in order: 20 outcomes, 1,000 expected each; a chi-square over 19 degrees of
    # freedom stays below 43.8 with probability 0.999.
    rows = np.asarray(
        jax.jit(ga.distinct, static_argnums=(1, 2, 3))(jax.random.key(7), 5, 2, 20_000)
    )
    assert rows.shape == (20_000, 2) and rows.dtype == np.int32
    assert np.all(rows[:, 0] != rows[:, 1]) and rows.min() >= 0 and rows.max() < 5
    counts = np.bincount(rows[:, 0] * 5 + rows[:, 1], minlength=25)
    assert np.all(counts[[5 * i + i for i in range(5)]] == 0)
    observed = np.delete(counts, [5 * i + i for i in range(5)])
    assert np.sum((observed - 1_000.0) ** 2 / 1_000.0) < 43.8
    whole = np.asarray(ga.distinct(jax.random.key(8), 6, 6, 50))  # size = num: permutations
    assert all(sorted(r) == list(range(6)) for r in whole)
