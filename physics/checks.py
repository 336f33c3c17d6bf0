"""Argument checks that run in Python, before tracing, so bad input never becomes an XLA error.

Public: every layer (physics, cosyne_jax, experiments) validates its inputs with these, so a bad
value is reported the same way wherever it enters, naming the parameter and the allowed range.
"""

from __future__ import annotations

import numbers

import jax
import numpy as np


def is_concrete(value) -> bool:
    """True when `value` holds real numbers now (not a tracer or a pytree placeholder)."""
    if isinstance(value, jax.core.Tracer):
        return False
    if isinstance(value, numbers.Number | np.ndarray | np.generic | jax.Array):
        return True
    return isinstance(value, list | tuple) and all(is_concrete(v) for v in value)


def check_positive(name: str, value) -> None:
    """Raise ValueError unless every entry of a concrete `value` is finite and > 0."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=np.float64)
    if arr.size == 0 or not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ValueError(f"{name} must be finite and > 0, got {np.asarray(value).tolist()}")


def check_finite(name: str, value) -> None:
    """Raise ValueError unless every entry of a concrete `value` is finite."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {np.asarray(value).tolist()}")


def check_nonnegative(name: str, value) -> None:
    """Raise ValueError unless every entry of a concrete `value` is finite and >= 0."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or not np.all(arr >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {np.asarray(value).tolist()}")


def check_int(name: str, value, *, minimum: int = 1, maximum: int | None = None) -> int:
    """Return `value` as an int, or raise if it is not an integer in [minimum, maximum]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if value < minimum or (maximum is not None and value > maximum):
        hi = "" if maximum is None else f" and <= {maximum}"
        raise ValueError(f"{name} must be >= {minimum}{hi}, got {value}")
    return value


def check_choice(name: str, value, choices) -> None:
    """Raise ValueError unless `value` is one of `choices`."""
    if value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ValueError(f"unknown {name} {value!r}; allowed: {allowed}")


def check_integral(name: str, value) -> None:
    """Raise ValueError unless every entry of a concrete `value` is a whole number."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
        raise ValueError(f"{name} must be a whole number, got {np.asarray(value).tolist()}")


def check_float_array(name: str, value) -> None:
    """Raise TypeError unless `value` has a floating dtype (JAX would fail deep in tracing)."""
    dtype = getattr(value, "dtype", None)
    if dtype is None:
        dtype = np.asarray(value).dtype
    if not np.issubdtype(dtype, np.floating):
        raise TypeError(f"{name} must be a float array, got dtype {dtype}; use .astype(float)")


def check_probability(name: str, value) -> None:
    """Raise ValueError unless every entry of a concrete `value` is finite and in [0, 1]."""
    if not is_concrete(value):
        return
    check_finite(name, value)
    arr = np.asarray(value, dtype=np.float64)
    if np.any(arr < 0) or np.any(arr > 1):
        raise ValueError(f"{name} must lie in [0, 1], got {np.asarray(value).tolist()}")
