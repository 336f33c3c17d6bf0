"""cosyne_jax.sane_types through sane.make: Appendix B's settings, and every bad setting named."""

import pytest

from cosyne_jax import neuron_nets, sane
from physics import tasks

TASK = tasks.make("1a")
G, Z, N, NBP, E = 6, 3, 16, 8, 20  # a small hand-made configuration: FF genes of 1a, 3 neurons


def small(**kw):
    sizes = dict(num_neurons=N, num_blueprints=NBP, evaluations=E)
    return sane.Sane(sane.SaneConfig(G, Z, **{**sizes, **kw}))


def test_make_takes_appendix_b_settings():
    for name, (n, nbp, e, z) in {
        "1a": (100, 50, 200, 5),
        "1b": (100, 50, 200, 5),
        "2a": (200, 100, 400, 7),
        "2b": (200, 100, 400, 7),
    }.items():
        task = tasks.make(name)
        s, net = sane.make(task)
        cfg = s.config
        assert (cfg.num_neurons, cfg.num_blueprints, s.population_size) == (n, nbp, e)
        assert net.max_units == z == cfg.network_size and s.num_weights == net.num_weights
        recurrent = name in ("1b", "2b")
        assert isinstance(net, neuron_nets.NeuronRecurrent) == recurrent
        assert cfg.gene_length == task.obs_size + (z if recurrent else 1)
    _, ff = sane.make(tasks.make("2b"), network="feed_forward")
    assert isinstance(ff, neuron_nets.NeuronFeedForward)
    _, fr = sane.make(tasks.make("1a"), network="recurrent")
    assert isinstance(fr, neuron_nets.NeuronRecurrent) and fr.relax == 2
    hp = sane.SaneParams()
    assert (hp.mutation_rate, hp.cauchy_scale, hp.init_range) == (0.1, 0.3, 6.0)
    assert (hp.pointer_random_rate, hp.pointer_child_rate) == (0.01, 0.5)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mutation_rate=1.5), "mutation_rate"),
        (dict(pointer_random_rate=-0.1), "pointer_random_rate"),
        (dict(pointer_child_rate=float("nan")), "pointer_child_rate"),
        (dict(cauchy_scale=0.0), "cauchy_scale"),
        (dict(cauchy_cut=-1.0), "cauchy_cut"),
        (dict(init_range=0.0), "init_range"),
    ],
)
def test_bad_hyperparameters_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sane.SaneParams().replace(**kwargs)
    with pytest.raises(ValueError, match=match):
        small().check_params(sane.SaneParams(**kwargs))


def test_bad_options_and_config_are_named():
    with pytest.raises(ValueError, match="unknown network 'lstm'"):
        sane.make(TASK, network="lstm")
    with pytest.raises(ValueError, match="unknown mutation 'gauss'"):
        sane.make(TASK, mutation="gauss")
    assert sane.make(TASK, mutation="per-weight")[0].config.mutation == "per-weight"
    assert sane.make(TASK)[0].config.mutation == "one-gene"  # Appendix B read as ESP reads it
    with pytest.raises(ValueError, match="mutation"):
        sane.SaneConfig(G, Z, N, NBP, E, mutation="per-gene")
    with pytest.raises(ValueError, match="unknown SANE option 'blueprints'"):
        sane.make(TASK, blueprints=10)
    with pytest.raises(ValueError, match="evaluations"):
        sane.SaneConfig(G, Z, N, NBP, NBP - 1)
    with pytest.raises(ValueError, match="num_neurons"):
        sane.SaneConfig(G, 8, 6, NBP, E)
