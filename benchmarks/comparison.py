"""The whole neuroevolution comparison of Tables 1-4: every method x row x seeds, timed.

    python benchmarks/comparison.py --out DIR [--seeds N|A:B] [--rows ...] [--methods paper]
        [--jobs J]

Runs ``cosyne-jax reproduce`` (compilation included, a fresh compilation cache unless
``--warm``) and prints, per cell, our mean beside the paper's with their ratio (the fidelity
target is 0.5x-2x), the solved count, and the cell's wall and compile time; then the total.
Writes ``DIR/comparison.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", default="50", help="N (runs 0 to N-1) or A:B, as reproduce takes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rows", default="1a,1b,2a,2b,2b-damping")
    ap.add_argument("--methods", default="paper")
    ap.add_argument("--jobs", type=int, help="cells at a time (reproduce's default: the cores)")
    ap.add_argument("--warm", action="store_true", help="keep the persistent compilation cache")
    args = ap.parse_args()
    out = Path(args.out)
    env = dict(os.environ)
    if not args.warm:
        env["COSYNE_JAX_CACHE"] = tempfile.mkdtemp(prefix="cosyne-jax-cache-")
    cmd = [sys.executable, "-m", "experiments.cli", "reproduce", "--out", str(out)]
    cmd += ["--seeds", args.seeds, "--seed", str(args.seed), "--rows", args.rows]
    cmd += ["--methods", args.methods]
    if args.jobs is not None:
        cmd += ["--jobs", str(args.jobs)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env)
    total = time.perf_counter() - t0
    rows = []
    for path in sorted((out / "cells").glob("*.json")):
        cell = json.loads(path.read_text())
        ref = cell.get("paper_mean_evaluations")
        ratio = cell["mean_evaluations"] / ref if ref else None
        rows.append(
            dict(
                row=cell["row"],
                method=cell["method"],
                mean=cell["mean_evaluations"],
                median=cell["median_evaluations"],
                solved=cell["solved_count"],
                runs=cell["runs"],
                ert=cell["ert"],
                paper=ref,
                ratio=ratio,
                wall_s=cell["wall_s"],
                compile_s=cell["compile_s"],
            )
        )
    print(f"\n{'row':11s} {'method':14s} {'mean':>10s} {'paper':>10s} {'ratio':>6s} solved  wall")
    for r in rows:
        ratio = f"{r['ratio']:.2f}" if r["ratio"] is not None else "-"
        paper = f"{r['paper']:,}" if r["paper"] else "-"
        print(
            f"{r['row']:11s} {r['method']:14s} {r['mean']:10,.0f} {paper:>10s} {ratio:>6s} "
            f"{r['solved']:3d}/{r['runs']:<3d} {r['wall_s']:6.1f} s (compile {r['compile_s']:.1f})"
        )
    print(f"\nwhole comparison: {total:.1f} s (the command, compilation included)")
    summary = dict(
        total_s=total, seeds=args.seeds, seed=args.seed, jobs=args.jobs, cells=rows, argv=cmd[3:]
    )
    (out / "comparison.json").write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
