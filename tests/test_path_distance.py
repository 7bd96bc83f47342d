"""The progress reward measured around the walls: distances by hand on a gate, and the trainer
rewarding a detour to the opening that the straight line counts as going away."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from learner.algorithms import make_algorithm
from learner.path_distance import CLEARANCE_M, PathDistance
from tests.test_trainer import F, R, feed, make_controller, make_step

GROW = 0.5
GOAL = np.array([4.0, -3.0])
# A gate's lower box: x in [-2.25, -1.75], y from the border (-5) up to the opening's edge at 1.
WALL = np.array([[-2.0, -2.0, 0.25, 3.0, 0.0]])
BORDER = np.array([[0.0, 5.05, 10.0, 0.05, 0.0], [0.0, -5.05, 10.0, 0.05, 0.0]])


def around(*points: tuple[float, float]) -> float:
    return sum(math.dist(a, b) for a, b in zip(points, points[1:], strict=False))


def test_an_open_line_is_the_straight_distance():
    path = PathDistance(np.vstack([BORDER, WALL]), GOAL, GROW)
    assert path(np.array([0.0, 0.0])) == pytest.approx(5.0)  # past the wall
    level = PathDistance(np.vstack([BORDER, WALL]), np.array([4.0, 3.0]), GROW)
    assert level(np.array([-6.0, 3.0])) == pytest.approx(10.0)  # through the opening


def test_a_blocked_line_goes_round_the_openings_two_corners():
    path = PathDistance(np.vstack([BORDER, WALL]), GOAL, GROW)
    edge = 1.0 + GROW + CLEARANCE_M
    front, back = -2.25 - GROW - CLEARANCE_M, -1.75 + GROW + CLEARANCE_M
    assert path(np.array([-6.0, -3.0])) == pytest.approx(
        around((-6.0, -3.0), (front, edge), (back, edge), tuple(GOAL)))


def test_the_shorter_way_round_wins_and_the_border_closes_the_other():
    start = np.array([-6.0, -3.0])
    no_border = PathDistance(WALL, GOAL, GROW)(start)  # under the wall's lower end is shorter
    bottom = -5.0 - GROW - CLEARANCE_M
    assert no_border == pytest.approx(around(tuple(start), (-2.25 - GROW - CLEARANCE_M, bottom),
                                             (-1.75 + GROW + CLEARANCE_M, bottom), tuple(GOAL)))
    assert PathDistance(np.vstack([BORDER, WALL]), GOAL, GROW)(start) > no_border


def test_a_cylinder_touching_the_wall_is_not_blocked_by_it_from_inside():
    path = PathDistance(np.vstack([BORDER, WALL]), GOAL, GROW)
    touching = np.array([-2.25 - GROW, -3.0])  # centre one radius from the wall's face
    assert math.isfinite(path(touching)) and path(touching) > math.dist(touching, GOAL)


def test_a_goal_the_walls_enclose_falls_back_to_the_straight_line():
    path = PathDistance(np.array([[4.0, -3.0, 1.0, 1.0, 0.0]]), GOAL, GROW)
    assert path(np.array([-6.0, -3.0])) == pytest.approx(10.0)


def test_a_turned_box_blocks_as_it_lies():
    # The wall turned a quarter: a thin box along x at y = 0 now stands across x = 0.
    lying = PathDistance(np.array([[0.0, 0.0, 3.0, 0.1, 0.0]]), np.array([5.0, 0.0]), GROW)
    standing = PathDistance(np.array([[0.0, 0.0, 3.0, 0.1, math.pi / 2]]), np.array([5.0, 0.0]),
                            GROW)
    assert lying(np.array([-5.0, 0.0])) > 10.0  # along the line: blocked end to end
    assert standing(np.array([-5.0, 0.0])) > 10.0
    assert standing(np.array([-5.0, 8.0])) == pytest.approx(math.dist((-5, 8), (5, 0)))  # over its end


def gate_step(seq, status, cylinder_xy, walls=None):
    """One env, two robots; the goal at GOAL; the walls listed (a FIRST Step's)."""
    step = make_step(seq, [status], [2], fill=float(seq))
    walls = np.zeros((0, 5), np.float32) if walls is None else walls.astype(np.float32)
    return dataclasses.replace(
        step, goal=GOAL[None, :].astype(np.float32),
        cylinder=np.array([[*cylinder_xy, 0.0]], np.float32),
        wall_counts=np.array([len(walls)], np.int32), walls=walls)


def test_the_trainer_rewards_a_detour_to_the_opening_that_the_straight_line_counts_as_away(tmp_path):
    learned = {}
    for around_walls in (False, True):
        controller, replay = make_controller(tmp_path, progress_reward_per_m=10.0,
                                             progress_around_walls=around_walls)
        feed(controller, "a", gate_step(0, F, (-2.8, -3.0), np.vstack([BORDER, WALL])))
        feed(controller, "a", gate_step(1, R, (-2.8, -2.0)))  # 1 m along the wall, up
        learned[around_walls] = replay.rewards[:2].copy()
    paper = float(make_step(1, [R], [2], fill=1.0).reward[0])  # the simulator's, as it came
    straight = 10.0 * (math.dist((-2.8, -3.0), GOAL) - math.dist((-2.8, -2.0), GOAL))
    assert straight < 0
    np.testing.assert_allclose(learned[False], [paper + straight] * 2, rtol=1e-5)
    np.testing.assert_allclose(learned[True], [paper + 10.0] * 2, rtol=1e-4)  # 1 m nearer the corner


def test_progress_around_walls_needs_a_progress_reward():
    with pytest.raises(ValueError, match="needs progress_reward_per_m > 0"):
        make_algorithm("dqn", {"progress_around_walls": True}, seed=0, device="cpu")
