"""The ESP-lineage networks: masks, relax, and compaction to the plain networks."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import neuron_nets
from physics import tasks

KEY = jax.random.key(3)


def _sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


def test_feed_forward_against_numpy_with_a_masked_unit():
    net = neuron_nets.NeuronFeedForward(3, 4)
    genes = np.asarray(jax.random.normal(KEY, (4, 4)))
    mask = np.array([1.0, 0.0, 1.0, 1.0])
    w = net.pack(jnp.asarray(genes), jnp.asarray(mask))
    assert w.shape == (net.num_weights,) == (4 * 4 + 4,)
    u = np.array([0.2, -0.5, 1.0])
    h = _sigmoid(genes[:, :3] @ u) * mask
    ref = _sigmoid(genes[:, 3] @ h)
    _, y = net.apply(w, net.init_carry(), jnp.asarray(u))
    np.testing.assert_allclose(float(y), ref, rtol=1e-6)


def test_recurrent_against_numpy_with_relax_two():
    net = neuron_nets.NeuronRecurrent(2, 3, relax=2)
    genes = np.asarray(jax.random.normal(KEY, (3, 5)))
    mask = np.array([0.0, 1.0, 1.0])  # slot 1 is the first active unit: the output
    w = net.pack(jnp.asarray(genes), jnp.asarray(mask))
    u = np.array([0.3, -0.7])
    a = np.zeros(3)
    outs = []
    for _ in range(3):  # three decisions
        for _ in range(2):
            a = _sigmoid(genes[:, :2] @ u + genes[:, 2:] @ a) * mask
        outs.append(a[1])
    carry = net.init_carry()
    for ref in outs:
        carry, y = net.apply(w, carry, jnp.asarray(u))
        np.testing.assert_allclose(float(y), ref, rtol=1e-5)


@pytest.mark.parametrize("name", ["1a", "2b"])
def test_compact_gives_the_same_outputs(name):
    task = tasks.make(name)
    net = neuron_nets.for_task(task, max_units=6)
    genes, _ = net.split(jax.random.normal(KEY, (net.num_weights,)))
    w = net.pack(genes, jnp.array([1.0, 0.0, 1.0, 0.0, 0.0, 1.0]))
    plain, pw = net.compact(w)
    assert plain.num_inputs == task.obs_size
    pw = jnp.asarray(pw, jnp.float32)
    obs = jax.random.normal(jax.random.key(1), (5, task.obs_size))
    c1, c2 = net.init_carry(), plain.init_carry()
    for o in obs:
        c1, y1 = net.apply(w, c1, o)
        c2, y2 = plain.apply(pw, c2, o)
        np.testing.assert_allclose(float(y1), float(y2), rtol=1e-5)


def test_unit_mask_vmaps_over_sizes():
    masks = jax.vmap(lambda n: neuron_nets.unit_mask(n, 5))(jnp.array([1, 3, 5]))
    np.testing.assert_array_equal(masks.sum(axis=1), [1, 3, 5])


def test_bad_sizes_name_the_field():
    with pytest.raises(ValueError, match="max_units"):
        neuron_nets.NeuronFeedForward(3, 0)
    with pytest.raises(ValueError, match="relax"):
        neuron_nets.NeuronRecurrent(3, 2, relax=0)
