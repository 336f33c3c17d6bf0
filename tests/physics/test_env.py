"""The gymnax-style environment agrees with the episode runner."""

import jax
import jax.numpy as jnp

from physics import env, episode, tasks


def test_env_episode_matches_runner():
    task = tasks.make("1a")
    e = env.PoleBalancing(task)
    w = jnp.array([0.5, 1.0, 3.0, 0.5, 0.0])
    obs, state = e.reset(jax.random.key(0))
    assert obs.shape == e.observation_shape
    step = jax.jit(e.step)
    total = 0.0
    for _ in range(500):
        obs, state, r, term, trunc, _ = step(jax.random.key(0), state, jax.nn.sigmoid(w @ obs))
        total += float(r)
        if bool(term) or bool(trunc):
            break

    def policy(w, c, o):
        return c, jax.nn.sigmoid(w @ o)

    stats = episode.run(
        policy,
        w[None],
        jnp.zeros((1, 0)),
        task,
        task.default_params(),
        episode.EpisodeConfig(500, 50),
    )
    assert total == float(stats.balanced[0])
