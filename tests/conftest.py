"""Shared fixtures: seeded keys, a scoped float64 mode, strict rank promotion."""

import os

import jax
import numpy as np
import pytest

# The command line turns on a persistent compilation cache in ~/.cache; tests stay hermetic
# (tests/experiments/test_cli.py checks the cache in a subprocess of its own).
os.environ["COSYNE_JAX_CACHE"] = "off"

# Four host devices, so that tests/cosyne_jax/test_devices.py can split runs over them; every
# other test runs on the first (the device count is fixed when JAX starts, so it is set here).
jax.config.update("jax_num_cpu_devices", 4)

# Catch silent broadcasting in batched code (diffrax does the same in its tests).
jax.config.update("jax_numpy_rank_promotion", "raise")


@pytest.fixture
def x64():
    """Run the test body with float64 enabled, then restore the default."""
    with jax.enable_x64(True):
        yield


@pytest.fixture
def rng():
    return np.random.default_rng(20080101)


@pytest.fixture
def key():
    return jax.random.key(0)
