"""``cosyne-jax replay``: a controller file replayed in float64, with the generalization test."""

from __future__ import annotations

import argparse

from experiments import controller
from physics import checks

MAX_STEPS = 10_000_000


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("controller", help="a controller file written by --save-best")
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--no-generalization", action="store_true", help="skip the 625-start test")


def check(args) -> None:
    checks.check_int("--steps", args.steps, minimum=1, maximum=MAX_STEPS)
    controller.load(args.controller)
    controller.load_physics(args.controller)


def run(args) -> int:
    import jax
    import jax.numpy as jnp

    from physics import episode, generalization

    net, w, task = controller.load(args.controller)
    with jax.enable_x64(True):
        params = controller.load_physics(args.controller)
        wj = jnp.asarray(w, jnp.float64)[None]
        carry = jnp.broadcast_to(net.init_carry(jnp.float64), (1, *net.init_carry().shape))
        cfg = episode.EpisodeConfig(max_steps=args.steps)
        stats = episode.run(net.apply, wj, carry, task, params, cfg, dtype=jnp.float64)
        balanced = int(stats.balanced[0])
        print(f"task {task.name}, {net.kind} network, float64 replay")
        print(
            f"steps balanced: {balanced:,} of {args.steps:,}"
            + (" (solved)" if balanced >= args.steps else "")
        )
        if not args.no_generalization:
            score = int(
                generalization.score(
                    net.apply, wj, net.init_carry(jnp.float64), task, params, dtype=jnp.float64
                )[0]
            )
            verdict = "passes" if score >= generalization.PASS_SCORE else "below"
            print(f"generalization: {score} of 625 starts ({verdict} the >= 200 criterion)")
    return 0
