"""The 24 proximity sensors of every robot of every environment, in one numpy pass (docs/task.md, Robots).

Sensing dominates the simulator's cost (docs/performance.md, Probes behind the design): Box2D ray
casts through Python callbacks cost 1-2.5 µs a ray. Instead the rays of all robots of all environments are
intersected at once, in numpy, with per-environment shape tables:

- the border walls, as the inside of one rectangle (every robot is inside the arena, so a ray
  leaves through one of its four inner faces: two divisions per ray);
- discs: the carried cylinder, the other robots (a robot's own disc is left out), the static
  obstacles — ray-circle intersections;
- boxes (the gate's walls): ray-box slab intersections in each box's own frame.

A ray starts on the robot's body surface and is ``range_m`` long. Like Box2D's own ray casts,
a shape only counts where the ray enters it (a ray starting inside a shape does not see it),
so the result matches ``b2World.RayCast`` on the same scene (tests/test_sim_sensing.py).

Readings: 0 when nothing is hit within range, else ``exp(-d / decay_m)`` for the distance d
from the body surface: 1 when touching, fading toward 0. The paper gives no decay constant;
``PAPER_DECAY_M`` = 0.5 m puts the reading at the 2 m range edge at e^-4 ≈ 0.018, so the step
to 0 past the range is small and the reading still tells 0.1 m from 0.3 m clearly
(0.82 vs 0.55). The ``proximity: original`` variant: 1 m range, reading exp(-d) (d in m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.world import WorldSettings
from sim_server.physics import (
    ARENA_HALF_LENGTH_M,
    ARENA_HALF_WIDTH_M,
    CYLINDER_RADIUS_M,
    ROBOT_RADIUS_M,
    WALL_THICKNESS_M,
)
from sim_server.world import EpisodeWorld

SENSOR_COUNT = 24
"""Proximity rays per robot, evenly spaced; sensor 0 straight ahead, counter-clockwise."""
SENSOR_ANGLES_RAD = 2.0 * math.pi * np.arange(SENSOR_COUNT) / SENSOR_COUNT
"""Direction of each ray in the robot's frame, rad."""
PAPER_RANGE_M = 2.0
"""Ray length from the body surface, m (docs/task.md, Robots)."""
PAPER_DECAY_M = 0.5
"""Distance over which a reading falls by a factor e, m (chosen; see the module docstring)."""
ORIGINAL_RANGE_M = 1.0
"""Ray length of the ``proximity: original`` variant, m (docs/task.md, Robots)."""
ORIGINAL_DECAY_M = 1.0
"""Decay length of the ``proximity: original`` variant: reading exp(-d), d in m (docs/task.md, Robots)."""

_ARENA_INNER_X_M = ARENA_HALF_LENGTH_M - WALL_THICKNESS_M
_ARENA_INNER_Y_M = ARENA_HALF_WIDTH_M - WALL_THICKNESS_M
_COS_COLUMN = np.cos(SENSOR_ANGLES_RAD)[:, None]
_SIN_COLUMN = np.sin(SENSOR_ANGLES_RAD)[:, None]
_COS32, _SIN32 = _COS_COLUMN.astype(np.float32), _SIN_COLUMN.astype(np.float32)
NO_DISC_RADIUS2 = -1.0
"""Squared radius given to a padding slot of the disc table: the ray-circle discriminant is
then negative for every ray, so it is never hit."""
FAR_BOX = (1.0e4, 1.0e4, 0.0, 0.0, 0.0)
"""A box-table padding slot: a point 10 km away, beyond every ray."""


@dataclass(frozen=True)
class SensorModel:
    """How far the rays reach and how readings fade."""

    range_m: float
    decay_m: float

    def readings(self, distance_m: np.ndarray) -> np.ndarray:
        """float32 readings for distances from the body surface (inf or beyond range: 0):
        float32 as observed and sent, and its exp is twice as fast as float64's. A ray that
        starts inside a body it touches (Box2D lets bodies in contact overlap by a few mm) has
        a distance just below 0: it reads 1, touching, never more. Readings are then in
        [0, 1], so multiplying by whether in range is exact, and faster than a masked store."""
        fade = np.exp((distance_m * (-1.0 / self.decay_m)).astype(np.float32))
        np.minimum(fade, 1.0, out=fade)
        return np.multiply(fade, distance_m <= self.range_m, out=fade)


