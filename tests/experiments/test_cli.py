"""The command line: a small solve writes its files, replay reads them back, bad input exits 2."""

import json

import pytest

from experiments import cli, controller


def test_solve_writes_results_and_controller_then_replays(tmp_path, capsys):
    out, best = tmp_path / "out.json", tmp_path / "best.json"
    rc = cli.main(
        ["solve", "--task", "1a", "--seeds", "3", "--json", str(out), "--save-best", str(best)]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["task"] == "1a" and data["method"] == "cosyne"
    assert len(data["evaluations"]) == 3 and data["success_rate"] == 1.0
    assert data["mean_evaluations"] == pytest.approx(sum(data["evaluations"]) / 3)
    assert data["paper_mean_evaluations"] == 98
    for key in ("wall_s", "compile_s", "versions", "config", "median_evaluations"):
        assert key in data
    ctl = json.loads(best.read_text())
    assert ctl["format"] == controller.FORMAT and len(ctl["network"]["flat_weights"]) == 5
    capsys.readouterr()
    assert cli.main(["replay", str(best), "--no-generalization"]) == 0
    assert "steps balanced: 100,000 of 100,000 (solved)" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, match",
    [
        (["solve", "--seeds", "0"], "--seeds"),
        (["solve", "--mutation-rate", "1.5"], "--mutation-rate"),
        (["solve", "--subpop-size", "3"], "--subpop-size"),
        (["solve", "--cauchy-scale", "0"], "--cauchy-scale"),
        (["replay", "missing.json"], "does not exist"),
    ],
)
def test_bad_input_exits_2_with_a_message(argv, match, capsys):
    assert cli.main(argv) == 2
    assert match in capsys.readouterr().err


def test_bad_controller_files(tmp_path, capsys):
    good = controller.to_dict(
        __import__("cosyne_jax.networks", fromlist=["x"]).SingleLayer(5),
        [0.1, 0.2, 0.3, 0.4, 0.5],
        __import__("physics.tasks", fromlist=["x"]).make("1a"),
    )
    cases = {
        "version": {**good, "version": 99},
        "format": {**good, "format": "other"},
        "flat_weights": {**good, "network": {**good["network"], "flat_weights": [1.0, 2.0]}},
        "finite": {**good, "network": {**good["network"], "flat_weights": [1.0] * 4 + [1e999]}},
    }
    for name, data in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(data))
        assert cli.main(["replay", str(path)]) == 2
        assert name in capsys.readouterr().err


def test_persistent_compilation_cache_is_used(tmp_path):
    import os
    import subprocess
    import sys

    env = dict(os.environ, COSYNE_JAX_CACHE=str(tmp_path / "xla"), JAX_PLATFORMS="cpu")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    cmd = [sys.executable, "-m", "experiments.cli", "solve", "--task", "1a", "--seeds", "2"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert any((tmp_path / "xla").iterdir())


def test_missing_optional_extra_is_a_clear_error(monkeypatch, capsys):
    import sys

    from experiments import cli

    monkeypatch.setitem(sys.modules, "evosax", None)  # as if the 'peers' extra were not installed
    assert cli.main(["solve", "--task", "1a", "--method", "evosax:CMA_ES", "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert "optional extra 'peers'" in err and "Traceback" not in err


def test_preset_reaches_the_results_file(tmp_path):
    import json

    from experiments import cli

    out = tmp_path / "g07.json"
    args = ["solve", "--task", "1a", "--seeds", "2", "--preset", "g07", "--json", str(out)]
    assert cli.main([*args, "--max-evals", "600"]) == 0
    cfg = json.loads(out.read_text())["config"]
    assert cfg["settings"]["preset"] == "g07"
    assert cfg["strategy"]["stagnation"] == "burst"
    assert cfg["hparams"]["cauchy_scale"] == 0.3 and cfg["hparams"]["stagnation_gens"] == 20
