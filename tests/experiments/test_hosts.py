"""experiments.hosts: a sweep run by two processes (jax.distributed on the loopback address)."""

import json
import os
import socket
import subprocess
import sys

import pytest

from experiments import cli, hosts

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GRID = ["--task", "1a", "--grid", "mutation_rate=0.2,0.4", "--seeds", "3", "--max-evals", "3000"]
GRID += ["--batch-runs", "3"]  # two batches: one resumed, one run


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cosyne_jax(*argv):
    env = {**os.environ, "PYTHONPATH": ROOT, "COSYNE_JAX_CACHE": "off"}
    env.pop("XLA_FLAGS", None)
    code = "import sys; from experiments import cli; sys.exit(cli.main(sys.argv[1:]))"
    return subprocess.Popen(
        [sys.executable, "-c", code, *argv],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def test_two_processes_write_what_one_writes(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    assert cli.main(["sweep", *GRID, "--out", str(one)]) == 0
    port = _free_port()
    dist = ["--coordinator", f"127.0.0.1:{port}", "--processes", "2", "--devices", "2"]
    procs = [
        _cosyne_jax("sweep", *GRID, "--out", str(two), *dist, "--process-id", str(i))
        for i in (0, 1)
    ]
    outs = [p.communicate(timeout=240)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    a = json.loads((one / "results.json").read_text())
    b = json.loads((two / "results.json").read_text())
    assert a["rows"] == b["rows"] and a["spec"] == b["spec"]
    assert sorted(os.listdir(two / "batches")) == sorted(os.listdir(one / "batches"))
    assert "wrote" in outs[0] and "wrote" not in outs[1]  # process 0 alone writes and prints


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--processes", "2"], "--coordinator, --process-id missing"),
        (["--coordinator", "nohost", "--processes", "2", "--process-id", "0"], "HOST:PORT"),
        (["--coordinator", "h:1", "--processes", "2", "--process-id", "2"], "--process-id must"),
        (["--coordinator", "h:1", "--processes", "0", "--process-id", "0"], "--processes must"),
    ],
)
def test_bad_process_flags_are_named(flags, message, capsys, tmp_path):
    assert cli.main(["sweep", *GRID, "--out", str(tmp_path / "x"), *flags]) == 2
    assert message in capsys.readouterr().err


def test_one_process_is_the_leader():
    assert hosts.leader() and hosts.flag(True) and not hosts.flag(False)


def test_a_lost_peer_is_reported_as_such():
    # Seen when process 1 was killed: gloo's failure arrived as a ValueError in process 0.
    err = ValueError("UNKNOWN: Gloo AllGather failed: Connection reset by peer")
    code, line = cli._failure("sweep", err, distributed=True)
    assert code == 1 and "a process of the run stopped" in line and "--resume" in line
    assert cli._failure("sweep", err, distributed=False) == (2, f"cosyne-jax sweep: error: {err}")
    assert cli._failure("sweep", RuntimeError("a bug"), distributed=False) == (1, None)
