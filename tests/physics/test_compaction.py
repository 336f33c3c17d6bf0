"""physics.compaction: the engines on a synthetic chunk, and lanes named ``fixed``.

The episode-level checks (every engine against a plain masked scan) are in test_episode.py; here
each engine runs a chunk whose result is easy to state, with and without ``fixed`` keys.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from physics import compaction
from physics.episode import EpisodeConfig

BATCH = 37  # not a multiple of any group width or slab


def _chunk(lanes):
    """Eight steps of a counter that stops at its lane's target; weights only read."""

    def step(ln, _):
        live = ~ln["done"]
        out = dict(ln)
        out["count"] = ln["count"] + live.astype(jnp.int32)
        out["acc"] = ln["acc"] + jnp.where(live, ln["weights"].sum(axis=-1), 0.0)
        out["done"] = ln["done"] | (out["count"] >= ln["target"])
        return out, None

    return jax.vmap(lambda lane: jax.lax.scan(step, lane, None, length=8)[0])(lanes)


def _lanes(seed):
    rng = np.random.default_rng(seed)
    target = rng.integers(1, 300, BATCH).astype(np.int32)
    target[:3] = (5, 700, 2000)  # a few long lanes, so every engine repacks
    return dict(
        count=jnp.zeros(BATCH, jnp.int32),
        acc=jnp.zeros(BATCH, jnp.float32),
        done=jnp.asarray(rng.random(BATCH) < 0.1),
        target=jnp.asarray(target),
        weights=jnp.asarray(rng.normal(size=(BATCH, 5)), jnp.float32),
    )


GROUPS_ONLY = dict(compaction="groups", group_sizes=(8, 2, 1))  # BATCH <= group_batch
CONFIGS = [
    dict(compaction="none"),
    dict(compaction="buckets", min_bucket=2),
    GROUPS_ONLY,
    dict(compaction="groups", group_sizes=(4, 1), group_batch=8),  # slabs, then groups
]


@pytest.mark.parametrize("options", CONFIGS)
def test_fixed_keys_change_nothing_but_what_is_written_back(options):
    cfg = EpisodeConfig(**options)
    lanes = _lanes(0)
    plain = jax.jit(lambda ln: compaction.run_to_end(_chunk, ln, BATCH, cfg))(lanes)
    fixed = ("target", "weights")
    kept = jax.jit(lambda ln: compaction.run_to_end(_chunk, ln, BATCH, cfg, fixed))(lanes)
    for key in lanes:
        np.testing.assert_array_equal(np.asarray(kept[key]), np.asarray(plain[key]), err_msg=key)
    # Each lane counted to its target (or stayed as it was if it started done).
    started = ~np.asarray(lanes["done"])
    expect = np.where(started, np.asarray(lanes["target"]), 0)
    np.testing.assert_array_equal(np.asarray(kept["count"]), expect)
    assert np.all(np.asarray(kept["done"]))


@pytest.mark.parametrize("options", CONFIGS)
def test_a_fixed_key_comes_back_as_it_went_in(options):
    # A key named fixed comes back as given, whatever chunk did to it.
    cfg = EpisodeConfig(**options)

    def scribbling(ln):
        out = _chunk(ln)
        out["weights"] = out["weights"] + 1.0
        return out

    lanes = _lanes(1)
    out = jax.jit(lambda ln: compaction.run_to_end(scribbling, ln, BATCH, cfg, ("weights",)))(lanes)
    np.testing.assert_array_equal(np.asarray(out["weights"]), np.asarray(lanes["weights"]))
    if options == GROUPS_ONLY:
        # Every chunk here runs on a group sliced from the batch, whose weights are never
        # written back: each chunk reads the weights as given, so the sums are the plain ones.
        plain = jax.jit(lambda ln: compaction.run_to_end(_chunk, ln, BATCH, cfg))(lanes)
        np.testing.assert_array_equal(np.asarray(out["acc"]), np.asarray(plain["acc"]))


def test_bad_fixed_keys():
    lanes, cfg = _lanes(0), EpisodeConfig()
    with pytest.raises(ValueError, match="fixed names keys that lanes lack: \\['params'\\]"):
        compaction.run_to_end(_chunk, lanes, BATCH, cfg, ("params",))
    with pytest.raises(ValueError, match="fixed cannot name 'done'"):
        compaction.run_to_end(_chunk, lanes, BATCH, cfg, ("done",))
    with pytest.raises(TypeError, match="fixed must be a tuple of key names"):
        compaction.run_to_end(_chunk, lanes, BATCH, cfg, "weights")
