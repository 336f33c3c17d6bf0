"""CoSyNE's genetic operators as fixed-shape, PRNG-keyed array functions (Section 4).

* ``permute_marked``: permute the marked entries of one subpopulation among themselves (Fig. 4).
* ``eq1_probabilities``: the paper's Eq. 1 marking probability, with the n-th root.
* ``crossover``: 1-point crossover applied to each neuron segment, mate drawn per neuron (G07).
* ``truncated_cauchy``: Cauchy noise of scale a, redrawn while |d| > cut (G07 ``rndCauchy``),
  sampled exactly by inverting the truncated CDF.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array


def permute_marked(key: Array, column: Array, marked: Array) -> Array:
    """Uniformly permute ``column[marked]`` among the marked positions; others stay in place.

    Args:
      key: PRNG key.
      column: shape (P,), one subpopulation.
      marked: bool (P,).
    """
    size = column.shape[0]
    r = jax.random.uniform(key, (size,))
    # The marked entries in random order, first (unmarked ones sort after them).
    sources = jnp.argsort(jnp.where(marked, r, 2.0), stable=True)
    # The k-th marked position (ascending) takes the k-th source: one sort, not two.
    rank = jnp.maximum(jnp.cumsum(marked) - 1, 0)
    return jnp.where(marked, column[sources[rank]], column)


def eq1_probabilities(fitness: Array, has_fitness: Array, num_subpops: int) -> Array:
    """Eq. 1: prob(x_ij) = 1 - ((f(x_ij) - f_min) / (f_max - f_min))^(1/n).

    A weight's fitness is that of the network it was last evaluated in, so one probability per
    network column applies to each of its weights (drawn independently per weight). Entries with no
    fitness (new offspring) get 0. If every fitness is equal, every entry gets 1.
    """
    lo = jnp.min(jnp.where(has_fitness, fitness, jnp.inf))
    hi = jnp.max(jnp.where(has_fitness, fitness, -jnp.inf))
    span = hi - lo
    rel = jnp.where(span > 0, (fitness - lo) / jnp.where(span > 0, span, 1.0), 0.0)
    prob = 1.0 - jnp.clip(rel, 0.0, 1.0) ** (1.0 / num_subpops)
    return jnp.where(has_fitness, prob, 0.0)


def symmetric_uniform(key: Array, shape, init_range: Array | float) -> Array:
    """U[-init_range, init_range] in JAX's default float (float32, or float64 under x64): the
    initial weights and genes of every strategy here."""
    dtype = jnp.zeros(()).dtype
    return jax.random.uniform(key, shape, dtype, -1.0, 1.0) * jnp.asarray(init_range, dtype)


def truncated_cauchy(key: Array, shape, scale: Array, cut: Array, dtype=None) -> Array:
    """Cauchy(0, scale) conditioned on |d| <= cut: what redrawing while |d| > cut samples."""
    dtype = jnp.zeros((), dtype).dtype
    scale = jnp.asarray(scale, dtype)
    cut = jnp.asarray(cut, dtype)
    # CDF(cut) - 1/2, as arctan2: XLA's CPU arctan of a vector of runs' cut / scale rounded
    # differently by how many runs it held (arctan(10) of 40 runs against 20 or 1: every entry;
    # arctan2 of the same: none), so a run's mutations depended on its batch mates
    # (cosyne_jax.devices). scale > 0, so the two are the same angle.
    half_width = jnp.arctan2(cut, scale) / jnp.pi
    u = jax.random.uniform(key, shape, dtype, minval=-1.0, maxval=1.0) * half_width
    return jnp.clip(scale * jnp.tan(jnp.pi * u), -cut, cut)


def segment_tables(segments: tuple[tuple[int, int], ...], num_weights: int):
    """Static per-weight tables: which neuron segment a weight is in, and its offset there."""
    seg_id = np.zeros(num_weights, np.int32)
    offset = np.zeros(num_weights, np.int32)
    covered = np.zeros(num_weights, bool)
    for s, (start, length) in enumerate(segments):
        seg_id[start : start + length] = s
        offset[start : start + length] = np.arange(length)
        covered[start : start + length] = True
    if not covered.all():
        raise ValueError("network segments must cover every weight exactly once")
    lengths = np.array([length for _, length in segments], np.int32)
    return seg_id, offset, lengths


def crossover(
    key: Array, parents: Array, segments: tuple[tuple[int, int], ...], num_parents=None
) -> Array:
    """G07's "1-point crossover per neuron": 2 children per parent, appended in order.

    Parent j (rows sorted best first, nb = len(parents)) mates with a parent drawn uniformly from
    [0, nb) if j = 0, else from [0, j): a better one. For each neuron segment a mate and a cut
    c in {1, ..., len - 1} are drawn; child 1 takes the parent's genes before the cut and the
    mate's from it on, child 2 the reverse. A one-weight segment is copied (child 1 from the
    parent, child 2 from the mate).

    ``num_parents`` (may be traced, <= nb): only the first rows are parents (a subpopulation
    that grows); parent 0 then mates within them, and the children of rows beyond are not used.

    Returns:
      children, shape (2 nb, n): rows [c1_0, c2_0, c1_1, c2_1, ...].
    """
    nb, n = parents.shape
    seg_id, offset, lengths = segment_tables(segments, n)
    num_segs = len(segments)
    key_mate, key_cut = jax.random.split(key)
    first_range = nb if num_parents is None else num_parents
    hi = jnp.maximum(jnp.arange(nb), 1).at[0].set(first_range)  # rand(nb) for j = 0, else rand(j)
    u_mate = jax.random.uniform(key_mate, (nb, num_segs))
    mate = jnp.minimum(jnp.floor(u_mate * hi[:, None]).astype(jnp.int32), hi[:, None] - 1)
    span = jnp.maximum(jnp.asarray(lengths) - 1, 1)[None, :]
    u_cut = jax.random.uniform(key_cut, (nb, num_segs))
    cut = 1 + jnp.minimum(jnp.floor(u_cut * span).astype(jnp.int32), span - 1)  # in [1, len-1]
    mate_w = mate[:, seg_id]  # (nb, n): the mate's index for each weight's segment
    before = jnp.asarray(offset)[None, :] < cut[:, seg_id]
    mates = jnp.take_along_axis(parents, mate_w, axis=0)
    child1 = jnp.where(before, parents, mates)
    child2 = jnp.where(before, mates, parents)
    return jnp.stack([child1, child2], axis=1).reshape(2 * nb, n)
