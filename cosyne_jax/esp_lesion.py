"""ESP's adaptation of the network size: the lesion test (Gomez 2003; Gomez et al. 2008, App. B).

When a phase between two bursts gains nothing over the phase before it, ESP tests the units of
its best network before bursting: the network is evaluated intact and with each active unit
lesioned (masked off) in turn. If some unit can go while the network keeps at least
``lesion_threshold`` (0.8 in the ESP code) of its intact fitness, the unit whose loss costs least
is removed; otherwise a fresh, random subpopulation is added as a new unit (up to ``max_units``).
Either way the subpopulations then burst around the (possibly changed) best network.

The test is one generation of the solve loop: ``rows`` marks the 1 + Z rows of the generation
that are evaluated (row 0 intact, row 1 + k without slot k; the rest are not run) with their unit
masks, and ``decide`` reads their fitness. Those episodes count as evaluations.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from cosyne_jax import operators

Array = jax.Array


def rows(active: Array, population_size: int) -> tuple[Array, Array]:
    """(evaluate (P,), unit masks (P, Z)) of a lesion-test generation for the slots `active` (Z,).

    Row 0 is the network intact, row 1 + k the network without slot k (evaluated only if slot k
    is active); rows beyond 1 + Z are not evaluated.
    """
    z = active.shape[0]
    lesioned = jnp.arange(population_size) - 1  # the slot row r knocks out; -1, >= Z: none
    masks = active[None, :] & (jnp.arange(z)[None, :] != lesioned[:, None])
    evaluate = (lesioned == -1) | ((lesioned < z) & active[jnp.clip(lesioned, 0, z - 1)])
    return evaluate, masks


def decide(key: Array, config, state, fitness: Array, hparams) -> dict:
    """What a lesion test changes: remove the least needed unit, or else add a subpopulation.

    Args:
      key: PRNG key for the new subpopulation (and, in FR networks, its incoming weights).
      config: ``cosyne_jax.esp.EspConfig``.
      state: ``cosyne_jax.esp.EspState`` of the generation that ran the test.
      fitness: (P,) the test generation's fitness, in the row order of ``rows``.
      hparams: ``cosyne_jax.esp.EspParams`` (``lesion_threshold``, ``init_range``).
    Returns:
      the fields ``cosyne_jax.esp.Esp.tell`` merges into the next state (``burst`` is True).
    """
    cfg = config
    z, n, g = cfg.max_units, cfg.subpop_size, cfg.gene_length
    key_pop, key_rec = jax.random.split(key)
    intact = fitness[0]
    lesioned = jnp.where(state.active, fitness[1 : 1 + z], -jnp.inf)
    weakest = jnp.argmax(lesioned)
    units = jnp.sum(state.active)
    remove = (lesioned[weakest] >= hparams.lesion_threshold * intact) & (units > 1)
    add = ~remove & (units < z)
    slot = jnp.argmin(state.active)  # the first free slot

    # A new subpopulation is random (not burst around anything); the center takes its first
    # neuron as the new unit. FR: every unit gets a fresh random weight from the new unit
    # (the ESP code appends one random connection to each neuron).
    new_pop = operators.symmetric_uniform(key_pop, (n, g), hparams.init_range)
    grown = state.center
    if cfg.recurrent:
        column = operators.symmetric_uniform(key_rec, (z,), hparams.init_range)
        grown = grown.at[:, cfg.num_inputs + slot].set(column)
    grown = grown.at[slot].set(new_pop[0])
    slots = jnp.arange(z)
    active = jnp.where(remove & (slots == weakest), False, state.active)
    fresh = add & (slots == slot)
    return dict(
        neurons=jnp.where(fresh[:, None, None], new_pop[None], state.neurons),
        active=active | fresh,
        fresh=fresh,
        center=jnp.where(add, grown, state.center),
        # Fitness just measured: of the lesioned network after a removal, else of the intact one
        # (a unit added now has none yet).
        center_fitness=jnp.where(remove, lesioned[weakest], intact),
        phase_best=state.phase_best,
        prev_best=state.prev_best,
        perf_queue=state.perf_queue,
        perf_count=state.perf_count,
        lesioning=jnp.array(False),
        burst=jnp.array(True),
        added=add,
        removed=remove,
    )
