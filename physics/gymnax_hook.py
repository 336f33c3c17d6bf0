"""Register the pole tasks with gymnax whenever gymnax is imported, without importing it here.

Importing gymnax takes about 1.5 s (its environments pull in seaborn and scipy), more than all
of this project's modules together, and most runs never touch it. So ``install()`` (called by
``import physics``) registers at once when gymnax is already imported, and otherwise puts a
one-shot finder on ``sys.meta_path`` that lets the normal import of gymnax run and then imports
``physics.gymnax_env``, which registers the names. Either way ``gymnax.make("PoleBalancing-2b")``
works in any program that has imported ``physics`` (or ``cosyne_jax``), in either order.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
import warnings


class _RegisterAfterImport(importlib.abc.MetaPathFinder):
    """Finds nothing itself; wraps the real loader of ``gymnax`` to register after it runs."""

    def find_spec(self, fullname, path, target=None):
        if fullname != "gymnax":
            return None
        _remove()  # one shot, and no recursion into the lookup below
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            _register()

        spec.loader.exec_module = exec_module
        return spec


def _register() -> None:
    try:
        import physics.gymnax_env  # noqa: F401  (registers on import)
    except ImportError as err:  # gymnax imported but unusable: say so, do not break its import
        warnings.warn(f"pole tasks not registered with gymnax: {err}", stacklevel=2)


def _remove() -> None:
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _RegisterAfterImport)]


def install() -> None:
    """Register now if gymnax is imported, else when it is (idempotent)."""
    if "gymnax" in sys.modules:
        _register()
        return
    if not any(isinstance(f, _RegisterAfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterAfterImport())
