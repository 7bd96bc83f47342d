"""One environment's Box2D world, built from an episode's layout (docs/task.md, The world).

A fresh ``b2World`` per episode: Box2D is deterministic for the same sequence of calls, so the
same layout and the same actions give the same trajectory bit for bit, and no state leaks
from one episode to the next.

Bodies: one static *ground* body holds the border walls, the scenario's discs and boxes, and
anchors the cylinder's ground friction; the cylinder; and per robot a disc plus the kinematic
control body of its drive (``sim_server.drive``).

The gripper: a foot-bot grips with a gripper mounted on a passive turret that turns about the
robot's own vertical axis. Gripper and turret are rigid to the cylinder, so the only freedom
left is the base turning under the turret: a revolute joint between the cylinder and the robot
whose anchor is the robot's centre. The robot's centre then keeps its place relative to the
cylinder (0.6 m from its centre) while the base turns freely, as docs/task.md (Robots) describes.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from itertools import repeat

import Box2D
import numpy as np

from sim_server import drive
from sim_server.layout import Layout
from sim_server.physics import (
    ARENA_HALF_LENGTH_M,
    ARENA_HALF_WIDTH_M,
    CONTACT_FRICTION,
    CYLINDER_DRAG_PER_S,
    CYLINDER_FRICTION_FORCE_N,
    CYLINDER_FRICTION_TORQUE_N_M,
    CYLINDER_MASS_KG,
    CYLINDER_RADIUS_M,
    PHYSICS_SUBSTEPS,
    POSITION_ITERATIONS,
    ROBOT_MASS_KG,
    ROBOT_RADIUS_M,
    TICK_S,
    VELOCITY_ITERATIONS,
    WALL_THICKNESS_M,
    disc_density,
)

_HALF_WALL = WALL_THICKNESS_M / 2.0
BORDER_WALLS = np.array(
    [
        (0.0, ARENA_HALF_WIDTH_M - _HALF_WALL, ARENA_HALF_LENGTH_M, _HALF_WALL, 0.0),
        (0.0, -ARENA_HALF_WIDTH_M + _HALF_WALL, ARENA_HALF_LENGTH_M, _HALF_WALL, 0.0),
        (ARENA_HALF_LENGTH_M - _HALF_WALL, 0.0, _HALF_WALL, ARENA_HALF_WIDTH_M, 0.0),
        (-ARENA_HALF_LENGTH_M + _HALF_WALL, 0.0, _HALF_WALL, ARENA_HALF_WIDTH_M, 0.0),
    ]
)
"""(4, 5) the border walls as boxes cx, cy, half_w, half_h (m), angle (rad): inside the border."""


@dataclass(eq=False)
class EpisodeWorld:
    """The Box2D objects of one running episode."""

    layout: Layout
    world: Box2D.b2World
    ground: Box2D.b2Body
    cylinder: Box2D.b2Body
    robots: list[Box2D.b2Body]
    controls: list[Box2D.b2Body]
    """Each robot's drive control body (kinematic, no fixtures)."""
    grippers: list[Box2D.b2Joint | None]
    """Each robot's revolute joint to the cylinder; None once it has failed."""

    @property
    def walls(self) -> np.ndarray:
        """(W, 5) every static box: the border walls, then the scenario's boxes."""
        return np.concatenate([BORDER_WALLS, self.layout.boxes])

    def step(self) -> None:
        """Advance the physics by one control tick."""
        step_worlds([self.world])

    def fail(self, robot: int) -> None:
        """Robot ``robot`` loses power: its gripper releases and its wheels lock for good."""
        joint = self.grippers[robot]
        if joint is not None:
            self.world.DestroyJoint(joint)
            self.grippers[robot] = None
        drive.stop(self.controls[robot])


def step_worlds(worlds: Iterable[Box2D.b2World]) -> None:
    """Advance each of these worlds by one control tick (``b2World.Step`` is the compiled
    function itself, mapped over them with no Python loop)."""
    worlds = list(worlds)
    for _ in range(PHYSICS_SUBSTEPS):
        list(map(Box2D.b2World.Step, worlds, repeat(TICK_S / PHYSICS_SUBSTEPS),
                 repeat(VELOCITY_ITERATIONS), repeat(POSITION_ITERATIONS)))


def build_world(layout: Layout) -> EpisodeWorld:
    """A new Box2D world holding the layout: walls, obstacles, cylinder, attached robots."""
    # No continuous collision: nothing moves faster than 0.1 m/s, 1 cm a tick against walls
    # 10 cm thick, so nothing can tunnel, and the time-of-impact pass costs ~5 % of a step.
    world = Box2D.b2World(gravity=(0.0, 0.0), continuousPhysics=False)
    ground = world.CreateStaticBody()
    for cx, cy, half_w, half_h, angle in np.concatenate([BORDER_WALLS, layout.boxes]).tolist():
        ground.CreatePolygonFixture(box=(half_w, half_h, (cx, cy), angle), friction=CONTACT_FRICTION)
    for x, y, radius in layout.discs.tolist():
        ground.CreateCircleFixture(pos=(x, y), radius=radius, friction=CONTACT_FRICTION)

    cylinder = world.CreateDynamicBody(position=layout.cylinder_xy.tolist(),
                                       linearDamping=CYLINDER_DRAG_PER_S,
                                       angularDamping=CYLINDER_DRAG_PER_S)
    cylinder.CreateCircleFixture(radius=CYLINDER_RADIUS_M, friction=CONTACT_FRICTION,
                                 density=disc_density(CYLINDER_MASS_KG, CYLINDER_RADIUS_M))
    # ground friction: a friction joint to the static ground brakes the cylinder's velocity
    # with up to the Coulomb force and torque (anchored at the origins: velocities only)
    world.CreateFrictionJoint(bodyA=ground, bodyB=cylinder, localAnchorA=(0.0, 0.0),
                              localAnchorB=(0.0, 0.0), maxForce=CYLINDER_FRICTION_FORCE_N,
                              maxTorque=CYLINDER_FRICTION_TORQUE_N_M)

    robots, controls, grippers = [], [], []
    for x, y, heading in layout.robot_start_poses().tolist():
        robot = world.CreateDynamicBody(position=(x, y), angle=heading)
        robot.CreateCircleFixture(radius=ROBOT_RADIUS_M, friction=CONTACT_FRICTION,
                                  density=disc_density(ROBOT_MASS_KG, ROBOT_RADIUS_M))
        robots.append(robot)
        controls.append(drive.add_drive(world, robot))
        grippers.append(world.CreateRevoluteJoint(bodyA=cylinder, bodyB=robot, anchor=(x, y)))
    return EpisodeWorld(layout=layout, world=world, ground=ground, cylinder=cylinder,
                        robots=robots, controls=controls, grippers=grippers)
