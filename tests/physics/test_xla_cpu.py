"""physics.xla_cpu: the XLA_FLAGS edit, the opt-out, and that the setting reaches XLA."""

import os
import subprocess
import sys

import pytest

from physics import xla_cpu

OPT = f"{xla_cpu.OPTION}={xla_cpu.THRESHOLD}"
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.mark.parametrize(
    "flags, expected",
    [
        ("", f"--xla_backend_extra_options={OPT}"),
        (
            "--xla_cpu_enable_fast_math=false",
            f"--xla_cpu_enable_fast_math=false --xla_backend_extra_options={OPT}",
        ),
        ("--xla_backend_extra_options=a=1", f"--xla_backend_extra_options=a=1,{OPT}"),
        ("--xla_backend_extra_options=", f"--xla_backend_extra_options={OPT}"),
        # A threshold the user chose is kept, whatever its value.
        (f"--xla_backend_extra_options=a,{xla_cpu.OPTION}=7", None),
    ],
)
def test_with_threshold(flags, expected):
    assert xla_cpu.with_threshold(flags) == (flags if expected is None else expected)


@pytest.mark.parametrize(
    "flags, machine, expected",
    [
        ("", "x86_64", "--xla_cpu_max_isa=AVX"),
        ("--a=1", "AMD64", "--a=1 --xla_cpu_max_isa=AVX"),
        ("--xla_cpu_max_isa=AVX2", "x86_64", "--xla_cpu_max_isa=AVX2"),  # the user's cap stays
        ("--a=1", "arm64", "--a=1"),  # no x86 levels to cap elsewhere
        ("", "aarch64", ""),
    ],
)
def test_with_isa_cap(flags, machine, expected):
    assert xla_cpu.with_isa_cap(flags, machine) == expected


def test_opt_out_leaves_flags_alone(monkeypatch):
    monkeypatch.setattr(xla_cpu, "_state", dict(xla_cpu._state))  # this process keeps its own
    monkeypatch.setenv("COSYNE_JAX_XLA_TUNING", "off")
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    assert xla_cpu.apply() is False and not xla_cpu.in_effect()
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_math=false"


def _fresh(code: str, **env) -> str:
    env = {**os.environ, "PYTHONPATH": ROOT, **env}
    env.pop("XLA_FLAGS", None)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


# A 64-trip loop over 6 kB: above XLA's default small-loop size, below ours.
PROBE = """
import jax, jax.numpy as jnp
f = jax.jit(lambda x: jax.lax.fori_loop(0, 64, lambda i, s: jnp.sin(s) * jnp.cos(s) + 1.0, x))
small = "xla_cpu_small_call" in f.lower(jnp.ones((256, 6))).compile().as_text()
from physics import compaction, episode, xla_cpu
print(xla_cpu.in_effect(), small, compaction.resolve(episode.EpisodeConfig()))
import os, platform
x86 = platform.machine().lower() in ("x86_64", "amd64")
capped = "--xla_cpu_max_isa=AVX" in os.environ.get("XLA_FLAGS", "").split()
print(capped == (x86 and xla_cpu.in_effect()))
"""


def test_import_before_jax_starts_reaches_xla():
    assert _fresh("import physics\n" + PROBE) == ["True", "True", "groups", "True"]


def test_too_late_or_turned_off_falls_back_to_buckets():
    late = "import jax.numpy as jnp\njnp.ones(1).block_until_ready()\nimport physics\n" + PROBE
    assert _fresh(late) == ["False", "False", "buckets", "True"]
    off = _fresh("import physics\n" + PROBE, COSYNE_JAX_XLA_TUNING="off")
    assert off == ["False", "False", "buckets", "True"]
