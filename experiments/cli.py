"""The ``cosyne-jax`` command line: the paper's jobs and the user's."""

from __future__ import annotations

import argparse
import sys
import time

from experiments import animate, reproduce, solve_cmd, sweep_cmd
from physics import _validate


class UsageError(ValueError):
    """Bad command-line input: reported in one line, exit code 2."""


def physics_demo(args) -> int:
    """A fixed stabilising linear controller on task 2a for 100,000 steps (physics showcase)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from physics import episode, tasks

    task = tasks.make("2a")
    params = task.default_params()
    # A discrete LQR gain (shared/bench/sim.c), F = 10 tanh(W.s), written as one logistic unit on
    # the task's scaled inputs: sigma(2 W.s) gives F = 20 (sigma - 0.5) = 10 tanh(W.s).
    lqr = np.array([-0.21069466, -0.3681912, -6.44223865, -1.69113478, 4.48053032, 0.37003677])
    w = np.concatenate([2 * lqr * np.array(task.obs_divisors), [0.0]])

    def policy(weights, carry, obs):
        return carry, jax.nn.sigmoid(weights @ obs)

    batch = args.batch
    weights = jnp.broadcast_to(jnp.asarray(w, jnp.float32), (batch, w.size))
    cfg = episode.EpisodeConfig(max_steps=args.steps)
    run = jax.jit(lambda ws: episode.run(policy, ws, jnp.zeros((batch, 0)), task, params, cfg))
    t0 = time.perf_counter()
    jax.block_until_ready(run(weights))
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    stats = jax.block_until_ready(run(weights))
    wall = time.perf_counter() - t0
    steps = int(np.asarray(stats.balanced).sum())
    print(f"task 2a, linear regulator as one logistic unit, {batch} cart(s), cap {args.steps}")
    print(f"steps balanced: {int(stats.balanced[0])} of {args.steps}")
    print(f"simulated {steps:,} control steps in {wall:.3f} s: {steps / wall / 1e6:.2f} M steps/s")
    print(f"(compile {compile_s - wall:.2f} s; each step = two RK4 steps of 0.01 s)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="cosyne-jax",
        description="CoSyNE (Gomez, Schmidhuber & Miikkulainen 2008) and pole balancing in JAX.",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("physics-demo", help="a linear regulator balancing two poles (task 2a)")
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--batch", type=int, default=1)
    p.set_defaults(func=physics_demo, check=_check_physics_demo)
    s = sub.add_parser("solve", help="run CoSyNE on a pole-balancing task over many seeds")
    solve_cmd.add_solve_arguments(s)
    s.set_defaults(func=solve_cmd.run_solve, check=solve_cmd.check_solve_arguments)
    r = sub.add_parser("replay", help="replay a controller file in float64")
    solve_cmd.add_replay_arguments(r)
    r.set_defaults(func=solve_cmd.run_replay, check=solve_cmd.check_replay_arguments)
    a = sub.add_parser("animate", help="a controller file as a GIF and a trajectory plot")
    animate.add_arguments(a)
    a.set_defaults(func=animate.run, check=animate.check)
    rp = sub.add_parser("reproduce", help="the paper's Tables 1-4: every row x method, a report")
    reproduce.add_arguments(rp)
    rp.set_defaults(func=reproduce.run, check=reproduce.check)
    w = sub.add_parser("sweep", help="a grid of settings over seeds, resumable")
    sweep_cmd.add_arguments(w)
    w.set_defaults(func=sweep_cmd.run, check=sweep_cmd.check)
    d = sub.add_parser("demo", help="the main job (make demo): solve task 2b over 50 seeds")
    d.set_defaults(func=demo, check=None)
    return ap


def _check_physics_demo(args):
    _validate.check_int("--steps", args.steps, minimum=1)
    _validate.check_int("--batch", args.batch, minimum=1)


def demo(args) -> int:
    """The hardest task of the paper, 2b (two poles, no velocities), over 50 seeds."""
    ns = build_parser().parse_args(["solve", "--task", "2b", "--seeds", "50"])
    solve_cmd.check_solve_arguments(ns)
    return solve_cmd.run_solve(ns)


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        if args.check is not None:
            args.check(args)
        from experiments import runner

        runner.enable_compilation_cache()
        return int(args.func(args) or 0)
    except (UsageError, ValueError, TypeError, ImportError) as err:
        print(f"cosyne-jax {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
