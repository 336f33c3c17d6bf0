"""Standard and damping fitness on hand-computed examples."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from physics import episode, fitness, tasks
from physics.episode import EpisodeStats


def stats(balanced, failed, jiggle, recorded):
    return EpisodeStats(
        jnp.asarray(balanced, jnp.int32),
        jnp.asarray(failed),
        jnp.asarray(jiggle, jnp.float32),
        jnp.asarray(recorded, jnp.int32),
    )


def test_standard_counts_failing_decision_and_caps():
    s = stats([0, 9, 100_000], [True, True, False], [0, 0, 0], [0, 0, 0])
    np.testing.assert_array_equal(fitness.standard(s), [1, 10, 100_001])


def test_damping_hand_examples():
    # t = 1000 survived, last 100 jiggle terms summing to 7.5: 0.1 * 1 + 0.9 * 0.75 / 7.5.
    # t = 99: no f2 yet.  t = 100 with jiggle 3: f2 = 0.25.
    s = stats([1000, 99, 100], [False, True, True], [7.5, 1.0, 3.0], [1000, 99, 100])
    np.testing.assert_allclose(
        fitness.damping(s), [0.1 + 0.09, 0.1 * 0.099, 0.1 * 0.1 + 0.9 * 0.25], rtol=1e-6
    )
    # G07 variant: the failing decision counts toward t.
    g = fitness.damping(stats([99], [True], [2.0], [100]), "observation")
    np.testing.assert_allclose(g, [0.1 * 0.1 + 0.9 * 0.375], rtol=1e-6)


def test_damping_window_holds_last_100_post_action_states(x64):
    task = tasks.make("2a")
    params = task.default_params()

    def policy(w, c, obs):
        return c, jax.nn.sigmoid(w @ obs)

    lqr = [-0.21069466, -0.3681912, -6.44223865, -1.69113478, 4.48053032, 0.37003677]
    w = jnp.asarray([list(2 * np.array(lqr) * np.array(task.obs_divisors)) + [0.0]])
    # 200 steps, not the full 1,000: once the regulated cart is near rest, the 10/256 N force
    # floor makes it chatter and two compilations' last-bit differences grow to 1e-2 (from step
    # ~300 on); up to 200 the two programs agree to 1e-14.
    cfg = fitness.damping_config("state", chunk=37, max_steps=200)
    st = episode.run(policy, w, jnp.zeros((1, 0)), task, params, cfg)
    traj = episode.trajectory(policy, w[0], jnp.zeros(0), task, params, 200)
    t = int(st.balanced[0])
    assert t == int(traj["alive"].sum()) == 200
    states = np.asarray(traj["states"][1 : t + 1])
    want = np.abs(states[-100:, :4]).sum()
    assert float(st.jiggle[0]) == pytest.approx(want, rel=1e-9)
    assert int(st.recorded[0]) == t


def test_bad_variant():
    with pytest.raises(ValueError, match="damping variant"):
        fitness.damping_config("true-state")
