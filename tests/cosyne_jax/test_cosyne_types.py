"""cosyne_jax.cosyne_types: bad settings named, hyperparameters as pytrees."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosyne_jax import cosyne, networks

NET = networks.FullyRecurrent(4, 2)  # 12 weights, two 6-weight neuron segments


def strategy(**kw):
    return cosyne.make(NET, kw.pop("m", 20), **kw)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(m=3), "subpop_size"),
        (dict(loop="literal"), "unknown loop"),
        (dict(stagnation="sometimes"), "unknown stagnation"),
        (dict(permutation="half"), "unknown permutation"),
    ],
)
def test_bad_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        strategy(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mutation_rate=1.5), "mutation_rate"),
        (dict(cauchy_scale=0.0), "cauchy_scale"),
        (dict(init_range=-1.0), "init_range"),
        (dict(stagnation_gens=0), "stagnation_gens"),
    ],
)
def test_bad_hparams(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cosyne.CosyneParams().replace(**kwargs)
    with pytest.raises(ValueError, match=match):
        cosyne.check_params(cosyne.CosyneParams(**kwargs))


def test_fractional_stagnation_gens_is_refused():
    with pytest.raises(ValueError, match="stagnation_gens must be a whole number"):
        cosyne.CosyneParams().replace(stagnation_gens=2.5)


def test_hparams_survive_tree_map_and_vmap():
    # The constructor runs on every unflatten: it must accept zeros, tracers and batches.
    zeros = jax.tree.map(jnp.zeros_like, cosyne.CosyneParams())
    assert float(zeros.cauchy_scale) == 0.0
    hp = jax.tree.map(lambda x: jnp.full((3,), x), cosyne.CosyneParams())
    doubled = jax.vmap(lambda h: h.replace(cauchy_scale=2 * h.cauchy_scale))(hp)
    np.testing.assert_allclose(doubled.cauchy_scale, [6.0, 6.0, 6.0])


def test_bad_variant_switches():
    with pytest.raises(ValueError, match="order"):
        strategy(order="random")
    with pytest.raises(ValueError, match="mutation"):
        strategy(mutation="adaptive")
    with pytest.raises(ValueError, match="scale_learning_rate"):
        strategy().default_params().replace(scale_learning_rate=-1.0)