def sensor_model(settings: WorldSettings) -> SensorModel:
    """The sensor model a world's settings select."""
    if settings.proximity == "original":
        return SensorModel(ORIGINAL_RANGE_M, ORIGINAL_DECAY_M)
    return SensorModel(PAPER_RANGE_M, PAPER_DECAY_M)


@dataclass(frozen=True, eq=False)
class Scene:
    """What the sensors of a set of environments know besides where the bodies are now.

    R robots in E environments. Environment e has a disc table of S slots (S is the largest
    count over the environments; unused slots are padding) and a box table of B slots.
    """

    robot_env: np.ndarray
    """(R,) intp: each robot's environment."""
    robot_slot: np.ndarray
    """(R,) intp: the slot of the robot's own disc, which its rays do not see."""
    disc_radius: np.ndarray
    """(E, S) float64: radius of each disc slot, m, negative for padding."""
    disc_xy: np.ndarray
    """(E, S, 2) float64: centre of each static disc, m (moving slots are filled by ``read``)."""
    moving_slot: np.ndarray
    """(R + E,) intp: flat slot (e·S + s) of each moving body, in the order ``read`` gets
    them: every robot (env by env), then every cylinder."""
    boxes: np.ndarray
    """(E, B, 5) float64: cx, cy, half_w, half_h (m), angle (rad), padded with ``FAR_BOX``."""


def scene_of(worlds: list[EpisodeWorld]) -> Scene:
    """The scene of these worlds: in each env's disc table slot 0 is the cylinder, then come
    the robots, then the static discs."""
    robots = np.array([len(w.robots) for w in worlds], dtype=np.intp)
    statics = [w.layout.discs for w in worlds]
    slots = max([1 + n + len(d) for n, d in zip(robots.tolist(), statics, strict=True)], default=1)
    box_slots = max([len(w.layout.boxes) for w in worlds], default=0)
    disc_xy = np.zeros((len(worlds), slots, 2))
    disc_radius = np.full((len(worlds), slots), -1.0)
    boxes = np.tile(np.array(FAR_BOX), (len(worlds), box_slots, 1))
    for env, world in enumerate(worlds):
        n, static = robots[env], slice(1 + robots[env], 1 + robots[env] + len(statics[env]))
        disc_radius[env, 0] = CYLINDER_RADIUS_M
        disc_radius[env, 1 : 1 + n] = ROBOT_RADIUS_M
        disc_xy[env, static] = statics[env][:, :2]
        disc_radius[env, static] = statics[env][:, 2]
        boxes[env, : len(world.layout.boxes)] = world.layout.boxes
    robot_env = np.repeat(np.arange(len(worlds)), robots)
    first_robot = np.concatenate([[0], np.cumsum(robots)])[robot_env]
    robot_slot = np.arange(len(robot_env)) - first_robot + 1
    moving_slot = np.concatenate([robot_env * slots + robot_slot, np.arange(len(worlds)) * slots])
    return Scene(robot_env=robot_env, robot_slot=robot_slot, disc_radius=disc_radius,
                 disc_xy=disc_xy, moving_slot=moving_slot.astype(np.intp), boxes=boxes)


