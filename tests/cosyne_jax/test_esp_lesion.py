"""cosyne_jax.esp_lesion: the rows of a lesion-test generation, against their definition.

What a test decides (remove, add, keep the best network) is tested through the strategy, in
test_esp.py.
"""

import jax.numpy as jnp
import numpy as np

from cosyne_jax import esp_lesion


def test_rows_mark_the_intact_network_and_one_row_per_active_slot():
    active = jnp.array([True, False, True, True, False])
    evaluate, masks = esp_lesion.rows(active, 12)
    assert evaluate.shape == (12,) and masks.shape == (12, 5)
    # Row 0 intact; row 1 + k lesions slot k, evaluated only for active k; rows past 1 + Z never.
    np.testing.assert_array_equal(
        evaluate, [True, True, False, True, True, False, False, False, False, False, False, False]
    )
    np.testing.assert_array_equal(masks[0], active)
    for k in range(5):
        expected = np.asarray(active).copy()
        expected[k] = False
        np.testing.assert_array_equal(masks[1 + k], expected)
    for r in range(6, 12):
        np.testing.assert_array_equal(masks[r], active)


def test_rows_of_a_one_unit_network():
    evaluate, masks = esp_lesion.rows(jnp.array([True, False, False]), 4)
    np.testing.assert_array_equal(evaluate, [True, True, False, False])
    assert not bool(masks[1].any())  # the only unit lesioned: an empty network
