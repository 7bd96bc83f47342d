"""The foot-bot's differential drive, as ARGoS's 2-D engine models it (docs/task.md, Robots;
docs/performance.md, Probes behind the design).

Setting a robot's velocity directly, or pushing it with forces, does not work once ground
friction is modelled by friction joints: the joints eat the injected momentum. What works, and
what ARGoS does, is a kinematic *control body* per robot that is given the commanded velocity
each tick and pulls the robot along through a friction joint whose maximum force and torque
are the robot's traction. The joint drives the robot's whole planar velocity toward
(forward speed along the heading, no sideways speed), so a robot never slips sideways, reaches
its wheel speed when unhindered, and is slowed when it drags a heavy object. The same joint is
the robot's ground friction: a robot whose wheels stop (a failed one) is held by it.

Wheel speeds live in vectorised numpy arrays (cm/s, as observed and acted on); only the last
step, handing each control body its velocity, is a loop over Box2D bodies.
"""

from __future__ import annotations

from collections.abc import Sequence

import Box2D
import numpy as np

from sim_server.bodies import set_velocities
from sim_server.physics import (
    AXLE_M,
    ROBOT_TRACTION_FORCE_N,
    ROBOT_TRACTION_TORQUE_N_M,
    TICK_S,
    WHEEL_SPEED_MAX_CM_S,
)

M_PER_CM = 0.01


def add_drive(world: Box2D.b2World, robot: Box2D.b2Body) -> Box2D.b2Body:
    """Give ``robot`` its control body and traction joint; returns the control body.

    Both anchors sit at the bodies' own origins, so the joint constrains the velocities only:
    where the control body has wandered to does not matter, and it has no fixtures to collide.
    """
    control = world.CreateKinematicBody(position=robot.position, angle=robot.angle)
    world.CreateFrictionJoint(
        bodyA=control,
        bodyB=robot,
        localAnchorA=(0.0, 0.0),
        localAnchorB=(0.0, 0.0),
        maxForce=ROBOT_TRACTION_FORCE_N,
        maxTorque=ROBOT_TRACTION_TORQUE_N_M,
    )
    return control


def change_wheels(wheels_cm_s: np.ndarray, deltas_cm_s: np.ndarray, alive: np.ndarray) -> None:
    """Add the (R, 2) wheel-speed changes, clamp to ± the wheel limit; dead robots stay at 0."""
    np.add(wheels_cm_s, deltas_cm_s, out=wheels_cm_s)
    np.maximum(wheels_cm_s, -WHEEL_SPEED_MAX_CM_S, out=wheels_cm_s)  # np.clip's Python layer
    np.minimum(wheels_cm_s, WHEEL_SPEED_MAX_CM_S, out=wheels_cm_s)  # costs more than both
    wheels_cm_s[~alive] = 0.0


def body_twist(wheels_cm_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, 2) left/right wheel speeds, cm/s -> forward speed (R,), m/s, and turn rate (R,), rad/s."""
    left = wheels_cm_s[:, 0] * M_PER_CM
    right = wheels_cm_s[:, 1] * M_PER_CM
    return (left + right) * 0.5, (right - left) / AXLE_M


def command(controls: Sequence[object], heading_rad: np.ndarray, wheels_cm_s: np.ndarray) -> None:
    """Hand every control body (or its handle, ``sim_server.bodies.handles``) the velocity its
    robot's wheels ask for over the next tick.

    A velocity is constant over a tick while the robot turns, so it points along the heading
    half a tick ahead: the chord of the arc that the wheels drive, so that turning robots stay
    on their circle instead of drifting outward.
    """
    forward, turn = body_twist(wheels_cm_s)
    # float32 trigonometry (vectorised, unlike float64's here) loses nothing: Box2D keeps
    # velocities in float32
    chord = (heading_rad + turn * (TICK_S / 2.0)).astype(np.float32)
    set_velocities(controls, forward * np.cos(chord), forward * np.sin(chord), turn)


def stop(control: Box2D.b2Body) -> None:
    """Lock a robot's wheels: its control body stands still, so the traction joint brakes it."""
    control.linearVelocity = (0.0, 0.0)
    control.angularVelocity = 0.0
