"""Every speed and scale target of the project, each figure beside its target (``make bench``).

    python benchmarks/targets.py [--json results/bench.json] [--c-reference PATH] [--only NAMES]

Runs, one after the other on this machine (quote the ratios, never absolute times from another
run; the machine may be shared):

* ``throughput``: ``benchmarks/physics_throughput.py`` pinned to one core (``taskset -c 0``)
  beside a C simulator of the same equations that you built yourself (``--c-reference``; without
  it the ratios are not measured): float32 at its best batch (target >= 1.0x), float32 at batch
  64 (>= 0.8x), float64 at its best batch (>= 0.5x); and a first generation of 65,536 random
  2b networks (<= 2 us per network, unpinned).
* ``devices``: ``cosyne-jax reproduce --methods cosyne --seeds 50`` with ``--devices 1`` and
  ``--devices 2``, cold (``COSYNE_JAX_CACHE=off``): speed-up (>= 1.6x) and identical rows. The
  one-device run is also the end-to-end figure (target <= 20 s).
* ``sweep_devices``: the 64-configuration x 20-seed 2b grid of ``benchmarks/sweep_scaling.py``
  with one and two devices (about 4 and 2.5 minutes here; ``--sweep-seeds 5`` for a quicker
  look): speed-up (>= 1.6x) and identical ``results.json`` rows.
* ``hosts``: the same grid, smaller budget, by two processes on 127.0.0.1 (``jax.distributed``)
  against one process: identical ``results.json`` rows.
* ``compile``: ``benchmarks/compile_scaling.py``: a 2b solve's compile at 1,048,576 lanes over
  its compile at 1,024 (<= 2x).

Each target is one row of the JSON (``name``, ``value``, ``target``, ``met``: true, false, or null
where it was not measured, and the command that measured it). The process exits 0 whatever the
figures: a missed target is a finding to report, not a crash.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from experiments.io import versions, write_json_atomic  # noqa: E402

GRID = [
    "mutation_rate=0.2,0.3,0.4,0.5",
    "cauchy_scale=1.0,2.0,3.0,5.0",
    "init_range=10.0,15.0,20.0,30.0",
]
TARGETS = ("throughput", "devices", "sweep_devices", "hosts", "compile")


def _env(**extra) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COSYNE_JAX_CACHE": "off", **extra}
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    return env


def _cli(*argv) -> list[str]:
    code = "import sys; from experiments import cli; sys.exit(cli.main(sys.argv[1:]))"
    return [sys.executable, "-c", code, *argv]


def _check(cmd, env=None, **kwargs) -> subprocess.CompletedProcess:
    """Run `cmd`; a failure raises with the end of what it printed."""
    done = subprocess.run(cmd, env=env or _env(), capture_output=True, text=True, **kwargs)
    if done.returncode != 0:
        tail = (done.stdout + done.stderr)[-2000:]
        raise RuntimeError(f"{' '.join(cmd[:6])} ... exited {done.returncode}:\n{tail}")
    return done


def _timed(cmd, env=None) -> float:
    t0 = time.perf_counter()
    _check(cmd, env)
    return time.perf_counter() - t0


_TIMING = ("wall_s", "compile_s", "versions", "devices")


def _clean(obj):
    """`obj` without timings, versions and device counts (what may differ between equal runs)."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items() if k not in _TIMING}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def _rows(folder: Path):
    """A sweep's ``results.json`` rows, or a reproduce run's cells, without timings."""
    if (folder / "results.json").exists():
        return _clean(json.loads((folder / "results.json").read_text())["rows"])
    cells = sorted((folder / "cells").glob("*.json"))
    return {c.name: _clean(json.loads(c.read_text())) for c in cells} or None


def _row(name, value, target, met, unit, command, **details) -> dict:
    if value is not None and not math.isfinite(value):  # e.g. a C reference that printed nothing
        value, met = None, None
    shown = "not measured" if value is None else f"{value:.2f} {unit}".strip()
    verdict = {True: "met", False: "MISSED", None: "-"}[met]
    print(f"  {name:58s} {shown:>16s}   target {target:12s} {verdict}", flush=True)
    return dict(
        name=name, value=value, target=target, met=met, unit=unit, command=command, **details
    )


def throughput(args, scratch: Path) -> list[dict]:
    out = scratch / "throughput.json"
    pin = ["taskset", "-c", "0"] if shutil.which("taskset") else []
    cmd = [sys.executable, str(ROOT / "benchmarks/physics_throughput.py"), "--skip-mixed"]
    cmd += ["--json", str(out)] + (["--c-reference", args.c_reference] if args.c_reference else [])
    _check(pin + cmd, env=_env(OMP_NUM_THREADS="1"))
    data = json.loads(out.read_text())
    rows = data["throughput"]
    shown = " ".join(pin + ["python", "benchmarks/physics_throughput.py", "--c-reference C"])

    def best(dtype, batch=None):
        pick = [r for r in rows if r["dtype"] == dtype and batch in (None, r["batch"])]
        if not pick or "ratio_to_c_1core" not in pick[0]:
            return None
        return max(r["ratio_to_c_1core"] for r in pick)

    res = []
    for label, dtype, batch, goal in (
        ("float32 throughput / C, one core, best batch", "float32", None, 1.0),
        ("float32 throughput / C, one core, batch 64", "float32", 64, 0.8),
        ("float64 throughput / C, one core, best batch", "float64", None, 0.5),
    ):
        value = best(dtype, batch)
        met = None if value is None else value >= goal
        res.append(_row(label, value, f">= {goal}x", met, "x", shown))
    # The random population runs on every core, as a first generation does.
    code = (
        "import sys; sys.path.insert(0, 'benchmarks'); import physics_throughput as p; "
        "import json; print('JSON', json.dumps(p.random_population()))"
    )
    done = _check([sys.executable, "-c", code], cwd=ROOT)
    line = [x for x in done.stdout.splitlines() if x.startswith("JSON ")]
    us = json.loads(line[-1][5:])["growing"]["us_per_network"] if line else None
    res.append(
        _row(
            "random 2b population of 65,536: us per network",
            us,
            "<= 2 us",
            None if us is None else us <= 2.0,
            "us",
            "python benchmarks/physics_throughput.py (random population)",
        )
    )
    return res


