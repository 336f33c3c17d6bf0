"""physics: the pole-balancing world of Gomez et al. (2008), Section 5.3 and Appendix A.

Modules: ``cartpole`` (dynamics), ``tasks`` (1a/1b/2a/2b), ``fitness``, ``episode`` (batched,
early-exiting, compacting runner), ``generalization`` (Gruau's 625-start test), ``env``
(gymnax-style environment), ``xla_cpu`` (the one XLA setting the CPU path wants, applied here at
import, before JAX starts its backend). Knows nothing of networks or evolution.
"""

from physics import xla_cpu

xla_cpu.apply()

from physics import cartpole, env, episode, fitness, generalization, tasks  # noqa: E402

__all__ = ["cartpole", "env", "episode", "fitness", "generalization", "tasks", "xla_cpu"]
