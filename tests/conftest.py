"""Shared fixtures: seeded keys, a scoped float64 mode, strict rank promotion."""

import os

import jax
import numpy as np
import pytest

# The command line turns on a persistent compilation cache in ~/.cache; tests stay hermetic
# (tests/experiments/test_cli.py checks the cache in a subprocess of its own).
os.environ["COSYNE_JAX_CACHE"] = "off"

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