def _one_and_two(label: str, command: str, run) -> tuple[dict, list[dict]]:
    """``run(n)`` (returns wall seconds, rows) on 1 and 2 devices: speed-up and equality rows."""
    walls, rows = {}, {}
    for n in (1, 2):
        walls[n], rows[n] = run(n)
    same = rows[1] is not None and rows[1] == rows[2]
    speedup = walls[1] / walls[2]
    return walls, [
        _row(f"{label}: speed-up with 2 devices", speedup, ">= 1.6x", speedup >= 1.6, "x",
             command, wall_1=walls[1], wall_2=walls[2]),
        _row(f"{label}: same results on 1 and 2 devices", float(same), "1 (equal)", same, "",
             command),
    ]  # fmt: skip


def devices(args, scratch: Path) -> list[dict]:
    def run(n):
        folder = scratch / f"reproduce_{n}"
        cmd = ["reproduce", "--methods", "cosyne", "--seeds", "50", "--devices", str(n)]
        return _timed(_cli(*cmd, "--out", str(folder))), _rows(folder)

    command = "COSYNE_JAX_CACHE=off cosyne-jax reproduce --methods cosyne --seeds 50 --devices N"
    walls, compared = _one_and_two("reproduce --seeds 50", command, run)
    wall = _row("reproduce --seeds 50, cold, one device: wall", walls[1], "<= 20 s",
                walls[1] <= 20, "s", command)  # fmt: skip
    return [wall, *compared]


def _sweep(folder: Path, seeds: int, *extra) -> list[str]:
    grid = ["--task", "2b", "--grid", *GRID, "--seeds", str(seeds), "--out", str(folder)]
    return _cli("sweep", *grid, *extra)


def sweep_devices(args, scratch: Path) -> list[dict]:
    def run(n):
        folder = scratch / f"sweep_{n}"
        return _timed(_sweep(folder, args.sweep_seeds, "--devices", str(n))), _rows(folder)

    seeds = args.sweep_seeds
    command = f"cosyne-jax sweep --task 2b --grid <64 configs> --seeds {seeds} --devices N"
    return _one_and_two("64-config sweep", command, run)[1]


def hosts(args, scratch: Path) -> list[dict]:
    small = ("--max-evals", "3000")
    one, two = scratch / "hosts_1", scratch / "hosts_2"
    _timed(_sweep(one, 2, *small))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    dist = ["--coordinator", f"127.0.0.1:{port}", "--processes", "2", "--devices", "2"]
    procs = [
        subprocess.Popen(
            _sweep(two, 2, *small, *dist, "--process-id", str(i)),
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for i in (0, 1)
    ]
    codes = [p.wait(timeout=1800) for p in procs]
    same = codes == [0, 0] and _rows(one) == _rows(two)
    command = "cosyne-jax sweep ... --coordinator 127.0.0.1:PORT --processes 2 --process-id I"
    return [
        _row(
            "64-config sweep, 2 processes: same results.json as 1",
            float(same),
            "1 (equal)",
            same,
            "",
            command,
        )
    ]


def compile_ratio(args, scratch: Path) -> list[dict]:
    out = scratch / "compile.json"
    cmd = [sys.executable, str(ROOT / "benchmarks/compile_scaling.py"), "--json", str(out)]
    _check(cmd)
    data = json.loads(out.read_text())
    r = data["ratio"]
    return [
        _row(
            "2b solve compile, 1,048,576 lanes / 1,024",
            r,
            "<= 2x",
            r <= 2.0,
            "x",
            "python benchmarks/compile_scaling.py",
            rows=data["rows"],
        )
    ]


RUNNERS = dict(
    throughput=throughput,
    devices=devices,
    sweep_devices=sweep_devices,
    hosts=hosts,
    compile=compile_ratio,
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write every figure here (atomically)")
    ap.add_argument("--c-reference", help="a built C simulator of the same equations")
    ap.add_argument("--only", default=",".join(TARGETS), help=f"some of {','.join(TARGETS)}")
    ap.add_argument("--sweep-seeds", type=int, default=20)
    args = ap.parse_args(argv)
    chosen = [t.strip() for t in args.only.split(",") if t.strip()]
    unknown = sorted(set(chosen) - set(TARGETS))
    if unknown:
        ap.error(
            f"--only: unknown target(s) {', '.join(unknown)}; choose from {', '.join(TARGETS)}"
        )
    if args.c_reference and not os.access(args.c_reference, os.X_OK):
        ap.error(f"--c-reference: {args.c_reference} is not an executable file")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    rows, failures = [], {}
    with tempfile.TemporaryDirectory(prefix="cosyne-jax-bench-") as tmp:
        for name in chosen:
            print(f"{name}:", flush=True)
            try:
                rows += RUNNERS[name](args, Path(tmp))
            except Exception as err:  # a broken measurement is reported, the others still run
                failures[name] = str(err)
                print(f"  {name} could not be measured: {err}", flush=True)
            if args.json:
                write_json_atomic(
                    args.json, dict(targets=rows, failures=failures, versions=versions())
                )
    met = sum(r["met"] is True for r in rows)
    print(f"{met} of {len(rows)} figures meet their targets; {len(failures)} not measured")
    if args.json:
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
