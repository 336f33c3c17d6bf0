"""``cosyne-jax solve`` and ``cosyne-jax replay``: run CoSyNE on a task, replay a controller."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from experiments import controller, paper, runner
from experiments.io import versions, write_json_atomic
from physics import _validate

COUNTING = (
    "every episode counts; a run stops at the first solver in evaluation order within its "
    "generation; with damping fitness the per-generation 100,000-step test of the best network is "
    "not counted"
)


def add_cell_arguments(p: argparse.ArgumentParser, default_seeds: int = 50) -> None:
    """The arguments every job that runs cells shares (solve, sweep)."""
    p.add_argument("--task", choices=("1a", "1b", "2a", "2b"), default="2b")
    p.add_argument("--fitness", choices=("standard", "damping"), default="standard")
    p.add_argument("--method", default="cosyne", help="cosyne (default) or evosax:<Strategy>")
    p.add_argument("--seeds", type=int, default=default_seeds, help="independent runs")
    p.add_argument("--seed", type=int, default=0, help="base seed; run i uses fold_in(seed, i)")
    p.add_argument("--network", choices=("one-unit", "hidden-output"), default="one-unit")
    p.add_argument("--subpop-size", type=int, help="m (default: 20 one pole, 30 two poles)")
    p.add_argument("--population-size", type=int, help="evosax lambda (default 4 + 3 ln n)")
    p.add_argument(
        "--preset",
        choices=("default", "paper", "g07", "algorithm2"),
        default="default",
        help="CoSyNE configuration: default (measured best), paper (its hyperparameters), g07 "
        "(the authors' code: burst), algorithm2 (the literal loop); flags below override it",
    )
    p.add_argument("--loop", choices=("g07", "paper"), help="default: from --preset")
    p.add_argument("--stagnation", choices=("restart", "burst", "none"), help="from --preset")
    p.add_argument("--permutation", choices=("all", "eq1"), help="default: all")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="any traced setting: a hyperparameter (evosax ones too, e.g. std_init) or a physics "
        "constant (e.g. short_pole_half_length=0.1)",
    )
    p.add_argument("--damping-variant", choices=("state", "observation"), default="state")


def add_solve_arguments(p: argparse.ArgumentParser) -> None:
    add_cell_arguments(p)
    p.add_argument("--max-evals", type=int, default=300_000, help="budget per run")
    p.add_argument("--json", help="write the results JSON here")
    p.add_argument("--save-best", help="write the fastest run's solver as a controller file")
    p.add_argument("--mutation-rate", type=float)
    p.add_argument("--cauchy-scale", type=float)
    p.add_argument("--init-range", type=float)
    p.add_argument("--burst-scale", type=float)
    p.add_argument("--stagnation-gens", type=int, help="default: 10 (restart), 20 (burst)")
    p.add_argument("--progress-every", type=int, default=20, help="generations per progress line")


FLAG_SETTINGS = ("mutation_rate", "cauchy_scale", "init_range", "burst_scale", "stagnation_gens")


def parse_assignment(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise ValueError(f"--set expects NAME=VALUE, got {text!r}")
    try:
        number = float(value)
    except ValueError:
        raise ValueError(f"--set {name}: {value!r} is not a number") from None
    return name.strip(), number


def cell_from_args(args) -> runner.Cell:
    """The cell that ``add_cell_arguments``' flags (and solve's hyperparameter flags) describe."""
    static = dict(
        network=args.network,
        subpop_size=args.subpop_size,
        loop=args.loop,
        stagnation=args.stagnation,
        permutation=args.permutation,
        population_size=args.population_size,
    )
    static = {k: v for k, v in static.items() if v is not None}
    traced = {k: getattr(args, k) for k in FLAG_SETTINGS if getattr(args, k, None) is not None}
    traced.update(parse_assignment(a) for a in args.set)
    return runner.Cell(
        task=args.task,
        fitness=args.fitness,
        method=args.method,
        static=static,
        traced=traced,
        damping_variant=args.damping_variant,
        preset=args.preset,
    )


def check_solve_arguments(args) -> None:
    _validate.check_int("--seeds", args.seeds, minimum=1)
    _validate.check_int("--max-evals", args.max_evals, minimum=1, maximum=2**31 - 2)
    _validate.check_int("--progress-every", args.progress_every, minimum=1)
    if args.subpop_size is not None:
        _validate.check_int("--subpop-size", args.subpop_size, minimum=4)
    if args.population_size is not None:
        _validate.check_int("--population-size", args.population_size, minimum=2)
    if args.stagnation_gens is not None:
        _validate.check_int("--stagnation-gens", args.stagnation_gens, minimum=1)
    if args.mutation_rate is not None and not 0.0 <= args.mutation_rate <= 1.0:
        raise ValueError(f"--mutation-rate must lie in [0, 1], got {args.mutation_rate}")
    for name in ("cauchy_scale", "init_range", "burst_scale"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {value}")
    cell = cell_from_args(args)
    strategy, _, task = runner.build(cell)
    runner.hyperparameters(strategy, cell)
    runner.physics_params(task, cell.traced)
    if args.fitness == "damping" and args.task != "2b":
        print(f"note: damping fitness was defined for task 2b; running it on {args.task}")


summarize = runner.summarize


def describe_config(
    cell: runner.Cell, strategy, net, task, hp, seed, seeds, max_evals, params=None
) -> dict:
    """The results JSON's ``config``: everything needed to rerun the cell."""
    fields = dict(vars(hp.inner), init_range=hp.init_range) if hasattr(hp, "inner") else vars(hp)
    hp_leaves = {k: np.asarray(v).tolist() for k, v in fields.items()}
    return dict(
        method=cell.method,
        strategy=dataclasses.asdict(strategy.config)
        if hasattr(strategy, "config")
        else dict(algorithm=strategy.algorithm, population_size=strategy.population_size),
        hparams=hp_leaves,
        settings=dict(preset=cell.preset, static=cell.static, traced=cell.traced),
        network=dict(kind=net.kind, reading=cell.setting("network"), num_weights=net.num_weights),
        task=controller.describe_task(task, params),
        seed=seed,
        seeds=seeds,
        max_evaluations=max_evals,
        damping_variant=cell.damping_variant,
        evaluation_counting=COUNTING,
    )


