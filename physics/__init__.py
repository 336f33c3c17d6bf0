"""physics: the pole-balancing world of Gomez et al. (2008), Section 5.3 and Appendix A.

Modules: ``cartpole`` (dynamics), ``tasks`` (1a/1b/2a/2b and their decision step), ``fitness``,
``episode`` (batched, early-exiting runner), ``compaction`` (its live-lane engines),
``generalization`` (Gruau's 625-start test), ``env`` (gymnax-style environment without gymnax),
``gymnax_env`` (a true gymnax environment, optional extra; ``gymnax_hook`` registers it), ``checks``
(argument checks before tracing, shared by every layer), ``xla_cpu`` (the XLA settings the
CPU path wants, applied here at import, before JAX starts its backend), ``threefry_cpu`` (JAX's
random hash compiled straight-line on the CPU: the same bits, less compile time; also applied
here). Knows nothing of networks or evolution.
"""

from physics import gymnax_hook, threefry_cpu, xla_cpu

xla_cpu.apply()
threefry_cpu.apply()
gymnax_hook.install()

from physics import (  # noqa: E402
    cartpole,
    checks,
    compaction,
    env,
    episode,
    fitness,
    generalization,
    tasks,
)

__all__ = [
    "cartpole",
    "checks",
    "compaction",
    "env",
    "episode",
    "fitness",
    "generalization",
    "gymnax_hook",
    "tasks",
    "threefry_cpu",
    "xla_cpu",
]
