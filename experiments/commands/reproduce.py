"""``cosyne-jax reproduce``: the paper's Tables 1-4, every (row, method) cell, with a report.

Each cell is one compiled run over all its seeds (``experiments.results.run_cell``) and leaves
a results JSON under ``DIR/cells/``; ``--resume`` skips the cells already there (a stopped
reproduction loses nothing it finished; a damaged cell file is run again). ``report.md`` lays the
numbers out like the paper's tables, with the paper's own figures beside them, and per row two
plots: the distribution of evaluations across runs, and best fitness against evaluations.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import time
from pathlib import Path

from cosyne_jax import cosyne
from experiments import cells, methods, plots, report, results
from experiments.commands.solve import check_run_arguments, parse_assignment
from experiments.io import check_output_folder, write_json_atomic, write_text_atomic
from physics import checks

# Baselines whose 2b cells need 10^5-10^6 evaluations per run (docs/baselines.md).
SLOW_ON_2B = ("rwg", "cne", "sane")
# What a reproduction folder holds; any of them means the folder is taken.
OUTPUTS = ("cells", "report.md")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rows", default=",".join(cells.ROWS), help="comma-separated table rows")
    p.add_argument(
        "--methods",
        default="paper",
        help="'paper' (default: every method the paper reports for each row; cosyne-jax methods) "
        "or a list, e.g. cosyne,esp,evosax:CMA_ES (each on every row)",
    )
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--max-evals",
        type=int,
        help="budget per run (default per cell: 20x the paper's mean, at least 100,000)",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="skip cells already in --out")
    p.add_argument(
        "--preset",
        choices=tuple(cosyne.PRESETS),
        default="default",
        help="the CoSyNE configuration (see solve --help); other methods have none",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="METHOD:NAME=VALUE",
        help="a traced setting for one method, e.g. evosax:CMA_ES:std_init=3",
    )


def _split(text: str, what: str) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise ValueError(f"--{what} is empty")
    if len(set(items)) != len(items):
        raise ValueError(f"--{what} repeats an entry: {text}")
    return items


def _settings(args) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for item in args.set:
        method, sep, assignment = item.rpartition(":")
        if not sep or not method:
            raise ValueError(f"--set expects METHOD:NAME=VALUE, got {item!r}")
        name, value = parse_assignment(assignment)
        out.setdefault(method, {})[name] = value
    return out


def cells_of(args) -> list[cells.Cell]:
    rows = _split(args.rows, "rows")
    for row in rows:
        checks.check_choice("--rows entry", row, tuple(cells.ROWS))
    paper_rows = args.methods.strip() == "paper"
    chosen = methods.names() if paper_rows else _split(args.methods, "methods")
    for m in chosen:
        cells.check_method(m)
    settings = _settings(args)
    for m in settings:
        if m not in chosen:
            raise ValueError(f"--set names method {m!r}, which is not in --methods")
    out = []
    for row in rows:
        task, fitness = cells.ROWS[row]
        for m in methods.for_row(row) if paper_rows else chosen:
            preset = args.preset if m == "cosyne" else "default"
            out.append(cells.Cell(task, fitness, m, traced=settings.get(m, {}), preset=preset))
    return out


def budget(args, cell: cells.Cell) -> int:
    """The cell's budget per run: ``--max-evals``, or the method's default for the row."""
    if args.max_evals is not None:
        return args.max_evals
    return methods.default_budget(cell.method, cell.row)


def check(args) -> None:
    if args.max_evals is None:
        args_for_checks = argparse.Namespace(**{**vars(args), "max_evals": 1})
        check_run_arguments(args_for_checks)
    else:
        check_run_arguments(args)
    for cell in cells_of(args):
        cells.inputs(cell)
    out = check_output_folder(args.out, "--out")
    taken = [name for name in OUTPUTS if (out / name).exists()]
    if taken and not args.resume:
        raise ValueError(
            f"{out} already holds a reproduction ({', '.join(taken)}); use --resume or another "
            "--out"
        )


def _saved(path: Path, cell: cells.Cell, args) -> dict | None:
    """A saved cell to reuse under --resume, or None to run it (absent or damaged)."""
    if not (args.resume and path.exists()):
        return None
    try:
        saved = report.read_cell(path, args.seeds)
    except ValueError as err:
        print(f"{err}; running that cell again", flush=True)
        return None
    if not report.matches(saved, cell, args.seeds, args.seed, args.max_evals, results.precision()):
        raise ValueError(
            f"--resume: {path} was made with other seeds, budget, settings or precision; "
            "nothing was changed"
        )
    return saved


def run(args) -> int:
    out = Path(args.out)
    todo = cells_of(args)
    print(f"reproducing {len(todo)} cell(s), {args.seeds} seeds each, into {out}", flush=True)
    heavy = [c for c in todo if c.task == "2b" and c.method in SLOW_ON_2B]
    if heavy:
        names = ", ".join(f"{c.row} {c.method}" for c in heavy)
        print(
            f"note: {names} take hundreds of thousands of evaluations per run (the paper's "
            "means); on a 2-core machine expect tens of minutes for these cells",
            flush=True,
        )
    saved = {i: _saved(report.cell_file(out, c), c, args) for i, c in enumerate(todo)}
    found = []
    t_all = time.perf_counter()
    pending = [c for i, c in enumerate(todo) if saved[i] is None]
    # Compile the cells' programs on a second thread, in order, while the first ones run: XLA's
    # compiler and the simulation then use both cores.
    ahead = concurrent.futures.ThreadPoolExecutor(max_workers=1)
    for c in pending[1:]:
        ahead.submit(results.precompile, c, args.seeds, args.seed, budget(args, c))
    try:
        for k, cell in enumerate(todo, 1):
            head = f"[{k}/{len(todo)}] {cell.row} {cell.method}"
            if saved[k - 1] is not None:
                print(f"{head}: done earlier, skipped", flush=True)
                found.append(saved[k - 1])
                continue
            last = [0.0]

            def log(line, head=head, last=last):
                now = time.perf_counter()
                if now - last[0] > 2.0:
                    last[0] = now
                    print(f"{head}: {line.strip()}", flush=True)

            res, *_ = results.run_cell(cell, args.seeds, args.seed, budget(args, cell), 5, log=log)
            write_json_atomic(report.cell_file(out, cell), res)
            found.append(res)
            ert = f"{res['ert']:,.0f}" if res["ert"] is not None else "-"
            print(
                f"{head}: mean {res['mean_evaluations']:,.0f}, median "
                f"{res['median_evaluations']:,.0f}, solved {res['solved_count']}/{res['runs']}, "
                f"ERT {ert} (wall {res['wall_s']:.1f} s, compile {res['compile_s']:.1f} s)",
                flush=True,
            )
    finally:
        ahead.shutdown(wait=False, cancel_futures=True)
    total = time.perf_counter() - t_all
    figures = {}
    for row in dict.fromkeys(c.row for c in todo):
        mine = [r for r in found if r["row"] == row]
        figures[row] = [
            plots.runtime_plot(mine, out / f"{row}_runtime.png", title=f"task {row}"),
            plots.evaluations_plot(mine, out / f"{row}_evaluations.png", title=f"task {row}"),
            plots.progress_plot(mine, out / f"{row}_progress.png", title=f"task {row}"),
        ]
    write_text_atomic(out / "report.md", report.report(found, figures, total, out))
    print(f"\nwrote {out / 'report.md'} ({total:.1f} s in all)")
    return 0
