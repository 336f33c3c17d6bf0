"""``cosyne-jax physics-demo``: a fixed linear regulator balancing two poles (task 2a)."""

from __future__ import annotations

import argparse
import time

from physics import checks

MAX_STEPS = 10_000_000
MAX_BATCH = 1 << 20


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--batch", type=int, default=1)


def check(args) -> None:
    checks.check_int("--steps", args.steps, minimum=1, maximum=MAX_STEPS)
    checks.check_int("--batch", args.batch, minimum=1, maximum=MAX_BATCH)
    if args.steps * args.batch > 10**10:
        raise ValueError(
            f"--steps x --batch = {args.steps * args.batch:,} control steps; the limit is 1e10 "
            "(about 15 minutes on a laptop CPU)"
        )


def run(args) -> int:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from physics import episode, tasks

    task = tasks.make("2a")
    params = task.default_params()
    # A discrete LQR gain for the double pole, F = 10 tanh(W.s), written as one logistic unit on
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
