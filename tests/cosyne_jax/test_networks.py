"""Networks against a NumPy forward pass; gene layout and segments."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import networks
from physics import tasks


def sig(z):
    return 1.0 / (1.0 + np.exp(-z))


@pytest.mark.parametrize(
    "name, reading, n",
    [
        ("1a", "one-unit", 5),
        ("1b", "one-unit", 4),
        ("2a", "one-unit", 7),
        ("2b", "one-unit", 5),
        ("1a", "hidden-output", 7),
        ("1b", "hidden-output", 10),
        ("2a", "hidden-output", 9),
        ("2b", "hidden-output", 12),
    ],
)
def test_weight_counts(name, reading, n):
    net = networks.for_task(tasks.make(name), reading)
    assert net.num_weights == n
    covered = sorted(i for start, length in net.segments for i in range(start, start + length))
    assert covered == list(range(n))


def test_single_layer_forward(rng):
    net = networks.SingleLayer(5)
    w, u = rng.normal(size=5), rng.normal(size=5)
    _, y = net.apply(jnp.asarray(w), net.init_carry(), jnp.asarray(u))
    assert float(y) == pytest.approx(sig(w @ u), rel=1e-5)


def test_feed_forward_forward(rng):
    net = networks.FeedForward(4, 3, output_bias=True)
    w = rng.normal(size=net.num_weights)
    u = rng.normal(size=4)
    genes = w[:15].reshape(3, 5)
    h = sig(genes[:, :4] @ u)
    want = sig(genes[:, 4] @ h + w[15])
    _, y = net.apply(jnp.asarray(w, jnp.float32), net.init_carry(), jnp.asarray(u, jnp.float32))
    assert float(y) == pytest.approx(want, rel=1e-5)
    mats = net.matrices(w)
    np.testing.assert_allclose(mats["input_hidden"], genes[:, :4])
    assert net.segments == ((0, 5), (5, 5), (10, 5), (15, 1))


def test_fully_recurrent_forward_over_time(rng):
    net = networks.FullyRecurrent(3, 2)
    w = rng.normal(size=net.num_weights)
    genes = w.reshape(2, 5)
    a = np.zeros(2)
    carry = net.init_carry(jnp.float32)
    for _ in range(4):
        u = rng.normal(size=3)
        a = sig(genes[:, :3] @ u + genes[:, 3:] @ a)
        carry, y = net.apply(jnp.asarray(w, jnp.float32), carry, jnp.asarray(u, jnp.float32))
        assert float(y) == pytest.approx(a[0], rel=1e-5)
    np.testing.assert_allclose(np.asarray(carry), a, rtol=1e-5)


def test_vmap_equals_loop(rng):
    net = networks.FullyRecurrent(4, 1)
    w = jnp.asarray(rng.normal(size=(6, 5)), jnp.float32)
    obs = jnp.asarray(rng.normal(size=(6, 4)), jnp.float32)
    carry = jnp.zeros((6, 1))
    _, ys = jax.vmap(net.apply)(w, carry, obs)
    loop = [float(net.apply(w[i], carry[i], obs[i])[1]) for i in range(6)]
    np.testing.assert_allclose(np.asarray(ys), loop, rtol=1e-6)


def test_bad_networks():
    with pytest.raises(ValueError, match="num_inputs"):
        networks.SingleLayer(0)
    with pytest.raises(ValueError, match="network reading"):
        networks.for_task(tasks.make("2b"), "two-layer")
    with pytest.raises(ValueError, match="num_inputs=3"):
        networks.check_matches_task(networks.SingleLayer(3), tasks.make("2b"))
