"""The 625-start generalization grid and its scoring."""

import jax
import jax.numpy as jnp
import numpy as np

from physics import generalization, tasks

LQR = np.array([-0.21069466, -0.3681912, -6.44223865, -1.69113478, 4.48053032, 0.37003677])


def test_grid_values():
    g = np.asarray(generalization.starts(tasks.make("2b")))
    assert g.shape == (625, 6)
    np.testing.assert_allclose(np.unique(g[:, 0]), [-1.944, -1.08, 0, 1.08, 1.944], atol=1e-6)
    np.testing.assert_allclose(np.unique(g[:, 1]), [-1.215, -0.675, 0, 0.675, 1.215], atol=1e-6)
    np.testing.assert_allclose(np.unique(g[:, 2]).max(), 0.06283152 * 0.9, rtol=1e-6)
    np.testing.assert_allclose(np.unique(g[:, 3]).min(), -0.15009752 * 0.9, rtol=1e-6)
    assert np.all(g[:, 4:] == 0)
    assert len({tuple(r) for r in g}) == 625


def test_score_counts_balanced_starts():
    task = tasks.make("2a")

    def policy(w, c, obs):
        return c, jax.nn.sigmoid(w @ obs)

    good = np.concatenate([2 * LQR * np.array(task.obs_divisors), [0.0]])
    w = jnp.stack([jnp.asarray(good, jnp.float32), jnp.zeros(7)])
    scores = np.asarray(generalization.score(policy, w, jnp.zeros(0), task))
    assert scores.shape == (2,)
    assert scores[0] > generalization.PASS_SCORE  # a linear regulator recovers from most starts
    assert scores[1] == 0  # a constant +10/256 N push fails every start within 1000 steps
