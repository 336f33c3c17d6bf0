"""A baseline's static options (the keywords of its ``make(task, **options)``): checked, merged.

Every baseline module (``rwg``, ``cne``, ``esp``, ``sane``, ``ep``, ``cmaes``) declares
``OPTIONS`` (each name with its default) and calls ``merge_options`` first in its ``make``, so an
unknown name is refused with the same message for every method, before anything is built, and
``cosyne-jax methods`` lists the same names. ``int_option`` checks a whole-number option.
"""

from __future__ import annotations

from physics import checks


def merge_options(options: dict, allowed: dict, method: str) -> dict:
    """``allowed`` (the defaults) updated with ``options``; ValueError naming any unknown
    option and listing the allowed ones."""
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(
            f"unknown {method} option {', '.join(map(repr, unknown))}; allowed: "
            + ", ".join(allowed)
        )
    return {**allowed, **options}


def int_option(name: str, value, minimum: int = 1) -> int:
    """An integer option >= minimum, or ValueError naming it (bools and floats refused)."""
    try:
        return checks.check_int(name, value, minimum=minimum)
    except TypeError as err:
        raise ValueError(str(err)) from err
