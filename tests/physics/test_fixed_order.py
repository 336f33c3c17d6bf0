"""physics.fixed_order: the definitions, and that a lane's output ignores its batch."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import networks, neuron_nets
from physics import fixed_order


def test_products_equal_their_definitions(rng):
    m = rng.standard_normal((3, 7)).astype(np.float32)
    v = rng.standard_normal(7).astype(np.float32)
    np.testing.assert_allclose(fixed_order.matvec(m, v), m @ v, rtol=1e-6)
    np.testing.assert_allclose(fixed_order.dot(m[0], v), m[0] @ v, rtol=1e-6)
    np.testing.assert_allclose(fixed_order.total(m), m.sum(-1), rtol=1e-6)
    # Added from the first term to the last: (1e8 + 1) - 1e8 is 0 in float32, 1e8 - 1e8 + 1 is 1.
    assert float(fixed_order.total(jnp.array([1e8, 1.0, -1e8], jnp.float32))) == 0.0
    assert float(fixed_order.total(jnp.array([1e8, -1e8, 1.0], jnp.float32))) == 1.0
    assert fixed_order.total(jnp.zeros((2, 0))).shape == (2,)
    assert fixed_order.matvec(jnp.zeros((2, 0)), jnp.zeros(0)).shape == (2,)


@pytest.mark.parametrize("rows", [1, fixed_order.ROW_BLOCK, fixed_order.ROW_BLOCK + 1, 9, 13])
def test_matvec_in_row_blocks_sums_each_row_in_order(rng, rows):
    # Each row against a float32 sum written out term by term: the blocks change no bit, and
    # rows keep their order across block boundaries (batched, as a vmapped network calls it).
    m = rng.standard_normal((6, rows, 5)).astype(np.float32)
    v = rng.standard_normal(5).astype(np.float32)
    want = m[..., 0] * v[0]
    for j in range(1, 5):
        want = (want + m[..., j] * v[j]).astype(np.float32)
    got = jax.jit(jax.vmap(fixed_order.matvec, in_axes=(0, None)))(m, v)
    assert got.shape == (6, rows)
    np.testing.assert_array_equal(np.asarray(got), want)


def test_bad_shapes_name_the_function():
    with pytest.raises(ValueError, match="matvec: m has 3 columns but v has 4"):
        fixed_order.matvec(jnp.zeros((2, 3)), jnp.zeros(4))
    with pytest.raises(ValueError, match="dot: lengths differ"):
        fixed_order.dot(jnp.zeros(3), jnp.zeros(4))
    with pytest.raises(ValueError, match="at most 256"):
        fixed_order.total(jnp.zeros(257))


NETS = [
    networks.SingleLayer(7),
    networks.FeedForward(5, 3, output_bias=True),
    networks.FullyRecurrent(4, 3, relax=2),
    neuron_nets.NeuronFeedForward(5, 4),
    neuron_nets.NeuronRecurrent(4, 3),
]


@pytest.mark.parametrize("net", NETS, ids=lambda n: n.kind)
def test_a_networks_output_does_not_depend_on_its_batch(net):
    # Through dot/reduce, XLA's CPU lowering at 8,192 lanes rounded 1-3 % of the outputs of
    # 2,730, 16 or 1 of them differently (measured); the fixed-order sums must not.
    k_w, k_o, k_c = jax.random.split(jax.random.key(5), 3)
    b = 8192
    w = jax.random.normal(k_w, (b, net.num_weights))
    obs = jax.random.normal(k_o, (b, net.num_inputs))
    carry = jax.random.uniform(k_c, (b, *net.init_carry().shape))
    apply = jax.jit(jax.vmap(net.apply))
    whole = apply(w, carry, obs)
    for part in (slice(0, 2730), slice(3, 4099, 3), slice(100, 116), slice(7, 8)):
        got = apply(w[part], carry[part], obs[part])
        for a, b_ in zip(jax.tree.leaves(got), jax.tree.leaves(whole), strict=True):
            np.testing.assert_array_equal(a, b_[part])
