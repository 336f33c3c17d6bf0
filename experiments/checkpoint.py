"""Checkpoints: a run's carry as plain ``.npz`` arrays, so a stopped sweep resumes exactly.

A carry is saved leaf by leaf in ``jax.tree.flatten`` order, PRNG keys as their raw data, with the
batch it belongs to. Loading checks it against a fresh carry of the same batch (shapes, dtypes,
no NaN); a checkpoint that is unreadable, damaged or belongs to another batch is reported and
treated as absent, so the batch is run again from the start with the same results.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from experiments.io import write_bytes_atomic


def save_carry(path: Path, batch: int, carry) -> None:
    """The carry of a batch in flight as ``.npz``, written atomically."""
    arrays = {}
    for i, leaf in enumerate(jax.tree.leaves(carry)):
        if jnp.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            leaf = jax.random.key_data(leaf)
        arrays[f"leaf_{i:03d}"] = np.asarray(leaf)
    arrays["batch"] = np.asarray(batch)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    write_bytes_atomic(path, buf.getvalue())


def _read(path: Path, batch: int, fresh):
    leaves, treedef = jax.tree.flatten(fresh)
    with np.load(path, allow_pickle=False) as data:
        if "batch" not in data.files:
            raise ValueError("it records no batch")
        if int(data["batch"]) != batch:
            return None
        out = []
        for i, leaf in enumerate(leaves):
            name = f"leaf_{i:03d}"
            if name not in data.files:
                raise ValueError(f"it lacks {name}")
            saved = data[name]
            is_key = jnp.issubdtype(leaf.dtype, jax.dtypes.prng_key)
            want = jax.random.key_data(leaf) if is_key else leaf
            if saved.shape != want.shape or saved.dtype != want.dtype:
                raise ValueError(f"{name} has shape {saved.shape} {saved.dtype}, not {want.shape}")
            if np.issubdtype(saved.dtype, np.floating) and np.isnan(saved).any():
                raise ValueError(f"{name} holds NaN")
            if is_key:
                saved = jax.random.wrap_key_data(saved, impl=jax.random.key_impl(leaf))
            out.append(jnp.asarray(saved))
    return jax.tree.unflatten(treedef, out)


def load_carry(path: Path, batch: int, fresh, log: Callable[[str], None] = print):
    """The saved carry for ``batch``, or None (no checkpoint, another batch's, or damaged)."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        return _read(path, batch, fresh)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as err:
        log(f"checkpoint {path} is damaged ({err}); running batch {batch + 1} from its start")
        return None
