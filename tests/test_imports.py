"""The public API imports and exposes what the README names."""

import cosyne_jax
import physics


def test_public_names():
    for name in cosyne_jax.__all__:
        assert hasattr(cosyne_jax, name)
    for name in physics.__all__:
        assert hasattr(physics, name)
    assert callable(physics.cartpole.step) and callable(physics.cartpole.double_pole)