class ProximitySensors:
    """All rays of a fixed scene; ``configure`` when the scene changes, ``read`` every tick.

    Work arrays are laid out ray-major, (ray, shape slot, robot), so that the robot axis is
    the contiguous one: every broadcast then runs numpy's inner loop over all R robots at once
    (with robot-major arrays it runs over 24 rays at a time, measured 3x slower). They are
    allocated by ``configure``, so ``read`` allocates little, and so are full-shape copies of
    the per-ray constants: numpy's loops over a broadcast (stride-0) operand were measured 2-3x
    slower than over contiguous ones, so the per-robot values are spread over the rays once
    (``np.copyto``) and every product after that is between contiguous arrays.
    """

    def __init__(self, model: SensorModel) -> None:
        self.model = model
        self.configure(scene_of([]))

    def configure(self, scene: Scene) -> None:
        """Take a new scene: gather each robot's shape tables once, size the work arrays."""
        robots, slots = len(scene.robot_env), scene.disc_xy.shape[1]
        self._disc_xy = scene.disc_xy.copy()
        self._moving_slot = scene.moving_slot
        others = np.arange(slots - 1)[:, None]  # every slot but the robot's own: (S - 1, R)
        others = others + (others >= scene.robot_slot)
        self._gather = scene.robot_env * slots + others
        radius2 = np.where(scene.disc_radius < 0, NO_DISC_RADIUS2, scene.disc_radius**2)
        discs = (SENSOR_COUNT, slots - 1, robots)
        self._radius2 = _spread(radius2.reshape(-1)[self._gather].astype(np.float32), discs)
        box = np.moveaxis(scene.boxes[scene.robot_env], 1, 0)  # (B, R, 5)
        self._box_centre = box[..., 0:2]
        self._box_half = box[..., 2:4]
        self._box_cos = np.cos(box[..., 4])
        self._box_sin = np.sin(box[..., 4])
        rays = (SENSOR_COUNT, robots)
        self._ray_cos, self._ray_sin = _spread(_COS_COLUMN, rays), _spread(_SIN_COLUMN, rays)
        self._inner_x = np.full(rays, _ARENA_INNER_X_M)
        self._inner_y = np.full(rays, _ARENA_INNER_Y_M)
        self._heading_cos, self._heading_sin = np.empty(rays), np.empty(rays)
        self._ray_x, self._ray_y, self._to_x, self._to_y = (np.empty(rays) for _ in range(4))
        self._disc_cos = _spread(_COS32[..., None], discs)
        self._disc_sin = _spread(_SIN32[..., None], discs)
        self._ahead, self._left, self._along, self._off = (np.empty(discs, np.float32) for _ in range(4))

    def read(self, robot_pose: np.ndarray, moving_xy: np.ndarray) -> np.ndarray:
        """(R, 24) readings for robots at ``robot_pose`` (R, 3), with the moving bodies (in the
        scene's ``moving_slot`` order) at ``moving_xy`` (R + E, 2); sensor 0 straight ahead,
        counter-clockwise."""
        self._disc_xy.reshape(-1, 2)[self._moving_slot] = moving_xy
        x, y = robot_pose[:, 0], robot_pose[:, 1]
        cos, sin = np.cos(robot_pose[:, 2]), np.sin(robot_pose[:, 2])
        with np.errstate(divide="ignore", invalid="ignore"):
            distance = self._border(x, y, cos, sin)  # (24, R)
            np.fmin(distance, self._discs(x, y, cos, sin), out=distance)  # NaN: no disc hit
            if len(self._box_centre):
                np.minimum(distance, self._boxes(x, y, cos, sin), out=distance)
        return self.model.readings(distance.T)

    def _border(self, x, y, cos, sin) -> np.ndarray:
        """Distance along each ray from the body surface to the arena's inner faces: the
        face a ray leaves through is the one its direction's signs point at."""
        cos_h, sin_h, ray_x, ray_y = self._heading_cos, self._heading_sin, self._ray_x, self._ray_y
        to_x, to_y = self._to_x, self._to_y
        np.copyto(cos_h, cos)
        np.copyto(sin_h, sin)
        np.multiply(self._ray_cos, cos_h, out=ray_x)  # (24, R) world-frame directions
        np.multiply(self._ray_sin, sin_h, out=to_x)
        np.subtract(ray_x, to_x, out=ray_x)
        np.multiply(self._ray_cos, sin_h, out=ray_y)
        np.multiply(self._ray_sin, cos_h, out=to_x)
        np.add(ray_y, to_x, out=ray_y)
        np.copysign(self._inner_x, ray_x, out=to_x)
        np.subtract(to_x, x, out=to_x)
        np.divide(to_x, ray_x, out=to_x)
        np.copysign(self._inner_y, ray_y, out=to_y)
        np.subtract(to_y, y, out=to_y)
        np.divide(to_y, ray_y, out=to_y)
        np.minimum(to_x, to_y, out=to_x)
        return np.subtract(to_x, ROBOT_RADIUS_M, out=to_x)

    def _discs(self, x, y, cos, sin) -> np.ndarray:
        """Distance along each ray from the body surface to the first disc it enters.

        In the robot's frame the disc centre is (ahead, left); the ray of sensor angle α runs
        along (cos α, sin α), passing the centre at ``along`` = ahead·cos α + left·sin α, at a
        distance ``off`` = left·cos α - ahead·sin α from it. It enters the circle at
        along - sqrt(r² - off²) from the robot centre, if off < r. This form does not cancel
        (as |w|² - along² would), so it is computed in float32, twice as fast as float64, and
        within 1e-6 m of float64 over the sensor range.
        """
        flat = self._disc_xy.reshape(-1, 2)
        wx = flat[:, 0][self._gather] - x  # (S - 1, R), world frame
        wy = flat[:, 1][self._gather] - y
        ahead, left, along, off = self._ahead, self._left, self._along, self._off  # (24, S - 1, R)
        np.copyto(ahead, (cos * wx + sin * wy).astype(np.float32))
        np.copyto(left, (cos * wy - sin * wx).astype(np.float32))
        np.multiply(self._disc_cos, ahead, out=along)
        np.multiply(self._disc_sin, left, out=off)
        np.add(along, off, out=along)
        np.multiply(self._disc_cos, left, out=off)
        work = np.multiply(self._disc_sin, ahead, out=left)  # left is not needed again
        np.subtract(off, work, out=off)
        np.multiply(off, off, out=work)
        np.subtract(self._radius2, work, out=work)
        np.sqrt(work, out=work)  # NaN where the ray's line misses the circle
        np.subtract(along, work, out=along)  # entry distance from the robot centre, or NaN
        np.subtract(along, ROBOT_RADIUS_M, out=along)  # ... from the body surface
        # A negative distance is a disc behind the ray or one it starts inside: not seen. The
        # square root turns those into NaN too, which fmin skips; it keeps the order of the
        # others, so the nearest hit is the square of the smallest root (a masked copy of
        # the misses to inf was measured 2x slower).
        np.sqrt(along, out=along)
        nearest = np.fmin.reduce(along, axis=1, initial=np.inf)
        return np.multiply(nearest, nearest, out=nearest)

    def _boxes(self, x, y, cos, sin) -> np.ndarray:
        """Distance along each ray from the body surface to the first box it enters (slabs)."""
        dx, dy = x - self._box_centre[..., 0], y - self._box_centre[..., 1]  # (B, R)
        bc, bs = self._box_cos, self._box_sin
        local_x, local_y = bc * dx + bs * dy, bc * dy - bs * dx  # robot centre in box frame
        rel_cos, rel_sin = cos * bc + sin * bs, sin * bc - cos * bs  # heading in box frame
        ray_x = _COS_COLUMN[..., None] * rel_cos - _SIN_COLUMN[..., None] * rel_sin  # (24, B, R)
        ray_y = _COS_COLUMN[..., None] * rel_sin + _SIN_COLUMN[..., None] * rel_cos
        near_x, far_x = _slab(local_x + ROBOT_RADIUS_M * ray_x, ray_x, self._box_half[..., 0])
        near_y, far_y = _slab(local_y + ROBOT_RADIUS_M * ray_y, ray_y, self._box_half[..., 1])
        near = np.maximum(near_x, near_y)
        hit = (near >= 0.0) & (near <= np.minimum(far_x, far_y))
        return np.where(hit, near, np.inf).min(axis=1)


def _spread(values: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """A contiguous array of ``shape`` holding ``values`` broadcast to it."""
    return np.ascontiguousarray(np.broadcast_to(values, shape))


def _slab(start: np.ndarray, ray: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameters where it enters and leaves the slab -half <= coordinate <= half."""
    low = (-half - start) / ray
    high = (half - start) / ray
    return np.minimum(low, high), np.maximum(low, high)
