"""Hostile input: every case is one line on stderr, exit 2, before any computing, nothing written.

Refused inputs run with the computing entry points replaced by a tripwire (``no_compute``), so a
check that comes too late fails the test instead of running a job. Resume cases make the
smallest finished run once per module and damage copies of it.
"""

import json
import os
import re
import shutil
import stat
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from experiments import cli

SOLVE = ["solve", "--task", "1a", "--seeds", "2", "--max-evals", "200"]
REPRODUCE = [
    "reproduce",
    "--rows",
    "1a",
    "--methods",
    "cosyne",
    "--seeds",
    "2",
    "--max-evals",
    "200",
]
SWEEP = ["sweep", "--task", "1a", "--grid", "mutation_rate=0.3", "--seeds", "2"]
SWEEP += ["--max-evals", "200"]


class Computed(Exception):  # noqa: N818 -- not an error cli.main catches: it must propagate
    """Raised by the tripwire: a refused input reached the computing code."""


@pytest.fixture
def no_compute(monkeypatch):
    """Make every path into computing raise ``Computed``."""
    from cosyne_jax import solve
    from experiments import execute
    from physics import episode

    def boom(*args, **kwargs):
        raise Computed("a refused input started computing")

    monkeypatch.setattr(solve, "prepare", boom)
    monkeypatch.setattr(execute, "compiled", boom)
    monkeypatch.setattr(execute, "execute", boom)
    monkeypatch.setattr(episode, "run", boom)
    monkeypatch.setattr(episode, "trajectory", boom)


def snapshot(root) -> dict:
    """Every file (its bytes) and folder under `root`."""
    out = {}
    for folder, dirs, files in os.walk(root):
        for d in dirs:
            out[os.path.relpath(os.path.join(folder, d), root)] = "<dir>"
        for f in files:
            path = os.path.join(folder, f)
            with open(path, "rb") as fh:
                out[os.path.relpath(path, root)] = fh.read()
    return out


def refused(argv, capsys, root, *fragments) -> str:
    """Run `argv`; assert exit 2, one error line naming `fragments`, nothing changed in `root`."""
    before = snapshot(root)
    capsys.readouterr()
    rc = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"cosyne-jax {argv[0]}: error:"), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err
    assert snapshot(root) == before
    return err


def controller_file(path):
    """A valid controller file for task 1a; returns its JSON."""
    from cosyne_jax import networks
    from experiments import controller
    from physics import tasks

    task = tasks.make("1a")
    net = networks.for_task(task)
    controller.save(path, net, [0.1] * net.num_weights, task)
    return json.loads(path.read_text())


@pytest.fixture
def read_only(tmp_path, monkeypatch):
    """A 0o555 folder; as root (which may write anyway) os.access is made to say so too."""
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    if os.access(folder, os.W_OK):
        real_access = os.access

        def access(path, mode, *args, **kwargs):
            if Path(path) == folder and mode & os.W_OK:
                return False
            return real_access(path, mode, *args, **kwargs)

        monkeypatch.setattr("experiments.io.os.access", access)
    try:
        yield folder
    finally:
        folder.chmod(0o755)


# 1. Output paths -----------------------------------------------------------------------------


@pytest.mark.parametrize("flag", ["--json", "--save-best"])
def test_solve_output_under_a_file(tmp_path, capsys, no_compute, flag):
    (tmp_path / "afile").write_text("keep me")
    target = tmp_path / "afile" / "out.json"
    refused([*SOLVE, flag, target], capsys, tmp_path, flag, "is a file, not a folder")


def test_solve_json_is_an_existing_folder(tmp_path, capsys, no_compute):
    (tmp_path / "adir").mkdir()
    refused([*SOLVE, "--json", tmp_path / "adir"], capsys, tmp_path, "--json", "is a folder")


