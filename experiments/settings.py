"""What a run's files record of its settings, and what ``--resume`` compares: resolved values.

A stopped sweep (``sweep.json``) or reproduction (one file per cell) may be resumed only by the
run that made it, or its numbers would mix two configurations. The files record each setting in
two forms: as the user gave it (``static``: the options, ``traced``: ``--set`` and the like) and
as it was resolved (``strategy``: the strategy's static configuration, defaults and "auto" sizes
filled in; ``options``: every static option's value; ``hparams``: every traced hyperparameter;
``physics``: the cart's constants). A reproduction's cell is one configuration, compared by
``same_settings``; a sweep is one per grid point, and each point resolves on its own (an axis
can change what another setting defaults to: CMA-ES's restart rule follows its population size),
so ``sweep.json`` records a digest of every point's resolved settings (``digest``). Either way:

- a default that changed between builds cannot carry a resumed run onto the new value unnoticed
  (the file records the value it ran with, and the run now resolves another);
- giving a default's value explicitly (``--option mutation=one-gene``, ``--subpop-size 20``,
  ``--set mutation_rate=...``) resumes a run made without it, since both resolve alike.

Files from before the resolved forms were recorded fall back to the settings as given, compared
literally; a strategy setting such a file predates is held to the option it gave, else to the
value runs had then (``LEGACY_SETTINGS``), so that naming that value resumes it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable

from experiments import cells, controller, results

# Strategy settings that results files written before the setting existed ran with: a file that
# lacks one was made under this value (SANE's ``mutation`` came in at d06585c; SANE had mutated
# one gene per child). ``--resume`` then refuses such a file for a run under another value.
LEGACY_SETTINGS = {"sane": {"mutation": "one-gene"}}

# The keys of ``settings_of``: what a file records of its settings, resolved, then given.
RESOLVED = ("strategy", "options", "hparams", "physics")
KEYS = (*RESOLVED, "static", "traced")


def settings_of(cell: cells.Cell, built=None) -> dict:
    """A cell's settings, resolved and as given (``KEYS``), as JSON holds them (tuples as
    lists). ``built``: the cell's ``cells.build``, where the caller has it."""
    strategy, _, task = cells.build(cell) if built is None else built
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


def digest(grid_cells: Iterable[cells.Cell]) -> str:
    """A SHA-256 of every cell's resolved settings, in order: equal exactly when each cell
    resolves alike (an option the strategy resolves, such as an "auto" size, is counted by the
    strategy's value, not by whether it was named)."""
    built: dict[str, tuple] = {}
    points = []
    for cell in grid_cells:
        key = json.dumps(cell.static, sort_keys=True)
        if key not in built:  # one strategy per static combination, as the sweep compiles
            built[key] = cells.build(cell)
        s = settings_of(cell, built[key])
        s["options"] = {k: v for k, v in s["options"].items() if k not in s["strategy"]}
        points.append({k: s[k] for k in RESOLVED})
    return hashlib.sha256(json.dumps(points, sort_keys=True).encode()).hexdigest()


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
    """Whether the settings a file recorded for one configuration (``saved``: any of ``KEYS``)
    are those of the run ``now`` (``settings_of``): by resolved value where the file recorded
    ``hparams`` and ``physics``, else as given."""
    now = json.loads(json.dumps(now))
    given = saved.get("static", {})
    if not (isinstance(given, dict) and set(given) <= set(now["options"])):
        return False  # an option this method no longer has
    if not same_strategy(method, saved.get("strategy"), now["strategy"], given):
        return False
    if "hparams" not in saved or "physics" not in saved:
        return _same_given(method, saved, now) and saved.get("traced", {}) == now["traced"]
    recorded = saved.get("options")
    if recorded is None:
        resolved = _same_given(method, saved, now)
    else:
        resolved = _same_options(method, saved, now)
    return (
        resolved
        and _recorded_equal(saved["hparams"], now["hparams"])
        and _recorded_equal(saved["physics"], now["physics"])
    )


def _same_options(method: str, saved: dict, now: dict) -> bool:
    """Every option by its recorded resolved value; a strategy setting by the strategy's."""
    recorded, options = saved["options"], now["options"]
    if not (isinstance(recorded, dict) and set(recorded) <= set(options)):
        return False
    strategy = saved.get("strategy") if isinstance(saved.get("strategy"), dict) else {}
    legacy = LEGACY_SETTINGS.get(method, {})
    for name, value in options.items():
        if name in now["strategy"] and (name in strategy or name in legacy):
            continue  # compared resolved by same_strategy ("auto" sizes filled in)
        if recorded.get(name, value) != value:
            return False
    return True


def _same_given(method: str, saved: dict, now: dict) -> bool:
    """An older file's options as given (None for not given), but a legacy strategy setting,
    which ``same_strategy`` holds to the value it ran with, may be named or not."""
    given = saved.get("static", {})
    legacy = LEGACY_SETTINGS.get(method, {})
    names = (set(given) | set(now["static"])) - set(legacy)
    return all(given.get(n) == now["static"].get(n) for n in names)


def _recorded_equal(recorded, current: dict) -> bool:
    """Every recorded entry present and equal in ``current`` (entries newer than the file are
    not compared: the file cannot say what it ran with)."""
    if not isinstance(recorded, dict):
        return False
    now = json.loads(json.dumps(current))
    return all(k in now and now[k] == v for k, v in recorded.items())
