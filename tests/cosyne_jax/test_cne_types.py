"""cosyne_jax.cne_types via cne.make: Appendix B's settings per task, every bad setting named."""

import pytest

from cosyne_jax import cne, neuron_nets
from physics import tasks

TASK = tasks.make("1a")
G = 3  # gene length of the small hand-made populations


def small(n=16, units=4, lo=3, hi=3, **kw):
    return cne.Cne(cne.CneConfig(G, units, n, lo, hi, **kw))


def test_make_takes_appendix_b_settings_per_task():
    expect = {"1a": (200, 5, 5, 10), "1b": (200, 5, 5, 10), "2a": (400, 5, 5, 10)}
    expect["2b"] = (1000, 1, 9, 15)
    for name, (n, lo, hi, burst) in expect.items():
        task = tasks.make(name)
        s, net = cne.make(task)
        assert (s.population_size, s.config.min_units, s.config.max_units_drawn) == (n, lo, hi)
        assert s.default_params().burst_threshold == burst and net.max_units == hi
        assert s.num_weights == net.num_weights
        assert isinstance(net, neuron_nets.NeuronRecurrent) == (name in ("1b", "2b"))
    assert cne.make(tasks.make("1b"))[1].relax == 2
    hp = cne.CneParams()
    assert (hp.mutation_rate, hp.cauchy_scale, hp.init_range, hp.cauchy_cut) == (0.4, 0.3, 6, 10)
    assert cne.PAPER_NAME == "CNE" and set(cne.OPTIONS) == {
        "crossover",
        "mutation",
        "redraw_size_on_burst",
    }


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mutation_rate=1.5), "mutation_rate"),
        (dict(cauchy_scale=0.0), "cauchy_scale"),
        (dict(cauchy_cut=-1.0), "cauchy_cut"),
        (dict(init_range=-1.0), "init_range"),
        (dict(burst_scale=float("nan")), "burst_scale"),
        (dict(burst_threshold=0), "burst_threshold"),
        (dict(burst_threshold=2.5), "burst_threshold must be a whole number"),
    ],
)
def test_bad_hyperparameters_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cne.CneParams().replace(**kwargs)
    with pytest.raises(ValueError, match=match):
        small().check_params(cne.CneParams(**kwargs))


@pytest.mark.parametrize(
    "options, match",
    [
        (dict(crossover="two-point"), "unknown crossover"),
        (dict(mutation="gaussian"), "unknown mutation"),
        (dict(redraw_size_on_burst=1), "redraw_size_on_burst"),
        (dict(burst=True), "unknown CNE option 'burst'"),
    ],
)
def test_bad_options_are_named(options, match):
    with pytest.raises(ValueError, match=match):
        cne.make(TASK, **options)


def test_bad_config_is_named():
    with pytest.raises(ValueError, match="max_units_drawn"):
        small(units=4, lo=3, hi=5)
    with pytest.raises(ValueError, match="num_networks"):
        small(n=3)