def test_solve_json_in_a_read_only_folder(read_only, tmp_path, capsys, no_compute):
    target = read_only / "out.json"
    refused([*SOLVE, "--json", target], capsys, tmp_path, "--json", "not writable")


def test_reproduce_out_is_a_file(tmp_path, capsys, no_compute):
    (tmp_path / "afile").write_text("keep me")
    out = tmp_path / "afile"
    refused([*REPRODUCE, "--out", out], capsys, tmp_path, "--out", "is a file, not a folder")


@pytest.mark.parametrize("flag, name", [("--out", "pole.gif"), ("--plot", "trajectory.png")])
def test_animate_into_a_read_only_folder(read_only, tmp_path, capsys, no_compute, flag, name):
    ctl = tmp_path / "best.json"
    controller_file(ctl)
    argv = ["animate", ctl, "--steps", "10", flag, read_only / name]
    refused(argv, capsys, tmp_path, flag, "not writable")


# 2. No overwrites ----------------------------------------------------------------------------


def test_reproduce_refuses_a_folder_holding_a_report(tmp_path, capsys, no_compute):
    out = tmp_path / "R"
    out.mkdir()
    (out / "report.md").write_text("# an earlier reproduction\n")
    refused([*REPRODUCE, "--out", out], capsys, tmp_path, "already holds a reproduction")


@pytest.mark.parametrize("argv", [REPRODUCE, SWEEP], ids=["reproduce", "sweep"])
def test_empty_out_is_refused(tmp_path, capsys, monkeypatch, no_compute, argv):
    monkeypatch.chdir(tmp_path)
    refused([*argv, "--out", ""], capsys, tmp_path, "--out is empty")
    assert list(tmp_path.iterdir()) == []


def test_sweep_refuses_results_without_sweep_json(tmp_path, capsys, no_compute):
    out = tmp_path / "D"
    out.mkdir()
    (out / "results.json").write_text('{"rows": []}\n')
    refused([*SWEEP, "--out", out], capsys, tmp_path, "no sweep.json")


# 3. Strict JSON ------------------------------------------------------------------------------


def test_evosax_std_init_nan_is_refused(tmp_path, capsys, no_compute):
    pytest.importorskip("evosax")
    argv = [*SOLVE, "--method", "evosax:CMA_ES", "--set", "std_init=nan"]
    err = refused(argv, capsys, tmp_path)
    assert "std_init" in err or "not finite" in err, err


def test_evosax_negative_std_init_is_refused(tmp_path, capsys, no_compute):
    pytest.importorskip("evosax")
    argv = [*SOLVE, "--method", "evosax:CMA_ES", "--set", "std_init=-5"]
    refused(argv, capsys, tmp_path, "std_init")


def test_evosax_adapter_refuses_nan_std_init():
    pytest.importorskip("evosax")
    from cosyne_jax import evosax_adapter, networks
    from physics import tasks

    strategy = evosax_adapter.make(networks.for_task(tasks.make("1a")), "CMA_ES")
    with pytest.raises(ValueError, match="std_init"):
        strategy.default_params(std_init=float("nan"))


def test_write_json_atomic_refuses_nan_and_leaves_no_file(tmp_path):
    from experiments.io import write_json_atomic

    path = tmp_path / "x.json"
    with pytest.raises(ValueError):
        write_json_atomic(path, {"x": float("nan")})
    assert list(tmp_path.iterdir()) == []
    path.write_text('{"x": 1}\n')
    with pytest.raises(ValueError):
        write_json_atomic(path, {"x": float("nan")})
    assert path.read_text() == '{"x": 1}\n' and list(tmp_path.iterdir()) == [path]


# 4. Upper bounds -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["solve", "--task", "1a", "--seeds", "100000000"], "--seeds"),
        (["solve", "--task", "1a", "--seeds", "2", "--seed", "9" * 23], "--seed must"),
        (["physics-demo", "--steps", "99999999999"], "--steps"),
        (["physics-demo", "--batch", "1000000000"], "--batch"),
    ],
    ids=["seeds", "seed", "demo-steps", "demo-batch"],
)
def test_upper_bounds(tmp_path, capsys, no_compute, argv, fragment):
    refused(argv, capsys, tmp_path, fragment)


