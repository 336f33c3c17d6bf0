"""What a run's files record of its settings, and what ``--resume`` compares: resolved values.

A stopped sweep (``sweep.json``) or reproduction (one file per cell) may be resumed only by the
run that made it, or its numbers would mix two configurations. The files record each setting in
two forms: as the user gave it (``static``: the options, ``traced``: ``--set`` and the like) and
as it was resolved (``strategy``: the strategy's static configuration, defaults and "auto" sizes
filled in; ``options``: every static option's value; ``hparams``: every traced hyperparameter;
``physics``: the cart's constants). ``same_settings`` compares the resolved forms, so:

- a default that changed between builds cannot carry a resumed run onto the new value unnoticed
  (the file records the value it ran with, and the run now resolves another);
- giving a default's value explicitly (``--option mutation=one-gene``, ``--subpop-size 20``,
  ``--set mutation_rate=...``) resumes a run made without it, since both resolve alike.

Files from before a resolved form was recorded fall back: a strategy setting the file predates is
held to the value runs had then (``LEGACY_SETTINGS``), and an option or traced setting is compared
as given, with today's default for what was not given.
"""

from __future__ import annotations

import json

from experiments import cells, controller, results

# Strategy settings that results files written before the setting existed ran with: a file that
# lacks one was made under this value (SANE's ``mutation`` came in at d06585c; SANE had mutated
# one gene per child). ``--resume`` then refuses such a file for a run under another value.
LEGACY_SETTINGS = {"sane": {"mutation": "one-gene"}}

# The keys of ``settings_of``: what a file records of its settings, given and resolved.
KEYS = ("strategy", "options", "hparams", "physics", "static", "traced")


def settings_of(cell: cells.Cell) -> dict:
    """A cell's settings as given (``static``, ``traced``) and resolved (the rest), as JSON holds
    them (tuples as lists)."""
    strategy, _, task = cells.build(cell)
    hp = cells.hyperparameters(strategy, cell)
    params = cells.physics_params(task, cell.traced)
    out = dict(
        strategy=results.describe_strategy(strategy),
        options=cells.resolved_static(cell),
        hparams=results.hparam_leaves(hp),
        physics=controller.describe_task(task, params)["physics"],
        static=cell.static,
        traced=cell.traced,
    )
    return json.loads(json.dumps(out))


def same_strategy(method: str, recorded, current: dict, given: dict | None = None) -> bool:
    """Whether a results file's ``strategy`` (``describe_strategy``, as the file recorded it)
    describes the strategy ``current`` describes: every recorded setting equal, and a setting
    the file predates equal to the option the file gave for it (``given``) or else to its value
    in ``LEGACY_SETTINGS``. A file that recorded none is held to those values only."""
    recorded = {} if recorded is None else recorded
    if not isinstance(recorded, dict):
        return False
    legacy = dict(LEGACY_SETTINGS.get(method, {}))
    if isinstance(given, dict):
        legacy |= {k: v for k, v in given.items() if k in legacy and v is not None}
    return _recorded_equal({**legacy, **recorded}, current)


def same_settings(method: str, saved: dict, now: dict) -> bool:
    """Whether the settings a file recorded (``saved``: any of ``KEYS``) are those of the run
    ``now`` (``settings_of``), compared by resolved value where the file recorded it."""
    now = json.loads(json.dumps(now))
    if not same_strategy(method, saved.get("strategy"), now["strategy"], saved.get("static")):
        return False
    if not _same_options(method, saved, now):
        return False
    if "hparams" in saved and "physics" in saved:
        return _recorded_equal(saved["hparams"], now["hparams"]) and _recorded_equal(
            saved["physics"], now["physics"]
        )
    return saved.get("traced", {}) == now["traced"]


def _same_options(method: str, saved: dict, now: dict) -> bool:
    options, given, recorded = now["options"], saved.get("static", {}), saved.get("options")
    if not isinstance(given, dict) or not set(given) <= set(options):
        return False
    if recorded is not None and not (isinstance(recorded, dict) and set(recorded) <= set(options)):
        return False
    strategy = saved.get("strategy") if isinstance(saved.get("strategy"), dict) else {}
    legacy = LEGACY_SETTINGS.get(method, {})
    for name, value in options.items():
        # A strategy setting is compared resolved by same_strategy ("auto" sizes filled in).
        if name in now["strategy"] and (name in strategy or name in legacy):
            continue
        if recorded is not None and name in recorded:
            was = recorded[name]
        else:  # an older file: as given, None (not given) being the default
            was = value if given.get(name) is None else given[name]
        if was != value:
            return False
    return True


def _recorded_equal(recorded, current: dict) -> bool:
    """Every recorded entry present and equal in ``current`` (entries newer than the file are
    not compared: the file cannot say what it ran with)."""
    if not isinstance(recorded, dict):
        return False
    now = json.loads(json.dumps(current))
    return all(k in now and now[k] == v for k, v in recorded.items())
