"""``cosyne-jax solve`` and ``cosyne-jax replay``: run CoSyNE on a task, replay a controller."""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from experiments import controller, paper
from experiments.io import versions, write_json_atomic
from physics import _validate

COUNTING = (
    "every episode counts; a run stops at the first solver in evaluation order within its "
    "generation; with damping fitness the per-generation 100,000-step test of the best network is "
    "not counted"
)


def add_solve_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", choices=("1a", "1b", "2a", "2b"), default="2b")
    p.add_argument("--fitness", choices=("standard", "damping"), default="standard")
    p.add_argument("--seeds", type=int, default=50, help="independent runs (default 50)")
    p.add_argument("--seed", type=int, default=0, help="base seed; run i uses fold_in(seed, i)")
    p.add_argument("--max-evals", type=int, default=300_000, help="budget per run")
    p.add_argument("--json", help="write the results JSON here")
    p.add_argument("--save-best", help="write the fastest run's solver as a controller file")
    p.add_argument("--network", choices=("one-unit", "hidden-output"), default="one-unit")
    p.add_argument("--subpop-size", type=int, help="m (default: 20 one pole, 30 two poles)")
    p.add_argument("--loop", choices=("g07", "paper"), default="g07")
    p.add_argument("--stagnation", choices=("restart", "burst", "none"), default="restart")
    p.add_argument("--permutation", choices=("all", "eq1"), default="all")
    p.add_argument("--mutation-rate", type=float, default=0.3)
    p.add_argument("--cauchy-scale", type=float, default=0.3)
    p.add_argument("--init-range", type=float, default=10.0)
    p.add_argument("--burst-scale", type=float, default=0.05)
    p.add_argument("--stagnation-gens", type=int, help="default: 10 (restart), 20 (burst)")
    p.add_argument("--damping-variant", choices=("state", "observation"), default="state")
    p.add_argument("--progress-every", type=int, default=20, help="generations per progress line")


def check_solve_arguments(args) -> None:
    _validate.check_int("--seeds", args.seeds, minimum=1)
    _validate.check_int("--max-evals", args.max_evals, minimum=1, maximum=2**31 - 2)
    _validate.check_int("--progress-every", args.progress_every, minimum=1)
    if args.subpop_size is not None:
        _validate.check_int("--subpop-size", args.subpop_size, minimum=4)
    if args.stagnation_gens is not None:
        _validate.check_int("--stagnation-gens", args.stagnation_gens, minimum=1)
    if not 0.0 <= args.mutation_rate <= 1.0:
        raise ValueError(f"--mutation-rate must lie in [0, 1], got {args.mutation_rate}")
    for name in ("cauchy_scale", "init_range", "burst_scale"):
        if not getattr(args, name) > 0:
            raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    if args.fitness == "damping" and args.task != "2b":
        print(f"note: damping fitness was defined for task 2b; running it on {args.task}")


def summarize(evals: np.ndarray, solved: np.ndarray) -> dict:
    ok = evals[solved]
    return dict(
        mean_evaluations=float(evals.mean()),
        mean_evaluations_solved=float(ok.mean()) if ok.size else None,
        median_evaluations=float(np.median(evals)),
        sd_evaluations=float(evals.std(ddof=1)) if evals.size > 1 else 0.0,
        max_evaluations=int(evals.max()),
        solved_count=int(solved.sum()),
        runs=int(evals.size),
        success_rate=float(solved.mean()),
        # Expected running time (COCO): all evaluations spent / successes.
        ert=float(evals.sum() / solved.sum()) if solved.any() else None,
    )