def test_a_million_point_grid_is_refused_quickly(tmp_path, capsys, no_compute):
    argv = ["sweep", "--task", "1a", "--seeds", "2", "--max-evals", "200", "--out", tmp_path / "D"]
    argv += ["--grid", "mutation_rate=0.1:0.9:1000", "cauchy_scale=0.1:5:1000"]
    t0 = time.perf_counter()
    err = refused(argv, capsys, tmp_path, "limit")
    assert time.perf_counter() - t0 < 5.0
    assert "1,000,000" in err or "1000000" in err, err


# 5. --resume on damaged files ----------------------------------------------------------------


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep") / "D"
    assert cli.main([*SWEEP, "--out", str(folder)]) == 0
    return folder


def _fresh_sweep_carry():
    """The fresh carry of the tiny sweep's batch 0, as ``sweep.run`` builds it."""
    from cosyne_jax import solve
    from experiments import cells, sweep
    from experiments import grid as grid_lib

    base = cells.Cell(task="1a", static={"network": "one-unit"})
    plan = grid_lib.plan(base, {"mutation_rate": [0.3]}, 2, 1024)
    strategy, net, task, keys, hps, params, active, _ = sweep._batch_inputs(base, plan, 0, 2, 0)
    spec = solve.SolveSpec(strategy, net, task, "standard", "state")
    prepared = solve.prepare(
        keys, spec, max_evaluations=200, hparams=hps, params=params, active=active
    )
    return prepared.carry


def _stopped_copy(finished, tmp_path):
    """A copy of a finished sweep, made to look stopped before its only batch finished."""
    d = tmp_path / "D"
    shutil.copytree(finished, d)
    (d / "results.json").unlink()
    (d / "results.csv").unlink()
    shutil.rmtree(d / "batches")
    return d


def _evaluations(path):
    return [
        (r["config"], r["evaluations"], r["solved"]) for r in json.loads(path.read_text())["rows"]
    ]