def cell_results(
    cell, strategy, net, task, hp, res, seed, seeds, max_evals, wall, compile_s, params=None
):
    """The results JSON of one cell (design notes §3)."""
    evals = np.asarray(res.evaluations)
    solved = np.asarray(res.solved)
    stats = summarize(evals, solved)
    return dict(
        task=task.name,
        fitness=cell.fitness,
        row=cell.row,
        method=cell.method,
        config=describe_config(cell, strategy, net, task, hp, seed, seeds, max_evals, params),
        evaluations=evals.tolist(),
        solved=solved.tolist(),
        generations=np.asarray(res.generations).tolist(),
        resets=np.asarray(res.resets).tolist(),
        best_fitness=np.asarray(res.best_fitness, np.float64).tolist(),
        **stats,
        paper_mean_evaluations=paper.mean(cell.method, task.name, cell.fitness),
        wall_s=wall,
        compile_s=compile_s,
        versions=versions(),
    )


def _cell_inputs(cell: runner.Cell):
    strategy, net, task = runner.build(cell)
    return (
        strategy,
        net,
        task,
        runner.hyperparameters(strategy, cell),
        runner.physics_params(task, cell.traced),
    )


def _execute_cell(cell: runner.Cell, seeds: int, seed: int, max_evals: int, **kwargs):
    from cosyne_jax import solve

    strategy, net, task, hp, params = _cell_inputs(cell)
    run = runner.execute(
        solve.seed_keys(seed, seeds),
        strategy,
        net,
        task,
        fitness=cell.fitness,
        max_evaluations=max_evals,
        hparams=hp,
        params=params,
        damping_variant=cell.damping_variant,
        **kwargs,
    )
    return run, (strategy, net, task, hp, params)


def precompile(cell: runner.Cell, seeds: int, seed: int, max_evals: int) -> float:
    """Compile a cell's program without running it (reproduce does this one cell ahead)."""
    return _execute_cell(cell, seeds, seed, max_evals, compile_only=True)[0].compile_s


def run_cell(
    cell: runner.Cell, seeds: int, seed: int, max_evals: int, progress_every=20, log=print
):
    """Run one cell over ``seeds`` seeds; returns (results dict, SolveResult, net, task)."""
    import jax

    from cosyne_jax import solve

    curve = dict(generation=[], evaluations=[], best_fitness=[])

    def report(carry, elapsed):
        done = np.asarray(carry.done)
        curve["generation"].append(int(carry.loop_count))
        curve["evaluations"].append(np.asarray(carry.evaluations).tolist())
        best = np.asarray(carry.states.best_fitness, np.float64)
        curve["best_fitness"].append(np.where(np.isfinite(best), best, 0.0).tolist())
        log(
            f"  generation {int(carry.loop_count):5d}: {int(np.asarray(carry.solved).sum())}/"
            f"{seeds} solved, {int(done.sum())} finished, {elapsed:6.1f} s"
        )

    run, (strategy, net, task, hp, params) = _execute_cell(
        cell, seeds, seed, max_evals, chunk_generations=progress_every, on_chunk=report
    )
    res = jax.device_get(solve.result(run.carry))
    out = cell_results(
        cell,
        strategy,
        net,
        task,
        hp,
        res,
        seed,
        seeds,
        max_evals,
        run.wall_s,
        run.compile_s,
        params,
    )
    # Best fitness so far and evaluations per run after every chunk of generations (per seed).
    out["progress"] = curve
    return out, res, net, task


def run_solve(args) -> int:
    cell = cell_from_args(args)
    strategy, net, task = runner.build(cell)
    size = getattr(strategy, "population_size", None)
    print(
        f"{cell.method} on task {task.name} ({args.fitness} fitness): {net.kind} network, "
        f"{net.num_weights} weights, {size} networks/generation, "
        f"{args.seeds} seeds, budget {args.max_evals:,} evaluations",
        flush=True,
    )
    out, res, net, task = run_cell(
        cell,
        args.seeds,
        args.seed,
        args.max_evals,
        args.progress_every,
        log=lambda line: print(line, flush=True),
    )
    print_table(
        task.name, args.fitness, out, out["paper_mean_evaluations"], out["wall_s"], out["compile_s"]
    )
    if args.json:
        write_json_atomic(args.json, out)
        print(f"wrote {args.json}")
    if args.save_best:
        evals, solved = np.asarray(res.evaluations), np.asarray(res.solved)
        if not solved.any():
            print("no run solved the task; --save-best writes the best network found")
        i = int(np.argmin(np.where(solved, evals, np.iinfo(np.int64).max))) if solved.any() else 0
        controller.save(
            args.save_best,
            net,
            res.best_weights[i],
            task,
            extra=dict(seed=args.seed, run=i, evaluations=int(evals[i]), solved=bool(solved[i])),
            params=runner.physics_params(task, cell.traced),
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
                    net.apply, wj, net.init_carry(jnp.float64), task, dtype=jnp.float64
                )[0]
            )
            verdict = "passes" if score >= generalization.PASS_SCORE else "below"
            print(f"generalization: {score} of 625 starts ({verdict} the >= 200 criterion)")
    return 0
