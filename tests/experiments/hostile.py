"""Shared by the hostile-input tests: the tiny commands, the tripwire and the refusal check.

A refused input must be one line on stderr, exit 2, before any computing, with nothing written
(``refused``); ``Computed`` is what the ``no_compute`` tripwire (tests/experiments/conftest.py)
raises when a refused input reached the computing code.
"""

import json
import os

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