def _resume_sweep(d, capsys):
    capsys.readouterr()
    rc = cli.main([*SWEEP, "--out", str(d), "--resume"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "Traceback" not in captured.err
    return captured.out


@pytest.mark.parametrize("damage", ["empty", "truncated", "random"])
def test_sweep_resume_over_a_damaged_checkpoint(finished_sweep, tmp_path, capsys, damage):
    from experiments import checkpoint

    d = _stopped_copy(finished_sweep, tmp_path)
    ckpt = d / "checkpoint.npz"
    if damage == "empty":
        ckpt.write_bytes(b"")
    elif damage == "truncated":
        checkpoint.save_carry(ckpt, 0, _fresh_sweep_carry())
        data = ckpt.read_bytes()
        ckpt.write_bytes(data[: len(data) // 2])
    else:
        ckpt.write_bytes(np.random.default_rng(5).bytes(4096))
    out = _resume_sweep(d, capsys)
    assert re.search(rf"checkpoint {re.escape(str(ckpt))} is damaged", out), out
    assert _evaluations(d / "results.json") == _evaluations(finished_sweep / "results.json")


def test_sweep_resume_over_a_batch_file_without_evaluations(finished_sweep, tmp_path, capsys):
    d = tmp_path / "D"
    shutil.copytree(finished_sweep, d)
    (d / "results.json").unlink()
    (d / "results.csv").unlink()
    batch = d / "batches" / "batch-0000.json"
    data = json.loads(batch.read_text())
    for row in data["rows"]:
        del row["evaluations"]
    batch.write_text(json.dumps(data))
    out = _resume_sweep(d, capsys)
    assert str(batch) in out and "damaged" in out, out
    assert _evaluations(d / "results.json") == _evaluations(finished_sweep / "results.json")
    assert "evaluations" in json.loads(batch.read_text())["rows"][0]


def test_sweep_resume_over_a_nan_checkpoint(finished_sweep, tmp_path, capsys):
    from experiments import checkpoint

    fresh = _fresh_sweep_carry()
    # The undamaged checkpoint is accepted, so the NaN below is what is refused.
    good = tmp_path / "good.npz"
    checkpoint.save_carry(good, 0, fresh)
    assert checkpoint.load_carry(good, 0, fresh, log=pytest.fail) is not None

    def nan(leaf):
        if jnp.issubdtype(leaf.dtype, jnp.floating):
            return jnp.full_like(leaf, jnp.nan)
        return leaf

    d = _stopped_copy(finished_sweep, tmp_path)
    ckpt = d / "checkpoint.npz"
    checkpoint.save_carry(ckpt, 0, jax.tree.map(nan, fresh))
    out = _resume_sweep(d, capsys)
    assert re.search(rf"checkpoint {re.escape(str(ckpt))} is damaged", out), out
    assert _evaluations(d / "results.json") == _evaluations(finished_sweep / "results.json")


@pytest.fixture(scope="module")
def finished_reproduction(tmp_path_factory):
    folder = tmp_path_factory.mktemp("repro") / "R"
    assert cli.main([*REPRODUCE, "--out", str(folder)]) == 0
    return folder


@pytest.mark.parametrize("damage", ["truncated", "nan"])
def test_reproduce_resume_over_a_damaged_cell(finished_reproduction, tmp_path, capsys, damage):
    r = tmp_path / "R"
    shutil.copytree(finished_reproduction, r)
    cell = r / "cells" / "1a__cosyne.json"
    original = json.loads(cell.read_text())
    text = cell.read_text()
    if damage == "truncated":
        cell.write_text(text[: len(text) // 2])
    else:
        damaged, n = re.subn(r'("wall_s": )[0-9.eE+-]+', r"\1NaN", text)
        assert n == 1
        cell.write_text(damaged)
    capsys.readouterr()
    rc = cli.main([*REPRODUCE, "--out", str(r), "--resume"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert str(cell) in captured.out, captured.out
    assert json.loads(cell.read_text())["evaluations"] == original["evaluations"]


# 6. Precision --------------------------------------------------------------------------------


def test_results_record_precision(finished_reproduction, finished_sweep):
    cell = json.loads((finished_reproduction / "cells" / "1a__cosyne.json").read_text())
    assert cell["config"]["precision"] == "float32"
    assert json.loads((finished_sweep / "sweep.json").read_text())["spec"]["precision"] == "float32"


@pytest.mark.parametrize(
    "field, saved, changed, fragment",
    [
        ("precision", "float32", "float64", "precision"),
        ("solver_check", "float64 alone", "off", "solver check"),
        ("first_seed", 0, 100, "other seeds"),
    ],
    ids=["float64-cell", "without-solver-check", "another-seed-range"],
)
def test_reproduce_resume_refuses_a_cell_made_otherwise(
    finished_reproduction, tmp_path, capsys, no_compute, field, saved, changed, fragment
):
    r = tmp_path / "R"
    shutil.copytree(finished_reproduction, r)
    cell = r / "cells" / "1a__cosyne.json"
    data = json.loads(cell.read_text())
    value = data["config"][field]
    assert value.startswith(saved) if isinstance(saved, str) else value == saved
    data["config"][field] = changed
    cell.write_text(json.dumps(data, indent=2))
    refused([*REPRODUCE, "--out", r, "--resume"], capsys, tmp_path, fragment)


# 7. Flags that do not apply ------------------------------------------------------------------


@pytest.mark.parametrize(
    "extra, fragments",
    [
        (["--method", "evosax:CMA_ES", "--subpop-size", "10"], ["--subpop-size"]),
        (["--method", "evosax:CMA_ES", "--loop", "g07"], ["--loop"]),
        (["--population-size", "10"], ["--population-size"]),
        (["--set", "stagnation_gens=2.5"], ["stagnation_gens", "whole number"]),
        (["--set", "pole_friction=1e308"], ["pole_friction"]),
        (["--set", "gravty=9.8"], ["gravty", "gravity"]),
        (["--json", ""], ["--json"]),
    ],
    ids=[
        "subpop-evosax",
        "loop-evosax",
        "population-cosyne",
        "stagnation",
        "friction",
        "typo",
        "json",
    ],
)
def test_flags_that_do_not_apply(tmp_path, capsys, monkeypatch, no_compute, extra, fragments):
    if "evosax:CMA_ES" in extra:
        pytest.importorskip("evosax")
    monkeypatch.chdir(tmp_path)
    refused([*SOLVE, *extra], capsys, tmp_path, *fragments)


def test_a_budget_below_one_generation_runs_with_a_note(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["solve", "--task", "1a", "--seeds", "2", "--max-evals", "1"]) == 0
    assert "the budget is checked after each whole generation" in capsys.readouterr().out


# 8. Controller files given to replay ---------------------------------------------------------


def _heavy(data):
    data["task"]["physics"]["cart_mass"] = "heavy"


def _short(data):
    data["task"]["initial_state"] = data["task"]["initial_state"][:3]


@pytest.mark.parametrize(
    "edit, field", [(_heavy, "cart_mass"), (_short, "initial_state")], ids=["string", "short"]
)
def test_replay_names_the_bad_field(tmp_path, capsys, no_compute, edit, field):
    path = tmp_path / "best.json"
    data = controller_file(path)
    edit(data)
    path.write_text(json.dumps(data))
    refused(["replay", path, "--no-generalization"], capsys, tmp_path, str(path), field)


def test_replay_refuses_a_folder(tmp_path, capsys, no_compute):
    path = tmp_path / "best.json"
    path.mkdir()
    refused(["replay", path, "--no-generalization"], capsys, tmp_path, str(path), "folder")


def test_replay_refuses_a_binary_file(tmp_path, capsys, no_compute):
    path = tmp_path / "best.json"
    path.write_bytes(np.random.default_rng(8).bytes(2048))
    refused(["replay", path, "--no-generalization"], capsys, tmp_path, str(path))


# 9. Library ----------------------------------------------------------------------------------


def test_step_refuses_an_integer_state():
    from physics import cartpole

    with pytest.raises(TypeError, match="int32") as info:
        cartpole.step(cartpole.double_pole(), jnp.zeros(6, jnp.int32), 1.0)
    assert "state" in str(info.value)


def test_solve_refuses_zero_keys():
    from cosyne_jax import cosyne, networks, solve
    from physics import tasks

    task = tasks.make("1a")
    net = networks.for_task(task)
    with pytest.raises(ValueError, match="at least one key") as info:
        solve.solve(solve.seed_keys(0, 0), cosyne.make(net, 20), net, task, max_evaluations=200)
    assert "cauchy_scale" not in str(info.value)


def test_params_are_pytrees_that_tree_map_rebuilds():
    from cosyne_jax import cosyne
    from physics import cartpole

    zeros = jax.tree.map(jnp.zeros_like, cosyne.CosyneParams())
    assert float(zeros.mutation_rate) == 0.0
    zeros = jax.tree.map(jnp.zeros_like, cartpole.double_pole())
    assert np.shape(zeros.pole_masses) == (2,)


# 10. Permissions -----------------------------------------------------------------------------


def test_results_file_gets_the_umask_permissions(tmp_path):
    m = os.umask(0)
    os.umask(m)
    out = tmp_path / "out.json"
    assert cli.main([*SOLVE, "--json", str(out)]) == 0
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o666 & ~m
