"""Proximity sensors: hand-computed geometry, and agreement with Box2D's own ray casts."""

from __future__ import annotations

import math

import Box2D
import numpy as np
import pytest

from protocol.messages import Act
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.observe import PROXIMITY
from sim_server.physics import ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M, ROBOT_RADIUS_M
from sim_server.sensing import (
    FAR_BOX,
    PAPER_DECAY_M,
    SENSOR_ANGLES_RAD,
    SENSOR_COUNT,
    ProximitySensors,
    Scene,
    sensor_model,
)
from sim_server.vec_env import VecEnv

PAPER = sensor_model(WorldSettings())
ORIGINAL = sensor_model(WorldSettings(proximity="original"))
INNER_X = ARENA_HALF_LENGTH_M - 0.1
INNER_Y = ARENA_HALF_WIDTH_M - 0.1


def lone_robot_readings(pose, discs=(), boxes=(), model=PAPER) -> np.ndarray:
    """Readings of one robot at ``pose`` in an env holding only it, ``discs`` and ``boxes``."""
    sensors = ProximitySensors(model)
    sensors.configure(Scene(
        robot_env=np.array([0]), robot_slot=np.array([0]),
        disc_radius=np.array([[ROBOT_RADIUS_M, *(r for _, _, r in discs)]]),
        disc_xy=np.array([[(0.0, 0.0), *((x, y) for x, y, _ in discs)]]),
        moving_slot=np.array([0]), boxes=np.array([list(boxes) or [FAR_BOX]], dtype=float)))
    return sensors.read(np.array([pose], dtype=float), np.array([pose[:2]], dtype=float))[0]


def test_robot_facing_a_wall_at_a_known_distance():
    gap = 0.5
    readings = lone_robot_readings((INNER_X - ROBOT_RADIUS_M - gap, 0.0, 0.0))
    assert readings[0] == pytest.approx(math.exp(-gap / PAPER_DECAY_M), abs=1e-6)
    # sensor 6 looks along +y: the top wall is 4.9 - 0.085 m away, beyond the 2 m range
    assert readings[6] == 0.0
    # sensor 2 (30° left) starts 0.085 cos 30° ahead of the centre and meets the same wall
    ahead = gap + ROBOT_RADIUS_M * (1 - math.cos(math.pi / 6))
    assert readings[2] == pytest.approx(math.exp(-ahead / math.cos(math.pi / 6) / PAPER_DECAY_M))


def test_wall_to_the_left_and_the_original_variant():
    gap = 0.3
    pose = (0.0, INNER_Y - ROBOT_RADIUS_M - gap, 0.0)
    assert lone_robot_readings(pose)[6] == pytest.approx(math.exp(-gap / PAPER_DECAY_M))
    original = lone_robot_readings(pose, model=ORIGINAL)
    assert original[6] == pytest.approx(math.exp(-gap))
    far = lone_robot_readings((0.0, INNER_Y - ROBOT_RADIUS_M - 1.5, 0.0), model=ORIGINAL)
    assert far[6] == 0.0  # 1.5 m is beyond the original 1 m range


def test_robot_beside_the_cylinder():
    """Robot centre 0.6 m from the cylinder centre, facing it: 0.015 m ahead; at 30° the ray
    meets the circle at 0.6 cos 30° - sqrt(0.5² - (0.6 sin 30°)²) - 0.085 = 0.03462 m."""
    readings = lone_robot_readings((0.0, 0.0, math.pi), discs=[(-0.6, 0.0, 0.5)])
    assert readings[0] == pytest.approx(math.exp(-0.015 / PAPER_DECAY_M))
    at_30 = 0.6 * math.cos(math.pi / 6) - math.sqrt(0.25 - 0.09) - ROBOT_RADIUS_M
    assert readings[2] == pytest.approx(math.exp(-at_30 / PAPER_DECAY_M))
    assert readings[SENSOR_COUNT - 2] == pytest.approx(readings[2])
    assert readings[12] == 0.0  # looking away from it, nothing within 2 m


def test_robot_facing_a_box_and_one_behind_it():
    box = (2.0, 0.0, 0.25, 1.0, 0.0)  # its near face at x = 1.75
    readings = lone_robot_readings((1.0, 0.0, 0.0), boxes=[box])
    assert readings[0] == pytest.approx(math.exp(-(0.75 - ROBOT_RADIUS_M) / PAPER_DECAY_M))
    tilted = (2.0, 0.0, 0.25, 1.0, math.pi / 2)  # now 2 m wide, 0.5 m deep: face at x = 1.0
    readings = lone_robot_readings((0.0, 0.0, 0.0), boxes=[tilted])
    assert readings[0] == pytest.approx(math.exp(-(1.0 - ROBOT_RADIUS_M) / PAPER_DECAY_M))
    # rays that start inside a shape do not see it (as Box2D's), and the walls are far
    assert lone_robot_readings((2.0, 0.0, 0.0), boxes=[box]).max() == 0.0


