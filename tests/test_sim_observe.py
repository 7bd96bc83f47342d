"""Observation frames and angles, and the reward's sign and magnitude (docs/task.md, Observation, Reward)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol.world import WorldSettings
from sim_server.observe import (
    CYLINDER_ANGLE,
    CYLINDER_DISTANCE,
    CYLINDER_GOAL_DISTANCE,
    GOAL_ANGLE,
    GOAL_DISTANCE,
    PROXIMITY,
    WHEELS,
    observe,
)
from sim_server.reward import direction_term, reached_goal, tick_reward

PAPER = WorldSettings()


def one_robot(pose, goal, cylinder=(0.0, -3.0), wheels=(0.0, 0.0), proximity=None):
    """The observation of one robot."""
    readings = np.zeros((1, 24)) if proximity is None else np.asarray([proximity])
    return observe(np.array([pose], float), np.array([wheels], float), np.array([cylinder], float),
                   np.array([goal], float), readings)[0]


@pytest.mark.parametrize(
    "heading, goal, angle",
    [
        (0.0, (3.0, 0.0), 0.0),  # straight ahead
        (0.0, (0.0, 2.0), math.pi / 2),  # to the left
        (0.0, (0.0, -2.0), -math.pi / 2),  # to the right
        (0.0, (-1.0, 0.0), math.pi),  # behind: +π, never -π
        (math.pi / 2, (0.0, 5.0), 0.0),  # facing +y, goal along +y
        (math.pi / 2, (-1.0, 0.0), math.pi / 2),  # facing +y, -x is on the left
        (-3.0, (-1.0, -1.0), -3 * math.pi / 4 + 3.0),  # any heading, any direction
        (7.0, (1.0, 0.0), 2 * math.pi - 7.0),  # headings are taken modulo 2π
    ],
)
def test_goal_angle_is_in_the_robot_frame(heading, goal, angle):
    obs = one_robot((0.0, 0.0, heading), goal)
    assert obs[GOAL_ANGLE] == pytest.approx(angle, abs=1e-6)
    assert -math.pi < obs[GOAL_ANGLE] <= math.pi
    assert obs[GOAL_DISTANCE] == pytest.approx(math.hypot(*goal))


def test_cylinder_wheels_and_readings_fill_their_slots():
    readings = np.linspace(0.0, 1.0, 24)
    obs = one_robot((1.0, 1.0, math.pi), goal=(4.0, 5.0), cylinder=(1.0, 0.4), wheels=(-3.5, 7.0),
                    proximity=readings)
    assert obs.dtype == np.float32 and obs.shape == (31,)
    assert obs[CYLINDER_DISTANCE] == pytest.approx(0.6)
    assert obs[CYLINDER_ANGLE] == pytest.approx(math.pi / 2)  # facing -x, -y is on the left
    assert obs[CYLINDER_GOAL_DISTANCE] == pytest.approx(math.hypot(3.0, 4.6))
    np.testing.assert_array_equal(obs[WHEELS], [-3.5, 7.0])
    np.testing.assert_allclose(obs[PROXIMITY], readings, atol=1e-7)


def reward_of(move, proximity=0.0, settings=PAPER) -> float:
    """Reward of a robot whose cylinder at the origin moves by ``move`` toward a goal at (5, 0)."""
    direction = direction_term(np.zeros((1, 2)), np.array([move], float), np.array([[5.0, 0.0]]))
    return float(tick_reward(direction, np.array([0]), np.full((1, 24), proximity), settings)[0])


def test_reward_rewards_moving_toward_the_goal():
    assert reward_of((0.01, 0.0)) == pytest.approx(-1.0)
    assert reward_of((0.0, 0.01)) == pytest.approx(-2.0)
    assert reward_of((-0.01, 0.0)) == pytest.approx(-3.0)
    assert reward_of((0.01, 0.01)) == pytest.approx(-2.0 + math.sqrt(0.5))
    assert reward_of((5e-5, 0.0)) == pytest.approx(-2.0)  # below 1e-4 m the cosine is 0


def test_reward_proximity_penalty_and_its_original_variant():
    assert reward_of((0.01, 0.0), proximity=0.5) == pytest.approx(-1.5)
    original = WorldSettings(proximity_penalty="original")
    assert reward_of((0.01, 0.0), proximity=0.5, settings=original) == pytest.approx(-1.0 - 1.2)


def test_success_radius():
    goal = np.array([[4.0, 0.0], [4.0, 0.0]])
    cylinder = np.array([[2.01, 0.0], [1.99, 0.0]])
    np.testing.assert_array_equal(reached_goal(cylinder, goal, WorldSettings()), [True, False])
    wide = WorldSettings(success_radius_m=2.5)
    np.testing.assert_array_equal(reached_goal(cylinder, goal, wide), [True, True])
