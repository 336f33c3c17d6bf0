"""Published numbers (Gomez, Schmidhuber & Miikkulainen 2008, Tables 1-4) and its settings."""

from __future__ import annotations

# Mean evaluations to solve, CoSyNE rows of Tables 1-4 (50 runs each).
COSYNE = {
    ("1a", "standard"): 98,
    ("1b", "standard"): 127,
    ("2a", "standard"): 954,
    ("2b", "standard"): 1249,
    ("2b", "damping"): 3416,
}

# CMA-ES (Igel 2003) as the paper quotes it, for the peers' comparison.
CMA_ES = {
    ("1a", "standard"): 283,
    ("2a", "standard"): 895,
    ("2b", "standard"): 3521,
    ("2b", "damping"): 6061,
}

# Section 5.3: 20 weights per subpopulation for one pole, 30 for two.
SUBPOP_SIZE = {"1a": 20, "1b": 20, "2a": 30, "2b": 30}


def cosyne_mean(task: str, fitness: str) -> int | None:
    return COSYNE.get((task, fitness))


def mean(method: str, task: str, fitness: str) -> int | None:
    """The paper's mean evaluations for a method on a row, where it reports one."""
    if method == "cosyne":
        return COSYNE.get((task, fitness))
    if method == "evosax:CMA_ES":
        return CMA_ES.get((task, fitness))
    return None
