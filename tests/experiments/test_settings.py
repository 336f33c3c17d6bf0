"""``experiments.settings``: what --resume compares (resolved values) and older files' fallback."""

import json

import pytest

from cosyne_jax import sane
from experiments import cells, settings

SANE_2B = cells.Cell(task="2b", method="sane")
ONE_GENE = {"mutation": "one-gene"}


def _same(saved_cell: cells.Cell, now_cell: cells.Cell) -> bool:
    return settings.same_settings(
        now_cell.method, settings.settings_of(saved_cell), settings.settings_of(now_cell)
    )


def _older(saved: dict, *keys: str) -> dict:
    """``saved`` as a file from before ``keys`` were recorded."""
    return {k: v for k, v in saved.items() if k not in keys}


def test_same_strategy_holds_a_file_to_the_settings_it_predates(monkeypatch):
    now = {"subpop_size": 20, "loop": "g07", "segments": ((0, 5),)}
    assert settings.same_strategy("cosyne", {"subpop_size": 20, "segments": [[0, 5]]}, now)
    assert not settings.same_strategy("cosyne", {"subpop_size": 30}, now)
    assert not settings.same_strategy("cosyne", {"colour": 1}, now)  # a setting gone since
    assert not settings.same_strategy("cosyne", [20], now)
    assert settings.same_strategy("cosyne", None, now)  # no record, no legacy settings
    # A SANE file from before SANE's mutation setting ran with one gene per child.
    sane_now = {"network_size": 7, "mutation": "one-gene"}
    assert settings.same_strategy("sane", {"network_size": 7}, sane_now)
    assert not settings.same_strategy("sane", {"network_size": 7}, {**sane_now, "mutation": "x"})
    # ... unless the file gave the option (a per-gene sweep from before strategies were recorded).
    per_gene = {**sane_now, "mutation": "per-weight"}
    assert settings.same_strategy("sane", None, per_gene, given={"mutation": "per-weight"})
    assert not settings.same_strategy("sane", None, per_gene, given={"mutation": None})
    monkeypatch.setitem(settings.LEGACY_SETTINGS, "cosyne", {"loop": "algorithm2"})
    assert not settings.same_strategy("cosyne", {"subpop_size": 20}, now)


def test_settings_of_records_the_resolved_values():
    recorded = settings.settings_of(SANE_2B)
    assert set(recorded) == set(settings.KEYS)
    assert recorded["options"] == {"network": "auto", "mutation": "one-gene"}
    assert recorded["strategy"]["num_neurons"] == 200  # Appendix B, two poles
    assert recorded["hparams"]["mutation_rate"] == pytest.approx(0.1)
    assert recorded["physics"]["pole_half_lengths"] == [0.5, 0.05]
    assert recorded["static"] == {} and recorded["traced"] == {}
    cosyne = settings.settings_of(cells.Cell(task="1a", static={"subpop_size": 20}))
    assert cosyne["options"]["subpop_size"] == 20 and cosyne["strategy"]["subpop_size"] == 20


@pytest.mark.parametrize(
    "given",
    [
        SANE_2B.replace(static={"mutation": "one-gene"}),
        SANE_2B.replace(traced={"mutation_rate": 0.1}),
        SANE_2B.replace(traced={"gravity": -9.8}),
    ],
    ids=["option", "hyperparameter", "physics"],
)
def test_naming_a_default_is_the_same_run(given):
    assert _same(SANE_2B, given) and _same(given, SANE_2B)


def test_an_auto_size_named_is_the_same_run():
    auto, named = cells.Cell(task="1a"), cells.Cell(task="1a", static={"subpop_size": 20})
    assert _same(auto, named) and _same(named, auto)
    assert not _same(auto, cells.Cell(task="1a", static={"subpop_size": 30}))


@pytest.mark.parametrize(
    "other",
    [
        SANE_2B.replace(static={"mutation": "per-weight"}),
        SANE_2B.replace(static={"network": "feed_forward"}),  # not a strategy setting
        SANE_2B.replace(traced={"mutation_rate": 0.2}),
        SANE_2B.replace(traced={"long_pole_half_length": 0.6}),
    ],
    ids=["option", "network", "hyperparameter", "physics"],
)
def test_another_value_is_another_run(other):
    assert not _same(SANE_2B, other) and not _same(other, SANE_2B)


def test_a_changed_default_is_refused_and_naming_the_old_one_resumes(monkeypatch):
    recorded = settings.settings_of(SANE_2B)  # made under today's default, one gene per child
    monkeypatch.setitem(sane.OPTIONS, "mutation", "per-weight")  # the default switched
    assert settings.settings_of(SANE_2B)["strategy"]["mutation"] == "per-weight"
    assert not settings.same_settings("sane", recorded, settings.settings_of(SANE_2B))
    old = SANE_2B.replace(static={"mutation": "one-gene"})
    assert settings.same_settings("sane", recorded, settings.settings_of(old))
    # A file from before strategies and options were recorded: its legacy value holds it.
    older = _older(recorded, "strategy", "options", "hparams", "physics")
    assert not settings.same_settings("sane", older, settings.settings_of(SANE_2B))
    assert settings.same_settings("sane", older, settings.settings_of(old))