def run_solve(args) -> int:
    import jax
    import jax.numpy as jnp

    from cosyne_jax import cosyne, networks, solve
    from physics import tasks

    task = tasks.make(args.task)
    net = networks.for_task(task, args.network)
    m = args.subpop_size or paper.SUBPOP_SIZE[args.task]
    strat = cosyne.make(
        net, m, loop=args.loop, stagnation=args.stagnation, permutation=args.permutation
    )
    hp = strat.default_params().replace(
        mutation_rate=args.mutation_rate,
        cauchy_scale=args.cauchy_scale,
        init_range=args.init_range,
        burst_scale=args.burst_scale,
    )
    if args.stagnation_gens is not None:
        hp = hp.replace(stagnation=args.stagnation_gens)
    keys = solve.seed_keys(args.seed, args.seeds)
    print(
        f"CoSyNE on task {task.name} ({args.fitness} fitness): {net.kind} network, "
        f"{net.num_weights} weights, m = {m}, {strat.population_size} networks/generation, "
        f"{args.seeds} seeds, budget {args.max_evals:,} evaluations",
        flush=True,
    )
    t0 = time.perf_counter()
    spec, carry, hps, params, budget = solve.prepare(
        keys,
        strat,
        net,
        task,
        fitness=args.fitness,
        max_evaluations=args.max_evals,
        hparams=hp,
        damping_variant=args.damping_variant,
    )
    limit = jnp.int32(0)
    compiled = solve.run_jit.lower(spec, carry, hps, params, budget, limit).compile()
    compile_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    while bool(jnp.any(~carry.done)):
        limit = jnp.int32(int(carry.loop_count) + args.progress_every)
        carry = compiled(carry, hps, params, budget, limit)
        done = np.asarray(carry.done)
        print(
            f"  generation {int(carry.loop_count):5d}: {int(np.asarray(carry.solved).sum())}/"
            f"{args.seeds} solved, {int(done.sum())} finished, {time.perf_counter() - t1:6.1f} s",
            flush=True,
        )
    res = jax.device_get(solve.result(carry))
    wall = time.perf_counter() - t1
    evals = np.asarray(res.evaluations)
    solved = np.asarray(res.solved)
    stats = summarize(evals, solved)
    ref = paper.cosyne_mean(task.name, args.fitness)
    print_table(task.name, args.fitness, stats, ref, wall, compile_s)
    out = dict(
        task=task.name,
        fitness=args.fitness,
        method="cosyne",
        config=dict(
            strategy=dataclasses.asdict(strat.config),
            hparams={k: float(np.asarray(v)) for k, v in hp.__dict__.items()},
            network=dict(kind=net.kind, reading=args.network, num_weights=net.num_weights),
            task=controller.describe_task(task),
            seed=args.seed,
            seeds=args.seeds,
            max_evaluations=args.max_evals,
            damping_variant=args.damping_variant,
            evaluation_counting=COUNTING,
        ),
        evaluations=evals.tolist(),
        solved=solved.tolist(),
        generations=np.asarray(res.generations).tolist(),
        resets=np.asarray(res.resets).tolist(),
        **stats,
        paper_mean_evaluations=ref,
        wall_s=wall,
        compile_s=compile_s,
        versions=versions(),
    )
    if args.json:
        write_json_atomic(args.json, out)
        print(f"wrote {args.json}")
    if args.save_best:
        if not solved.any():
            print("no run solved the task; --save-best writes the best network found")
        i = int(np.argmin(np.where(solved, evals, np.iinfo(np.int64).max))) if solved.any() else 0
        controller.save(
            args.save_best,
            net,
            res.best_weights[i],
            task,
            extra=dict(seed=args.seed, run=i, evaluations=int(evals[i]), solved=bool(solved[i])),
        )
        print(f"wrote {args.save_best} (run {i}, {int(evals[i])} evaluations)")
    return 0


def print_table(task, fitness, s, ref, wall, compile_s) -> None:
    head = ["task", "fitness", "mean", "median", "sd", "max", "solved", "ERT", "paper mean"]
    row = [
        task,
        fitness,
        f"{s['mean_evaluations']:,.0f}",
        f"{s['median_evaluations']:,.0f}",
        f"{s['sd_evaluations']:,.0f}",
        f"{s['max_evaluations']:,}",
        f"{s['solved_count']}/{s['runs']}",
        f"{s['ert']:,.0f}" if s["ert"] is not None else "-",
        f"{ref:,}" if ref is not None else "-",
    ]
    widths = [max(len(a), len(b)) for a, b in zip(head, row, strict=True)]
    print()
    print("  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True)))
    print("  ".join(r.rjust(w) for r, w in zip(row, widths, strict=True)))
    print(
        f"\nwall {wall:.1f} s for all runs (compile {compile_s:.1f} s apart); evaluations: episodes"
    )


def add_replay_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("controller", help="a controller file written by --save-best")
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--no-generalization", action="store_true", help="skip the 625-start test")


def check_replay_arguments(args) -> None:
    _validate.check_int("--steps", args.steps, minimum=1)


def run_replay(args) -> int:
    import jax
    import jax.numpy as jnp

    from physics import episode, generalization

    net, w, task = controller.load(args.controller)
    with jax.enable_x64(True):
        params = task.default_params()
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
                    net.apply, wj, net.init_carry(jnp.float64), task, dtype=jnp.float64
                )[0]
            )
            verdict = "passes" if score >= generalization.PASS_SCORE else "below"
            print(f"generalization: {score} of 625 starts ({verdict} the >= 200 criterion)")
    return 0
