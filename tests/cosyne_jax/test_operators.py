"""CoSyNE's operators against their definitions, with seeded keys."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import operators


def test_permute_marked_moves_only_marked_entries():
    col = jnp.arange(12.0)
    marked = jnp.array([1, 0, 1, 1, 0, 0, 1, 1, 0, 1, 1, 0], bool)
    seen = set()
    for i in range(50):
        out = np.asarray(operators.permute_marked(jax.random.key(i), col, marked))
        m = np.asarray(marked)
        np.testing.assert_array_equal(out[~m], np.asarray(col)[~m])
        assert sorted(out[m]) == sorted(np.asarray(col)[m])
        seen.add(tuple(out[m]))
    assert len(seen) > 40  # really shuffles


def test_permute_marked_is_uniform():
    # All 3! orders of three marked entries appear about equally often.
    col = jnp.array([0.0, 1.0, 2.0, 3.0])
    marked = jnp.array([True, False, True, True])
    keys = jax.random.split(jax.random.key(7), 6000)
    outs = np.asarray(jax.vmap(operators.permute_marked, (0, None, None))(keys, col, marked))
    assert np.all(outs[:, 1] == 1.0)
    _, counts = np.unique(outs[:, [0, 2, 3]], axis=0, return_counts=True)
    assert len(counts) == 6
    assert np.all(np.abs(counts / 6000 - 1 / 6) < 0.02)


def test_crossover_cuts_inside_each_segment_and_keeps_genes():
    segments = ((0, 4), (4, 3), (7, 1))
    nb, n = 5, 8
    parents = jnp.arange(nb)[:, None] * 100.0 + jnp.arange(n)[None, :]
    for i in range(30):
        kids = np.asarray(operators.crossover(jax.random.key(i), parents, segments))
        assert kids.shape == (2 * nb, n)
        # Every gene comes from the same position of some parent.
        np.testing.assert_array_equal(kids % 100, np.broadcast_to(np.arange(n), kids.shape))
        src = (kids // 100).astype(int)
        for j in range(nb):
            c1, c2 = src[2 * j], src[2 * j + 1]
            for start, length in segments:
                a, b = c1[start : start + length], c2[start : start + length]
                mate = b[0] if length > 1 else b[0]
                # child 1: parent j then the mate from the cut on; child 2 the reverse.
                if length > 1:
                    cut = int(np.argmax(a != j)) if np.any(a != j) else length
                    assert 1 <= cut <= length - 1 or mate == j
                    np.testing.assert_array_equal(a[:cut], j)
                    np.testing.assert_array_equal(b[:cut], mate)
                    np.testing.assert_array_equal(a[cut:], mate)
                    np.testing.assert_array_equal(b[cut:], j)
                # Parent 0 mates anyone in [0, nb); parent j > 0 a better one, in [0, j).
                assert mate < (nb if j == 0 else j)


def test_truncated_cauchy_shape_and_tails():
    d = np.asarray(operators.truncated_cauchy(jax.random.key(3), (200_000,), 0.3, 10.0))
    assert np.all(np.abs(d) <= 10.0)
    # Cauchy quartiles are +-scale; truncation at 10 (33 scales) barely moves them.
    q25, q50, q75 = np.quantile(d, [0.25, 0.5, 0.75])
    assert q50 == pytest.approx(0.0, abs=0.01)
    assert q75 == pytest.approx(0.3, rel=0.03) and q25 == pytest.approx(-0.3, rel=0.03)
    # Heavy tails: P(|d| > 3) for Cauchy(0.3) truncated at 10 is about 0.045.
    p_tail = (2 / np.pi * (np.arctan(10 / 0.3) - np.arctan(3 / 0.3))) / (
        2 / np.pi * np.arctan(10 / 0.3)
    )
    assert np.mean(np.abs(d) > 3) == pytest.approx(p_tail, rel=0.1)


def test_eq1_probabilities():
    f = jnp.array([10.0, 5.0, 0.0, 7.0])
    has = jnp.array([True, True, True, False])
    p = np.asarray(operators.eq1_probabilities(f, has, num_subpops=4))
    np.testing.assert_allclose(p[:3], [0.0, 1 - 0.5**0.25, 1.0], rtol=1e-6)
    assert p[3] == 0.0
    same = operators.eq1_probabilities(jnp.ones(3), jnp.ones(3, bool), 5)
    np.testing.assert_allclose(same, 1.0)


def test_symmetric_uniform_fills_the_range_evenly_in_the_default_float():
    x = np.asarray(operators.symmetric_uniform(jax.random.key(7), (200_000,), 6.0))
    assert x.dtype == jnp.zeros(()).dtype
    assert x.min() >= -6.0 and x.max() <= 6.0 and x.min() < -5.99 and x.max() > 5.99
    # Ten equal bins hold 20,000 +- 5 sd (binomial sd about 134) draws each.
    counts, _ = np.histogram(x, bins=10, range=(-6.0, 6.0))
    assert np.all(np.abs(counts - 20_000) < 700)
    same = operators.symmetric_uniform(jax.random.key(7), (200_000,), jnp.float32(6.0))
    np.testing.assert_array_equal(x, same)


def test_cauchy_draws_of_a_run_do_not_depend_on_how_many_runs_share_the_batch():
    # XLA's CPU arctan of 40 runs' cut / scale rounded differently from that of 20 or 1 (every
    # entry; cosyne_jax.devices relies on this not happening).
    keys = jax.random.split(jax.random.key(4), 40)
    scale, cut = jnp.full((40,), 3.0), jnp.full((40,), 30.0)
    draw = jax.jit(jax.vmap(lambda k, s, c: operators.truncated_cauchy(k, (30, 5), s, c)))
    whole = np.asarray(draw(keys, scale, cut))
    for part in (slice(0, 20), slice(20, 40), slice(3, 4), slice(3, 10)):
        np.testing.assert_array_equal(draw(keys[part], scale[part], cut[part]), whole[part])
