"""CoSyNE beside evosax's CMA-ES and SNES on gymnax tasks: same network, budget and counting.

    python benchmarks/gymnax_comparison.py --out DIR [--envs CartPole-v1,Acrobot-v1] \
        [--seeds 20] [--seed 10000] [--net single] [--max-evals 20000] [-- <cosyne flags>]

Runs ``cosyne-jax solve --env gymnax:<Env>`` once per environment and method (CoSyNE with the
flags after ``--``, then ``evosax:CMA_ES`` and ``evosax:SNES`` with their defaults) and prints
the median and mean evaluations to a verified solve, the solved count and ERT per cell, with
the wall time of each command. Writes every cell's results JSON and ``DIR/gymnax.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

METHODS = ("cosyne", "evosax:CMA_ES", "evosax:SNES")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--envs", default="CartPole-v1,Acrobot-v1")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--seed", type=int, default=10_000)
    ap.add_argument("--net", default="single")
    ap.add_argument("--hidden", type=int)
    ap.add_argument("--max-evals", type=int, default=20_000)
    ap.add_argument("cosyne_flags", nargs="*", help="after --: extra flags for the CoSyNE runs")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for env in args.envs.split(","):
        for method in METHODS:
            path = out / f"{env}_{method.replace(':', '_')}.json"
            cmd = [sys.executable, "-m", "experiments.cli", "solve", "--env", f"gymnax:{env}"]
            cmd += ["--method", method, "--net", args.net, "--seeds", str(args.seeds)]
            cmd += ["--seed", str(args.seed), "--max-evals", str(args.max_evals)]
            cmd += ["--json", str(path), "--progress-every", "1000"]
            if args.hidden is not None:
                cmd += ["--hidden", str(args.hidden)]
            if method == "cosyne":
                cmd += args.cosyne_flags
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            data = json.loads(path.read_text())
            rows.append(
                dict(
                    env=env,
                    method=method,
                    median=data["median_evaluations"],
                    mean=data["mean_evaluations"],
                    solved=f"{data['solved_count']}/{data['runs']}",
                    ert=data["ert"],
                    wall_s=round(time.perf_counter() - t0, 1),
                )
            )
            r = rows[-1]
            ert = "-" if r["ert"] is None else f"{r['ert']:,.0f}"
            print(
                f"{env:>14} {method:>14}: median {r['median']:8,.1f}  mean {r['mean']:9,.1f}  "
                f"solved {r['solved']:>6}  ERT {ert:>8}  {r['wall_s']:6.1f} s",
                flush=True,
            )
    summary = dict(args=vars(args), cells=rows)
    (out / "gymnax.json").write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
