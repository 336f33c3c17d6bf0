"""cosyne_jax: CoSyNE (Gomez, Schmidhuber & Miikkulainen 2008, Section 4) in JAX.

Modules: ``networks`` (controllers), ``operators`` (permutation, crossover, Cauchy mutation),
``cosyne`` (the strategy), ``solve`` (the seed-batched generation loop).
"""

from cosyne_jax import cosyne, networks, operators, solve
from cosyne_jax.cosyne import Cosyne, CosyneConfig, CosyneParams, CosyneState
from cosyne_jax.solve import SolveResult, seed_keys

__all__ = [
    "Cosyne",
    "CosyneConfig",
    "CosyneParams",
    "CosyneState",
    "SolveResult",
    "cosyne",
    "networks",
    "operators",
    "seed_keys",
    "solve",
]
