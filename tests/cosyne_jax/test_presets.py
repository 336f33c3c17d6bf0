"""Named CoSyNE configurations (cosyne_jax.presets), and their re-export from cosyne_jax.cosyne."""

import pytest

from cosyne_jax import cosyne, presets


def test_presets():
    assert cosyne.CosyneParams().cauchy_scale == 3.0  # the measured default
    switches, hp = presets.preset("paper")
    assert hp == {"cauchy_scale": 0.3, "init_range": 10.0}
    switches, hp = presets.preset("g07")
    assert switches["stagnation"] == "burst" and hp["stagnation_gens"] == 20
    assert presets.preset("algorithm2")[0]["loop"] == "algorithm2"
    with pytest.raises(ValueError, match="unknown preset 'fast'"):
        presets.preset("fast")
    switches, hp = presets.preset("tuned")
    assert switches["order"] == "offspring-first" and hp == {"cauchy_cut": 30.0}
    assert presets.preset("default") == presets.preset("tuned")
    switches, hp = presets.preset("seed0")
    assert hp == {} and "order" not in switches  # the class defaults: G07's row order
    assert cosyne.preset is presets.preset and cosyne.PRESETS is presets.PRESETS