def test_a_changed_hyperparameter_default_is_refused(monkeypatch):
    recorded = settings.settings_of(SANE_2B)
    recorded["hparams"]["cauchy_scale"] = 0.5  # as if made when the default was 0.5
    assert not settings.same_settings("sane", recorded, settings.settings_of(SANE_2B))
    named = SANE_2B.replace(traced={"cauchy_scale": 0.5})
    assert settings.same_settings("sane", recorded, settings.settings_of(named))


def test_older_files_compare_what_was_given():
    # A per-gene SANE sweep of d06585c-d6bca4e: its option given, no strategy recorded.
    per_weight = SANE_2B.replace(static={"mutation": "per-weight"})
    older = _older(settings.settings_of(per_weight), "strategy", "options", "hparams", "physics")
    assert settings.same_settings("sane", older, settings.settings_of(per_weight))
    assert not settings.same_settings("sane", older, settings.settings_of(SANE_2B))
    # Without resolved hyperparameters the traced settings are compared as given.
    named = _older(settings.settings_of(SANE_2B.replace(traced={"mutation_rate": 0.1})), "hparams")
    assert not settings.same_settings("sane", named, settings.settings_of(SANE_2B))


@pytest.mark.parametrize(
    "damage",
    [
        {"strategy": [1]},
        {"options": "auto"},
        {"options": {"colour": 1}},
        {"static": {"colour": 1}},
        {"hparams": {"gone": 1.0}},
        {"physics": None},
    ],
    ids=["strategy", "options", "unknown-option", "unknown-static", "unknown-hparam", "physics"],
)
def test_damaged_or_foreign_records_are_another_run(damage):
    recorded = settings.settings_of(SANE_2B)
    assert not settings.same_settings("sane", {**recorded, **damage}, settings.settings_of(SANE_2B))


def _spec(cell: cells.Cell, grid: dict) -> dict:
    from experiments import sweep

    return sweep.spec_of(cell, grid, 4, 0, 1000, 64)


def _same_sweep(saved: dict, now: dict) -> bool:
    from experiments import sweep

    return sweep.same_spec(json.loads(json.dumps(saved)), now)


def test_every_grid_point_resolves_on_its_own():
    # CMA-ES's restart rule follows its population size, an axis here: naming the base's
    # default for it would change the other point.
    cmaes = cells.Cell(task="2a", method="cmaes")
    grid = {"population_size": [6, 30]}
    named = cmaes.replace(traced={"restart_gens": 34})
    assert settings.settings_of(named)["hparams"] == settings.settings_of(cmaes)["hparams"]
    assert not _same_sweep(_spec(cmaes, grid), _spec(named, grid))
    evosax = cells.Cell(task="1b", method="evosax:CMA_ES")
    grid = {"network": ["one-unit", "hidden-output"]}
    fixed = evosax.replace(static={"population_size": 8})  # the one-unit network's default
    assert not _same_sweep(_spec(evosax, grid), _spec(fixed, grid))
    # Named defaults that no axis moves resume.
    cosyne, grid = cells.Cell(task="1a"), {"mutation_rate": [0.1, 0.3]}
    both = cosyne.replace(static={"subpop_size": 20}, traced={"cauchy_scale": 3.0})
    assert _same_sweep(_spec(cosyne, grid), _spec(both, grid))
    assert not _same_sweep(_spec(cosyne, grid), _spec(cosyne, {"mutation_rate": [0.1, 0.2]}))


def test_an_older_sweep_compares_its_settings_as_given():
    def older(cell, grid):
        spec = _spec(cell, grid)
        return {k: v for k, v in spec.items() if k not in (*settings.RESOLVED, "settings_digest")}

    cosyne, grid = cells.Cell(task="1a"), {"mutation_rate": [0.1]}
    assert _same_sweep(older(cosyne, grid), _spec(cosyne, grid))
    for static in ({"network": "hidden-output"}, {"loop": "algorithm2"}, {"subpop_size": 30}):
        assert not _same_sweep(older(cosyne, grid), _spec(cosyne.replace(static=static), grid))
    assert not _same_sweep(older(cosyne, grid), _spec(cosyne.replace(traced={"gravity": -9}), grid))
    # SANE's sweeps from before the mutation option: one gene per child, named or not.
    grid = {"mutation_rate": [0.1]}
    assert _same_sweep(older(SANE_2B, grid), _spec(SANE_2B.replace(static=ONE_GENE), grid))
    for static in ({"mutation": "per-weight"}, {"network": "feed_forward"}):
        assert not _same_sweep(older(SANE_2B, grid), _spec(SANE_2B.replace(static=static), grid))
