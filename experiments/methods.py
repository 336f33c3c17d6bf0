"""The methods the command line runs, with the paper's rows for each (Tables 1-4, Section 5.2).

CoSyNE and the neuroevolution baselines are strategies of ``cosyne_jax`` (one module each, with
``make(task, **options) -> (strategy, network)`` and its ``OPTIONS``); ``evosax:<Strategy>`` runs
any distribution-based evosax strategy through ``cosyne_jax.evosax_adapter`` with its defaults.
``cosyne-jax methods`` prints this table.
"""

from __future__ import annotations

import dataclasses
import importlib
from types import ModuleType

ALL_ROWS = ("1a", "1b", "2a", "2b", "2b-damping")


@dataclasses.dataclass(frozen=True)
class Method:
    """One method of the comparison: its name here, in the paper, and where it comes from."""

    name: str
    paper_name: str
    rows: tuple[str, ...]  # the rows of Tables 1-4 where the paper reports it
    section: str
    source: str
    module: str | None = None  # the cosyne_jax module with make(task, **options)


METHODS = {
    m.name: m
    for m in (
        Method("cosyne", "CoSyNE", ALL_ROWS, "Section 4", "this paper (G07 loop)"),
        Method(
            "rwg",
            "RWG",
            ALL_ROWS,
            "Section 5.2",
            "random weight guessing (Schmidhuber & Hochreiter's guessing experiments)",
            "cosyne_jax.rwg",
        ),
        Method(
            "cne",
            "CNE",
            ALL_ROWS,
            "Section 5.2, Appendix B",
            "the authors' conventional neuroevolution, after Wieland (1991)",
            "cosyne_jax.cne",
        ),
        Method(
            "sane",
            "SANE",
            ALL_ROWS,
            "Section 5.2, Appendix B",
            "Moriarty & Miikkulainen (1996, 1997): neurons and blueprints",
            "cosyne_jax.sane",
        ),
        Method(
            "esp",
            "ESP",
            ALL_ROWS,
            "Section 5.2, Appendix B",
            "Gomez & Miikkulainen (1997, 1999), Gomez (2003): enforced subpopulations",
            "cosyne_jax.esp",
        ),
        Method(
            "ep",
            "EP",
            ("2a",),
            "Section 5.2",
            "Saravanan & Fogel (1995): self-adaptive evolutionary programming",
            "cosyne_jax.ep",
        ),
        Method(
            "cmaes",
            "CMA-ES",
            ("1a", "2a", "2b", "2b-damping"),
            "Section 5.2",
            "Igel (2003): CMA-ES (Hansen & Ostermeier 2001) through evosax, with restarts",
            "cosyne_jax.cmaes",
        ),
    )
}
EVOSAX_PREFIX = "evosax:"


def names() -> tuple[str, ...]:
    """Every method name ``--method`` takes (``evosax:<Strategy>`` besides these)."""
    return tuple(METHODS)


def is_baseline(name: str) -> bool:
    """A method built by a ``cosyne_jax`` module's ``make`` (not CoSyNE, not evosax)."""
    return name in METHODS and METHODS[name].module is not None


def module(name: str) -> ModuleType:
    """The ``cosyne_jax`` module of a baseline."""
    spec = METHODS[name]
    if spec.module is None:
        raise ValueError(f"method {name!r} has no baseline module")
    return importlib.import_module(spec.module)


def options(name: str) -> dict:
    """A baseline's static options and their defaults."""
    return dict(module(name).OPTIONS)


def paper_name(name: str) -> str | None:
    """The method's name in the paper's tables (None for evosax strategies)."""
    spec = METHODS.get(name)
    return spec.paper_name if spec else None


def for_row(row: str) -> tuple[str, ...]:
    """The methods the paper reports for a row, in the registry's order."""
    return tuple(m.name for m in METHODS.values() if row in m.rows)


def default_budget(name: str, row: str) -> int:
    """A per-run budget that lets every run the paper counts as solved solve: 20x its mean.

    At least 100,000 evaluations; a method the paper does not report on the row gets 100,000.
    """
    from experiments import paper

    task, _, damping = row.partition("-")
    published = paper.mean(name, task, "damping" if damping else "standard")
    return int(min(max(100_000, 20 * (published or 0)), 2**31 - 2))
