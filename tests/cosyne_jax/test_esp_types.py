"""cosyne_jax.esp_types through esp.make: Appendix B's settings, and every bad setting named."""

import dataclasses

import pytest

from cosyne_jax import esp, neuron_nets
from physics import tasks

TASK_1A = tasks.make("1a")
ESP_1A, NET_1A = esp.make(TASK_1A)


@pytest.mark.parametrize(
    "name, n, b, recurrent", [("1a", 20, 10, False), ("1b", 20, 10, True), ("2a", 40, 10, False),
                              ("2b", 100, 5, True)]
)  # fmt: skip
def test_make_takes_appendix_b_settings(name, n, b, recurrent):
    task = tasks.make(name)
    strategy, net = esp.make(task)
    cfg = strategy.config
    assert (cfg.subpop_size, cfg.burst_threshold, cfg.recurrent) == (n, b, recurrent)
    assert strategy.population_size == 10 * n  # evaluations per generation
    assert cfg.initial_units == 5 and cfg.max_units == 10 and cfg.grow
    assert net == neuron_nets.for_task(task, max_units=10, relax=2)
    assert strategy.num_weights == net.num_weights
    hp = strategy.default_params()
    assert (hp.mutation_rate, hp.cauchy_scale, hp.cauchy_cut) == (0.4, 0.3, 10.0)
    assert (hp.init_range, hp.burst_scale, hp.lesion_threshold) == (6.0, 0.3, 0.8)
    assert set(esp.OPTIONS) >= {"grow", "max_units", "subpop_size", "burst_threshold"}
    assert dataclasses.asdict(cfg)["subpop_size"] == n  # results files record the config


@pytest.mark.parametrize(
    "field, value",
    [("mutation_rate", 1.5), ("mutation_rate", -0.1), ("cauchy_scale", 0.0), ("cauchy_cut", -1.0),
     ("init_range", float("nan")), ("burst_scale", 0.0), ("lesion_threshold", -0.5)],
)  # fmt: skip
def test_bad_hyperparameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ESP_1A.default_params().replace(**{field: value})
    with pytest.raises(ValueError, match=field):
        ESP_1A.check_params(dataclasses.replace(ESP_1A.default_params(), **{field: value}))


@pytest.mark.parametrize(
    "option, value",
    [("grow", "yes"), ("max_units", 0), ("subpop_size", 3), ("burst_threshold", 0),
     ("initial_units", 11), ("relax", 0), ("subpop_size", 2.5), ("colour", 1)],
)  # fmt: skip
def test_bad_options_name_the_option(option, value):
    with pytest.raises(ValueError, match=option):
        esp.make(TASK_1A, **{option: value})
