"""``cosyne-jax animate``: the recorded episode, the GIF and the plot, and bad input."""

import numpy as np
import pytest

from cosyne_jax import networks
from experiments import animation, cli, controller
from physics import tasks

TASK = tasks.make("2a")
NET = networks.for_task(TASK)
# The LQR regulator of `cosyne-jax physics-demo`, as one logistic unit: it balances 2a.
LQR = np.array([-0.21069466, -0.3681912, -6.44223865, -1.69113478, 4.48053032, 0.37003677])
W = np.concatenate([2 * LQR * np.array(TASK.obs_divisors), [0.0]])


@pytest.fixture
def best(tmp_path):
    path = tmp_path / "best.json"
    controller.save(path, NET, W, TASK)
    return path


def test_record_replays_the_file_in_float64(best):
    rec = animation.record(best, 50)
    assert rec["states"].shape == (51, 6) and rec["states"].dtype == np.float64
    assert rec["alive"].all()
    np.testing.assert_allclose(rec["states"][0], [0, 0, 0.0700851310062, 0, 0, 0], atol=1e-12)
    assert np.all(np.abs(rec["forces"]) <= 10.0)


def test_gif_and_plot_are_written(best, tmp_path):
    pytest.importorskip("matplotlib")
    from PIL import Image

    gif, png = tmp_path / "pole.gif", tmp_path / "traj.png"
    args = ["animate", str(best), "--out", str(gif), "--plot", str(png), "--steps", "20"]
    assert cli.main([*args, "--every", "4"]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == 5
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(
    "extra, message",
    [
        ([], "give --out pole.gif, --plot trajectory.png, or both"),
        (["--out", "x.mp4"], "--out must name a .gif file"),
        (["--plot", "p.png", "--steps", "0"], "--steps must be"),
    ],
)
def test_bad_input(best, capsys, extra, message):
    assert cli.main(["animate", str(best), *extra]) == 2
    assert message in capsys.readouterr().err


def test_missing_file(tmp_path, capsys):
    assert cli.main(["animate", str(tmp_path / "none.json"), "--plot", "p.png"]) == 2
    assert "does not exist" in capsys.readouterr().err
