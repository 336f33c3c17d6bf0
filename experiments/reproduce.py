"""``cosyne-jax reproduce``: the paper's Tables 1-4, every (row, method) cell, with a report.

Each cell is one compiled run over all its seeds (``experiments.solve_cmd.run_cell``) and leaves
a results JSON in the solve format under ``DIR/cells/``; ``--resume`` skips the cells already
there (a stopped reproduction loses nothing it finished). ``report.md`` lays the numbers out like
the paper's tables, with the paper's own figures beside them, and per row two plots: the
distribution of evaluations across runs, and best fitness against evaluations.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import re
import time
from pathlib import Path

from experiments import paper, plots, runner, solve_cmd
from experiments.io import write_json_atomic, write_text_atomic
from physics import _validate

ROW_TITLES = {
    "1a": "single pole, velocities given",
    "1b": "single pole, no velocities",
    "2a": "two poles, velocities given",
    "2b": "two poles, no velocities",
    "2b-damping": "two poles, no velocities, damping fitness",
}
PAPER_NAME = {"cosyne": "CoSyNE", "evosax:CMA_ES": "CMA-ES"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rows", default=",".join(runner.ROWS), help="comma-separated table rows")
    p.add_argument("--methods", default="cosyne", help="e.g. cosyne,evosax:CMA_ES,evosax:SNES")
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-evals", type=int, default=100_000, help="budget per run")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="skip cells already in --out")
    p.add_argument(
        "--preset",
        choices=("default", "paper", "g07", "algorithm2"),
        default="default",
        help="the CoSyNE configuration (see solve --help)",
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
        name, value = solve_cmd.parse_assignment(assignment)
        out.setdefault(method, {})[name] = value
    return out


def cells(args) -> list[runner.Cell]:
    rows = _split(args.rows, "rows")
    for row in rows:
        _validate.check_choice("--rows entry", row, tuple(runner.ROWS))
    methods = _split(args.methods, "methods")
    for m in methods:
        runner.check_method(m)
    settings = _settings(args)
    for m in settings:
        if m not in methods:
            raise ValueError(f"--set names method {m!r}, which is not in --methods")
    out = []
    for row in rows:
        task, fitness = runner.ROWS[row]
        for m in methods:
            traced = settings.get(m, {})
            out.append(runner.Cell(task, fitness, m, traced=traced, preset=args.preset))
    return out


def check(args) -> None:
    _validate.check_int("--seeds", args.seeds, minimum=1)
    _validate.check_int("--max-evals", args.max_evals, minimum=1, maximum=2**31 - 2)
    for cell in cells(args):
        strategy, _, task = runner.build(cell)
        runner.hyperparameters(strategy, cell)
    out = Path(args.out)
    if not args.resume and (out / "cells").exists() and any((out / "cells").iterdir()):
        raise ValueError(f"{out} already holds results; use --resume or another --out")


def cell_file(out: Path, cell: runner.Cell) -> Path:
    return out / "cells" / f"{cell.row}__{re.sub(r'[^A-Za-z0-9_]+', '_', cell.method)}.json"


def _matches(saved: dict, cell: runner.Cell, args) -> bool:
    cfg = saved.get("config", {})
    return (
        cfg.get("seeds") == args.seeds
        and cfg.get("seed") == args.seed
        and cfg.get("max_evaluations") == args.max_evals
        and cfg.get("settings", {}).get("traced") == cell.traced
        and cfg.get("settings", {}).get("preset") == cell.preset
    )


def run(args) -> int:
    out = Path(args.out)
    todo = cells(args)
    print(f"reproducing {len(todo)} cell(s), {args.seeds} seeds each, into {out}", flush=True)
    results = []
    t_all = time.perf_counter()
    pending = [c for c in todo if not (args.resume and cell_file(out, c).exists())]
    # Compile the cells' programs on a second thread, in order, while the first ones run: XLA's
    # compiler and the simulation then use both cores.
    ahead = concurrent.futures.ThreadPoolExecutor(max_workers=1)
    for c in pending[1:]:
        ahead.submit(solve_cmd.precompile, c, args.seeds, args.seed, args.max_evals)
    try:
        for k, cell in enumerate(todo, 1):
            path = cell_file(out, cell)
            head = f"[{k}/{len(todo)}] {cell.row} {cell.method}"
            if args.resume and path.exists():
                saved = json.loads(path.read_text())
                if not _matches(saved, cell, args):
                    raise ValueError(
                        f"--resume: {path} was made with other seeds, budget or settings; "
                        "nothing was changed"
                    )
                print(f"{head}: done earlier, skipped", flush=True)
                results.append(saved)
                continue
            last = [0.0]

            def log(line, head=head, last=last):
                now = time.perf_counter()
                if now - last[0] > 2.0:
                    last[0] = now
                    print(f"{head}: {line.strip()}", flush=True)

            res, *_ = solve_cmd.run_cell(cell, args.seeds, args.seed, args.max_evals, 5, log=log)
            write_json_atomic(path, res)
            results.append(res)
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
        mine = [r for r in results if r["row"] == row]
        figures[row] = [
            plots.evaluations_plot(mine, out / f"{row}_evaluations.png", title=f"task {row}"),
            plots.progress_plot(mine, out / f"{row}_progress.png", title=f"task {row}"),
        ]
    write_text_atomic(out / "report.md", report(results, figures, total, out))
    print(f"\nwrote {out / 'report.md'} ({total:.1f} s in all)")
    return 0


def _fmt(v) -> str:
    return "-" if v is None else f"{v:,.0f}"


def report(results: list[dict], figures: dict, total_s: float, out: Path) -> str:
    lines = [
        "# CoSyNE reproduction: Gomez, Schmidhuber & Miikkulainen (2008), Tables 1-4",
        "",
        "Evaluations = episodes until the first network balances 100,000 steps "
        "(every episode counts; damping runs do not count the per-generation 100,000-step test). "
        "Mean +- sd over all runs (an unsolved run counts its whole budget); "
        "ERT = all evaluations spent / runs solved (COCO). "
        "Wall time per run is the batched wall time divided by the runs (all seeds run together).",
        "",
    ]
    for row in dict.fromkeys(r["row"] for r in results):
        mine = [r for r in results if r["row"] == row]
        lines += [
            f"## Table {paper.TABLE_NUMBER[row]}, {row}: {ROW_TITLES[row]}",
            "",
            "| method | evaluations (mean +- sd) | median | solved | ERT | wall per run | paper |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in mine:
            per_run = r["wall_s"] / max(r["runs"], 1)
            lines.append(
                f"| {r['method']} | {r['mean_evaluations']:,.0f} +- {r['sd_evaluations']:,.0f} "
                f"| {r['median_evaluations']:,.0f} | {r['solved_count']}/{r['runs']} "
                f"| {_fmt(r['ert'])} | {per_run * 1000:.0f} ms "
                f"| {_fmt(r.get('paper_mean_evaluations'))} |"
            )
        published = ", ".join(f"{m} {v:,}" for m, v, _ in paper.TABLES[row])
        lines += [
            "",
            f"The paper's Table {paper.TABLE_NUMBER[row]} (mean evaluations): {published}.",
        ]
        for fig in figures.get(row, []):
            if fig:
                lines += ["", f"![{row}]({Path(fig).relative_to(out)})"]
        lines.append("")
    lines.append(f"Total wall time {total_s:.1f} s (compilation included).")
    return "\n".join(lines) + "\n"
