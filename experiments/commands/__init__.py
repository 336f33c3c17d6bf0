"""The ``cosyne-jax`` subcommands, one module each: ``add_arguments(parser)``, ``check(args)``
(every check that can fail, run before any computing) and ``run(args) -> exit code``.

Commands only parse, check, print and write; the work they describe lives in the library modules
of ``experiments`` (``cells``, ``results``, ``sweep``, ``report``, ``animation``, ``controller``).
``arguments`` is not a subcommand: it holds the flags that the commands running cells share
(``solve``, ``sweep``, ``reproduce``) and their checks.
"""
