"""The drive and the calibration bars of docs/task.md, Robots (physics constants in
sim_server/physics.py)."""

from __future__ import annotations

import math

import Box2D
import numpy as np
import pytest

from protocol.world import EpisodeSpec, WorldSettings
from sim_server import drive
from sim_server.layout import make_layout
from sim_server.physics import AXLE_M, TICK_S, WHEEL_SPEED_MAX_CM_S
from sim_server.world import EpisodeWorld, build_world

FULL_SPEED_M_S = WHEEL_SPEED_MAX_CM_S / 100.0


def test_wheel_changes_add_then_clamp_and_dead_robots_stay_still():
    wheels = np.array([[9.95, -9.95], [3.0, 4.0], [5.0, 5.0]])
    alive = np.array([True, True, False])
    drive.change_wheels(wheels, np.array([[0.1, -0.1], [-0.1, 0.1], [0.1, 0.1]]), alive)
    np.testing.assert_allclose(wheels, [[10.0, -10.0], [2.9, 4.1], [0.0, 0.0]])


def test_wheel_speeds_give_forward_speed_and_turn_rate():
    forward, turn = drive.body_twist(np.array([[10.0, 10.0], [-5.0, 5.0], [2.0, 6.0]]))
    np.testing.assert_allclose(forward, [0.1, 0.0, 0.04])
    np.testing.assert_allclose(turn, [0.0, 0.1 / AXLE_M, 0.04 / AXLE_M])


def attached_world(robots: int, heading: float = 0.0, seed: int = 3) -> EpisodeWorld:
    """An open-arena episode whose robots have all been turned to face ``heading``."""
    world = build_world(make_layout(EpisodeSpec(env=0, seed=seed, robots=robots), WorldSettings()))
    for robot in world.robots:
        robot.angle = heading
    return world


def drive_ticks(world: EpisodeWorld, wheels_cm_s, ticks: int) -> np.ndarray:
    """Hold every robot's wheels at ``wheels_cm_s`` for ``ticks``; (ticks + 1, 2) cylinder path."""
    wheels = np.tile(np.asarray(wheels_cm_s, dtype=float), (len(world.robots), 1))
    path = [tuple(world.cylinder.position)]
    for _ in range(ticks):
        heading = np.array([robot.angle for robot in world.robots])
        drive.command(world.controls, heading, wheels)
        world.step()
        path.append(tuple(world.cylinder.position))
    return np.array(path)


def steady_speed(path: np.ndarray) -> float:
    """Cylinder speed over the second half of ``path``, m/s."""
    half = len(path) // 2
    return float(np.hypot(*(path[-1] - path[half])) / ((len(path) - 1 - half) * TICK_S))


@pytest.mark.parametrize("robots, fraction", [(4, 0.9), (2, 0.5)])
def test_attached_robots_driving_the_same_way_carry_the_cylinder(robots, fraction):
    for heading in (0.0, 2.0):
        path = drive_ticks(attached_world(robots, heading), (10.0, 10.0), 100)
        assert steady_speed(path) >= fraction * FULL_SPEED_M_S
        direction = math.atan2(*(path[-1] - path[50])[::-1])
        assert direction == pytest.approx(heading, abs=0.05)


def test_one_robot_alone_is_far_slower():
    speed = steady_speed(drive_ticks(attached_world(1), (10.0, 10.0), 100))
    assert speed < 0.2 * FULL_SPEED_M_S
    four = steady_speed(drive_ticks(attached_world(4), (10.0, 10.0), 100))
    assert speed < 0.25 * four


def lone_cylinder(world: EpisodeWorld) -> EpisodeWorld:
    """``world`` with its robots removed: the cylinder alone on the floor."""
    for body in world.robots + world.controls:
        world.world.DestroyBody(body)
    world.robots, world.controls, world.grippers = [], [], []
    return world


def test_a_cylinder_left_alone_stops_within_half_a_second():
    world = lone_cylinder(attached_world(1))
    world.cylinder.linearVelocity = (FULL_SPEED_M_S, 0.0)
    world.cylinder.angularVelocity = 0.5
    ticks = 0
    while world.cylinder.linearVelocity.length > 1e-4 or abs(world.cylinder.angularVelocity) > 1e-4:
        world.step()
        ticks += 1
        assert ticks * TICK_S <= 0.5


def released(world: EpisodeWorld, robot: int) -> EpisodeWorld:
    """Release ``robot`` from the cylinder without stopping its wheels (a free robot)."""
    world.world.DestroyJoint(world.grippers[robot])
    world.grippers[robot] = None
    return world


@pytest.mark.parametrize("wheels", [(10.0, 10.0), (10.0, 6.0), (-10.0, -10.0), (10.0, -10.0)])
def test_a_free_robot_follows_its_wheels_and_never_exceeds_their_speed(wheels):
    """Differential-drive kinematics: forward speed (vL+vR)/2, turn rate (vR-vL)/axle, so the
    robot runs on a circle of radius forward/turn about a centre on its left; no sideways slip
    would take it off that circle."""
    world = released(attached_world(1), 0)
    robot = world.robots[0]
    robot.position = start = (world.cylinder.position.x + 3.0, world.cylinder.position.y)
    forward, turn = drive.body_twist(np.array([wheels]))
    speeds, path = [], []
    for _ in range(60):
        drive.command(world.controls, np.array([robot.angle]), np.array([wheels]))
        world.step()
        speeds.append(robot.linearVelocity.length)
        path.append(tuple(robot.position))
    assert max(speeds) <= FULL_SPEED_M_S + 1e-6
    assert speeds[-1] == pytest.approx(abs(forward[0]), abs=1e-4)
    if turn[0] != 0.0:
        radius = forward[0] / turn[0]
        centre = np.array([start[0], start[1] + radius])  # the robot faced +x at the start
        np.testing.assert_allclose(np.hypot(*(np.array(path) - centre).T), abs(radius), atol=1e-4)
    else:
        np.testing.assert_allclose(np.array(path)[:, 1], start[1], atol=1e-5)


def test_a_failed_robot_detaches_and_stops_while_the_others_carry_on():
    world = attached_world(4)
    drive_ticks(world, (10.0, 10.0), 40)
    behind = int(np.argmin([robot.position.x for robot in world.robots]))
    joints = len(world.world.joints)
    world.fail(behind)
    assert world.grippers[behind] is None and len(world.world.joints) == joints - 1
    wheels = np.full((4, 2), 10.0)
    wheels[behind] = 0.0
    for _ in range(30):
        drive.command(world.controls, np.array([r.angle for r in world.robots]), wheels)
        world.step()
    failed = world.robots[behind]
    assert failed.linearVelocity.length < 1e-6
    assert world.cylinder.linearVelocity.length > 0.9 * FULL_SPEED_M_S
    gap = (world.cylinder.position - failed.position).length
    assert gap > 0.6 + 0.25  # left behind: the cylinder moved on 3 s at 10 cm/s without it
    assert isinstance(world.grippers[(behind + 1) % 4], Box2D.b2RevoluteJoint)
