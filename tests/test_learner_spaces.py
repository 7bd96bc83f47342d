"""Action spaces: what each algorithm action means in wheel-speed changes (docs/task.md, Actions)."""

import numpy as np
import pytest

from learner.spaces import ContinuousWheelActions, DiscreteWheelActions

# a -> (ΔL, ΔR) in cm/s: ΔL = (a // 3 - 1)·0.1, ΔR = (a % 3 - 1)·0.1
EXPECTED_DISCRETE = {
    0: (-0.1, -0.1), 1: (-0.1, 0.0), 2: (-0.1, 0.1),
    3: (0.0, -0.1), 4: (0.0, 0.0), 5: (0.0, 0.1),
    6: (0.1, -0.1), 7: (0.1, 0.0), 8: (0.1, 0.1),
}


def test_all_nine_discrete_actions_map_to_the_spec_table():
    space = DiscreteWheelActions()
    deltas = space.to_wheel_deltas(np.arange(9))
    assert deltas.dtype == np.float32 and deltas.shape == (9, 2)
    for a, (left, right) in EXPECTED_DISCRETE.items():
        np.testing.assert_allclose(deltas[a], (left, right), atol=1e-7)
    assert space.n == 9 and space.action_shape == () and space.action_dtype == np.int64


@pytest.mark.parametrize("bad", [np.array([9]), np.array([-1]), np.array([0.5]),
                                 np.zeros((2, 1), dtype=np.int64)])
def test_discrete_space_refuses_what_is_not_an_action(bad):
    with pytest.raises(ValueError):
        DiscreteWheelActions().to_wheel_deltas(bad)


@pytest.mark.parametrize("scale", [0.1, 1.0])
def test_continuous_actions_scale_to_cm_s_and_clip_at_the_range(scale):
    space = ContinuousWheelActions(scale)
    actions = np.array([[1.0, -1.0], [0.5, 0.0], [3.0, -7.0]], dtype=np.float32)
    deltas = space.to_wheel_deltas(actions)
    assert deltas.dtype == np.float32
    np.testing.assert_allclose(deltas, [[scale, -scale], [0.5 * scale, 0.0], [scale, -scale]],
                               rtol=1e-6)
    assert space.action_shape == (2,) and space.action_dtype == np.float32


def test_continuous_space_refuses_the_wrong_shape():
    with pytest.raises(ValueError, match=r"\(B, 2\)"):
        ContinuousWheelActions(0.1).to_wheel_deltas(np.zeros(2, dtype=np.float32))
