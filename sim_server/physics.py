"""Every physical constant of the simulated world, with its unit, in one place (docs/task.md,
The world and Robots).

Values that docs/task.md states are cited as such. The paper gives no friction or traction figures,
so the calibration constants below are chosen here, and the calibration bars that they
must meet are tests (tests/test_sim_drive.py): 4 attached robots move the cylinder at >= 90 % of
their wheel speed, 2 robots at >= 50 %, one robot alone far slower, and a cylinder left alone
stops within about 0.5 s.

The calibration model, and why it meets those bars: each robot pushes with at most
``ROBOT_TRACTION_FORCE_N`` (F_t); the cylinder resists with Coulomb ground friction
``CYLINDER_FRICTION_FORCE_N`` (F_c) plus a viscous drag m·c·v (c = ``CYLINDER_DRAG_PER_S``).
N aligned robots therefore carry it at the steady speed

    v(N) = min(wheel speed, (N·F_t − F_c) / (m·c))

which with F_t = 15 N, F_c = 12 N, m = 100 kg, c = 3 /s gives 1 robot 1 cm/s (10 % of the
10 cm/s wheel speed), 2 robots 6 cm/s (60 %), 3 or more the full 10 cm/s. Coulomb friction
alone would make the speed a step function of N (a group either overcomes the friction and
moves at full speed or does not move); the drag term grades it, so that how many robots push
together, and how well they are aligned, shows in the cylinder's speed. A cylinder coasting at
10 cm/s decelerates at F_c/m + c·v and stops in (1/c)·ln(1 + c·m·v/F_c) ≈ 0.42 s.

A robot's ground friction is its drive (``sim_server.drive``): the traction joint holds it to
its commanded velocity, so a robot whose wheels have stopped, a failed one, is braked by up to
the same traction force.
"""

from __future__ import annotations

import math

from protocol.world import (  # noqa: F401 (re-exported)
    ATTACH_RADIUS_M,
    CYLINDER_RADIUS_M,
    MAX_ATTACHED_ROBOTS,
    ROBOT_RADIUS_M,
    WHEEL_SPEED_MAX_CM_S,
)

# --- time -------------------------------------------------------------------------------------
TICK_S = 0.1
"""Control tick, s: 10 ticks per simulated second, as ARGoS (docs/task.md, The world)."""
PHYSICS_SUBSTEPS = 1
"""Box2D steps per control tick. One suffices: bodies move at most 1 cm per tick, and the drive
and friction joints are velocity constraints, exact at any step length (measured: the same
cylinder speeds and joint errors below 1e-7 m with 1, 2 or 4 sub-steps)."""
VELOCITY_ITERATIONS = 8
"""Box2D velocity solver iterations per step (the Box2D manual's recommended value)."""
POSITION_ITERATIONS = 3
"""Box2D position solver iterations per step (the Box2D manual's recommended value)."""

# --- arena ------------------------------------------------------------------------------------
ARENA_HALF_LENGTH_M = 10.0
"""Half the arena's extent along x, m: the arena is 20 m x 10 m centred at the origin
(docs/task.md, The world)."""
ARENA_HALF_WIDTH_M = 5.0
"""Half the arena's extent along y, m."""
WALL_THICKNESS_M = 0.1
"""Thickness of the four border walls, m, which lie inside the 20 m x 10 m border (docs/task.md, The world).
Inside the border is what the start region implies: its margin 0.885 m = wall 0.1 + attachment
0.6 + robot 0.085 + 0.1 clearance."""

# --- the carried cylinder ---------------------------------------------------------------------
CYLINDER_MASS_KG = 100.0
"""Mass of the object to carry, kg (docs/task.md, The world)."""
CYLINDER_FRICTION_FORCE_N = 12.0
"""Calibration: Coulomb ground friction of the cylinder, N (μ ≈ 0.012 under 100 kg). Less than
one robot's traction plus drag margin would let one robot carry it near full speed; more than
two robots' traction would stop a pair (see the module docstring)."""
CYLINDER_FRICTION_TORQUE_N_M = 2.0 / 3.0 * CYLINDER_RADIUS_M * CYLINDER_FRICTION_FORCE_N
"""Calibration: Coulomb ground friction torque of the cylinder, N·m: that of a disc pressing
uniformly on the floor, (2/3)·radius·force."""
CYLINDER_DRAG_PER_S = 3.0
"""Calibration: viscous ground drag of the cylinder, 1/s (Box2D linear and angular damping): a
drag force of mass·3/s·speed, which grades the cylinder's speed with the number of pushers."""

# --- the robots (foot-bots) -------------------------------------------------------------------
# ROBOT_RADIUS_M: the foot-bot body radius, m, is in protocol.world with MAX_ATTACHED_ROBOTS,
# the most robots that fit around the cylinder: the learner's config refuses more.
ROBOT_MASS_KG = 1.6
"""Foot-bot mass, kg (docs/task.md, Robots)."""
AXLE_M = 0.14
"""Distance between the two wheels, m (docs/task.md, Robots)."""
# WHEEL_SPEED_MAX_CM_S: each wheel speed is clamped to ± this, cm/s (docs/task.md, Robots); protocol.world
# holds it, as the learner checks observed wheel speeds against it.
ROBOT_TRACTION_FORCE_N = 15.0
"""Calibration: the most force the wheels can exert on the floor, N: ARGoS's 2-D foot-bot model
drives its control body with this maximum force (FOOTBOT_MAX_FORCE = 15 N)."""
ROBOT_TRACTION_TORQUE_N_M = ROBOT_TRACTION_FORCE_N * AXLE_M / 2.0
"""Calibration: the most torque the wheels can exert about the robot's axis, N·m: the traction
force shared by two wheels half an axle from the centre, F_t·axle/2 = 1.05 N·m. Turning an
attached robot only has to overcome its own inertia (its base turns freely on the gripper), so
this bound is never reached in practice."""
# ATTACH_RADIUS_M: the attached robots' distance from the cylinder centre, m (docs/task.md, Robots), is in
# protocol.world: the learner checks it.
CONTACT_FRICTION = 0.2
"""Coulomb friction between two touching bodies (cylinder, robots, walls, obstacles), unitless:
Box2D's default. It only matters when bodies rub against each other or against obstacles."""



def disc_density(mass_kg: float, radius_m: float) -> float:
    """Box2D area density, kg/m², that gives a disc of this radius this mass."""
    return mass_kg / (math.pi * radius_m**2)
