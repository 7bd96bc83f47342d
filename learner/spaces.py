"""Action spaces of the learner's algorithms: the mapping of ``protocol.actions``, re-exported.

The mapping from an algorithm's action to wheel-speed changes is shared with ``tether.envs``,
so it lives in ``protocol/actions.py`` (pure numpy, no torch); see that module.
"""

from protocol.actions import (
    CONTINUOUS_SCALE_CM_S,
    WHEEL_STEP_CM_S,
    ActionScale,
    ActionSpace,
    ContinuousWheelActions,
    DiscreteWheelActions,
)

__all__ = ["CONTINUOUS_SCALE_CM_S", "WHEEL_STEP_CM_S", "ActionScale", "ActionSpace",
           "ContinuousWheelActions", "DiscreteWheelActions"]
