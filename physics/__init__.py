"""physics: the pole-balancing world of Gomez et al. (2008), Section 5.3 and Appendix A.

Modules: ``cartpole`` (dynamics), ``tasks`` (1a/1b/2a/2b), ``fitness``, ``episode`` (batched,
early-exiting, compacting runner), ``generalization`` (Gruau's 625-start test), ``env``
(gymnax-style environment). Knows nothing of networks or evolution.
"""

from physics import cartpole, env, episode, fitness, generalization, tasks

__all__ = ["cartpole", "env", "episode", "fitness", "generalization", "tasks"]