class _Nearest(Box2D.b2RayCastCallback):
    """Closest fixture along a ray, ignoring one body (the sensing robot)."""

    def __init__(self, ignore: Box2D.b2Body) -> None:
        super().__init__()
        self.ignore = ignore
        self.fraction = math.inf

    def ReportFixture(self, fixture, point, normal, fraction):  # noqa: N802 (Box2D's name)
        if fixture.body == self.ignore:
            return -1.0
        self.fraction = min(self.fraction, fraction)
        return fraction


def box2d_readings(world: Box2D.b2World, robot: Box2D.b2Body, model) -> np.ndarray:
    """The 24 readings of ``robot`` computed with ``b2World.RayCast``, the reference."""
    x, y, heading = robot.position.x, robot.position.y, robot.angle
    out = np.zeros(SENSOR_COUNT)
    for k, alpha in enumerate(SENSOR_ANGLES_RAD):
        ux, uy = math.cos(heading + alpha), math.sin(heading + alpha)
        start = (x + ROBOT_RADIUS_M * ux, y + ROBOT_RADIUS_M * uy)
        end = (start[0] + model.range_m * ux, start[1] + model.range_m * uy)
        nearest = _Nearest(robot)
        world.RayCast(nearest, start, end)
        if nearest.fraction <= 1.0:
            out[k] = math.exp(-nearest.fraction * model.range_m / model.decay_m)
    return out


def scrambled_scene(envs: VecEnv, rng: np.random.Generator) -> None:
    """Release every robot and scatter robots and cylinders over the left half of the arena,
    where the obstacles are, so rays meet walls, discs, boxes and each other at all angles."""
    for env in range(envs.n_envs):
        episode = envs.episode(env)
        for robot in range(len(episode.robots)):
            episode.fail(robot)
        episode.cylinder.position = (rng.uniform(-8.5, 0.5), rng.uniform(-4.0, 4.0))
        for robot in episode.robots:
            robot.position = (rng.uniform(-9.7, 1.0), rng.uniform(-4.7, 4.7))
            robot.angle = rng.uniform(-10.0, 10.0)


@pytest.mark.parametrize("proximity", ["paper", "original"])
def test_matches_box2d_ray_casts_on_random_scenes(proximity):
    settings = WorldSettings(proximity=proximity)
    model = sensor_model(settings)
    specs = [EpisodeSpec(env=0, seed=11, robots=6, scenario="open"),
             EpisodeSpec(env=1, seed=12, robots=8, scenario="cylinders", params={"obstacles": 6}),
             EpisodeSpec(env=2, seed=13, robots=4, scenario="gate", params={"gate_opening_m": 4.0}),
             EpisodeSpec(env=3, seed=14, robots=10, scenario="cylinders", params={"obstacles": 12})]
    envs = VecEnv(len(specs), settings)
    step = envs.apply(Act(seq=0, actions=np.zeros((0, 2), np.float32), resets=tuple(specs)))
    rng = np.random.default_rng(0)
    compared = hits = 0
    for _ in range(3):
        scrambled_scene(envs, rng)
        step = envs.apply(Act(seq=step.seq, actions=np.zeros((len(step.obs), 2), np.float32)))
        rows = np.concatenate([[0], np.cumsum(step.robots)])
        for env in range(len(specs)):
            episode = envs.episode(env)
            ours = step.obs[rows[env] : rows[env + 1], PROXIMITY]
            reference = np.array([box2d_readings(episode.world, r, model) for r in episode.robots])
            np.testing.assert_allclose(ours, reference, rtol=0, atol=1e-5)
            compared += reference.size
            hits += np.count_nonzero(reference)
    assert compared == 3 * 28 * SENSOR_COUNT and hits > compared // 10


def test_a_ray_starting_inside_a_touching_body_reads_one_not_more():
    # Box2D lets bodies in contact overlap by a few mm, so a surface distance can be just below 0.
    readings = sensor_model(WorldSettings()).readings(np.array([-0.004, -1e-7, 0.0, 0.5, np.inf]))
    assert readings.dtype == np.float32 and readings.max() == 1.0
    assert list(readings[:3]) == [1.0, 1.0, 1.0] and 0 < readings[3] < 1 and readings[4] == 0
