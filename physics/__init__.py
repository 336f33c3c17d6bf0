"""physics: the pole-balancing world of Gomez et al. (2008), Section 5.3 and Appendix A.

Modules: ``cartpole`` (dynamics), ``tasks`` (1a/1b/2a/2b and their decision step), ``fitness``,
``episode`` (batched, early-exiting runner), ``compaction`` (its live-lane engines),
``generalization`` (Gruau's 625-start test), ``env`` (gymnax-style environment without gymnax),
``gymnax_env`` (a true gymnax environment, optional extra; ``gymnax_hook`` registers it), ``checks``
(argument checks before tracing, shared by every layer), ``xla_cpu`` (the one XLA setting the
CPU path wants, applied here at import, before JAX starts its backend). Knows nothing of
networks or evolution.
"""

from physics import gymnax_hook, xla_cpu

xla_cpu.apply()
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
    "xla_cpu",
]
