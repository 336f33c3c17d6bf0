"""The ``cosyne-jax`` command line: the paper's jobs and the user's.

Every subcommand checks all of its input first (``check``) and reports a bad value in one line
with exit code 2, before anything is computed or written.
"""

from __future__ import annotations

import argparse
import sys

from experiments.commands import (
    animate,
    methods,
    physics_demo,
    replay,
    reproduce,
    solve,
    sweep,
)

COMMANDS = {
    "physics-demo": (physics_demo, "a linear regulator balancing two poles (task 2a)"),
    "solve": (solve, "run CoSyNE (or a baseline, or an evosax strategy) over many seeds"),
    "methods": (methods, "the methods --method takes: paper rows, sources, options"),
    "replay": (replay, "replay a controller file in float64"),
    "animate": (animate, "a controller file as a GIF and a trajectory plot"),
    "reproduce": (reproduce, "the paper's Tables 1-4: every row x method, a report"),
    "sweep": (sweep, "a grid of settings over seeds, resumable"),
}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="cosyne-jax",
        description="CoSyNE (Gomez, Schmidhuber & Miikkulainen 2008) and pole balancing in JAX.",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        module.add_arguments(p)
        p.set_defaults(func=module.run, check=module.check)
    d = sub.add_parser(
        "demo", help="the main job (make demo): solve task 2b over 50 held-out seeds"
    )
    d.set_defaults(func=solve.demo, check=None)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        if args.check is not None:
            args.check(args)
        from experiments import execute

        execute.enable_compilation_cache()
        return int(args.func(args) or 0)
    except (ValueError, TypeError, ImportError, OverflowError) as err:
        print(f"cosyne-jax {args.command}: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        # A disk that fills or a folder that turns read-only mid-run: one line, not a trace.
        print(f"cosyne-jax {args.command}: error writing results: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
