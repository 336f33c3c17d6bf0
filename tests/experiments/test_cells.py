"""Cells: names to strategies, presets and their overrides, physics by name."""

import numpy as np
import pytest

from experiments import cells


def test_default_cell_is_the_measured_default():
    cell = cells.Cell(task="2b")
    strategy, net, task = cells.build(cell)
    hp = cells.hyperparameters(strategy, cell)
    assert strategy.config.stagnation == "restart" and strategy.config.subpop_size == 30
    assert float(hp.cauchy_scale) == 3.0 and float(hp.init_range) == 20.0
    assert int(hp.stagnation_gens) == 10


def test_presets_and_explicit_overrides():
    g07 = cells.Cell(task="2b", preset="g07")
    strategy, *_ = cells.build(g07)
    hp = cells.hyperparameters(strategy, g07)
    assert strategy.config.stagnation == "burst" and int(hp.stagnation_gens) == 20
    assert float(hp.cauchy_scale) == 0.3 and float(hp.init_range) == 10.0
    mixed = g07.replace(static={"stagnation": "restart"}, traced={"cauchy_scale": 1.0})
    strategy, *_ = cells.build(mixed)
    hp = cells.hyperparameters(strategy, mixed)
    assert strategy.config.stagnation == "restart" and float(hp.cauchy_scale) == 1.0
    assert cells.build(cells.Cell(task="1a", preset="algorithm2"))[0].config.loop == "algorithm2"
    with pytest.raises(ValueError, match="unknown preset"):
        cells.Cell(preset="best")


def test_physics_by_name():
    _, _, task = cells.build(cells.Cell(task="2a"))
    params = cells.physics_params(task, {"short_pole_half_length": 0.2, "cart_mass": 2.0})
    np.testing.assert_allclose(np.asarray(params.pole_half_lengths), [0.5, 0.2])
    assert float(params.cart_mass) == 2.0
    unknown = "unknown setting 'mutation' for cosyne.*physics constants: cart_mass"
    with pytest.raises(ValueError, match=unknown):
        cells.hyperparameters(cells.build(cells.Cell())[0], cells.Cell(traced={"mutation": 1}))
