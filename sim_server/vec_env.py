"""E independent environments stepped together: Act in, Step out (protocol/messages.py).

Each environment has its own ``b2World`` (a fresh one per episode), so environments never
touch each other and a log of Acts re-simulates bit for bit. Everything that is not a Box2D
call is vectorised across all robots of all environments: wheel speeds, drive commands,
sensing, observations and rewards. Per tick the Python work per robot is a handful of Box2D
calls (hand its control body a velocity, read its pose: ``sim_server.bodies``) and per
environment one ``b2World.Step``.

Status of environment e in the Step that ``apply`` returns:
- named in ``act.resets``: a new episode, FIRST (initial state, reward 0, tick 0; its
  obstacles and walls are listed in this Step only);
- FIRST or RUNNING before: its rows of ``act.actions`` are applied, it is stepped one tick,
  and it is RUNNING, or DONE when it succeeded or reached the time limit;
- DONE or IDLE before: IDLE (no rows).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import compress

import Box2D
import numpy as np

from protocol.messages import OBS_SIZE, Act, EnvStatus, Step
from protocol.world import EpisodeSpec, WorldSettings
from sim_server import drive
from sim_server.bodies import PoseReader, handles
from sim_server.geometry import wrap_angle
from sim_server.layout import Layout, make_layout
from sim_server.observe import observe
from sim_server.reward import direction_term, reached_goal, tick_reward
from sim_server.sensing import ProximitySensors, scene_of, sensor_model
from sim_server.world import EpisodeWorld, build_world, step_worlds

IDLE, FIRST, RUNNING, DONE = (int(s) for s in (EnvStatus.IDLE, EnvStatus.FIRST,
                                                 EnvStatus.RUNNING, EnvStatus.DONE))
_LIVE = np.isin(np.arange(max(EnvStatus) + 1), [FIRST, RUNNING])
"""Indexed by status: whether an env in that status is stepped by the next Act."""
_NO_DISCS = np.zeros((0, 3), dtype=np.float32)
_NO_BOXES = np.zeros((0, 5), dtype=np.float32)


class BadAct(ValueError):
    """An Act this VecEnv cannot apply; ``code`` is the protocol's ERROR_CODES entry for it.
    The VecEnv is left as it was, so the caller may answer with an Error and go on."""

    def __init__(self, code: str, detail: str) -> None:
        super().__init__(detail)
        self.code = code


@dataclass(eq=False)
class _Rows:
    """The robot rows of the current Step: which environments have rows, in env order, and the
    per-robot state that persists between ticks (wheel speeds, alive, failure ticks)."""

    envs: np.ndarray  # (L,) environments with rows
    robots: np.ndarray  # (E,) int32 robots of each environment, 0 for those without rows
    unstepped_status: np.ndarray  # (E,) uint8 FIRST for envs with rows, IDLE for the others
    robot_env: np.ndarray  # (R,) environment of each row
    robot_index: np.ndarray  # (R,) index of the robot inside its environment
    robot_goal: np.ndarray  # (R, 2) float64 goal of each row's environment, m
    wheels: np.ndarray  # (R, 2) float64 wheel speeds, cm/s
    alive: np.ndarray  # (R,) bool
    fail_tick: np.ndarray  # (R,) int64
    worlds: list[Box2D.b2World]  # (L,)
    moving: PoseReader  # poses of every robot (row order), then every cylinder: (R + L, 3)
    controls: list[object]  # (R,) handles of the drive control bodies
    heading: np.ndarray  # (R,) float64 last read robot headings, rad


class VecEnv:
    """``n_envs`` environments of one world; see the module docstring for the turns.

    Per-env state is kept for all envs, zero for idle ones, so that the Step's per-env arrays
    are plain copies; per-robot state is kept for the rows of the last Step only.
    """

    def __init__(self, n_envs: int, settings: WorldSettings) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be at least 1, got {n_envs}")
        self.n_envs = n_envs
        self.settings = settings
        self._sensors = ProximitySensors(sensor_model(settings))
        self.initial()

    def initial(self) -> Step:
        """Drop every episode; the Step that opens a conversation: seq 0, every env IDLE."""
        self._seq = 0
        self._episodes: list[EpisodeWorld | None] = [None] * self.n_envs
        self._status = np.full(self.n_envs, IDLE, dtype=np.uint8)
        self._tick = np.zeros(self.n_envs, dtype=np.int32)
        self._goal = np.zeros((self.n_envs, 2))
        self._cylinder = np.zeros((self.n_envs, 3))
        self._rows = self._layout_rows({}, None)
        no = np.zeros(self.n_envs, dtype=bool)
        return self._message(np.zeros((0, 3)), np.zeros((0, OBS_SIZE), np.float32),
                             np.zeros(0), no, no, {})

    def episode(self, env: int) -> EpisodeWorld | None:
        """The Box2D world of ``env``'s current episode (for tests and tools), None when idle."""
        return self._episodes[env]

    def apply(self, act: Act) -> Step:
        """Apply the learner's answer to the last Step; returns the next Step (seq + 1)."""
        layouts = self._check(act)
        rows = self._rows
        stepping = _LIVE[self._status]
        if layouts:
            stepping[list(layouts)] = False
        if len(rows.robot_env):
            self._drive(rows, act.actions, stepping)
        step_worlds(compress(rows.worlds, stepping[rows.envs].tolist()))
        self._tick += stepping

        ended = (~stepping & (self._status != IDLE)).nonzero()[0].tolist()
        for env in ended:
            self._episodes[env] = None
        if ended:
            self._tick[ended] = 0
            self._goal[ended] = 0.0
            self._cylinder[ended] = 0.0
        for env, layout in layouts.items():
            self._episodes[env] = build_world(layout)
            self._goal[env] = layout.goal_xy
        if ended or layouts:
            self._rows = self._layout_rows(layouts, rows)
        self._seq = act.seq + 1
        return self._observe(stepping, layouts)

    # --- one tick ---------------------------------------------------------------------------

    def _check(self, act: Act) -> dict[int, Layout]:
        """The layouts of the episodes ``act`` starts; BadAct if it cannot be applied."""
        if act.seq != self._seq:
            raise BadAct("out_of_turn", f"Act.seq is {act.seq}, the last Step's seq is {self._seq}")
        actions, rows = act.actions, len(self._rows.robot_env)
        if not isinstance(actions, np.ndarray) or actions.shape != (rows, 2):
            shape = getattr(actions, "shape", type(actions).__name__)
            raise BadAct("bad_field", f"Act.actions must have shape ({rows}, 2), got {shape}")
        if actions.dtype.kind != "f" or not np.isfinite(actions).all():
            raise BadAct("bad_field", f"Act.actions must be finite floats, got {actions.dtype}")
        layouts: dict[int, Layout] = {}
        for spec in act.resets:
            if not isinstance(spec, EpisodeSpec) or not 0 <= spec.env < self.n_envs:
                raise BadAct("bad_field", f"Act.resets names env {getattr(spec, 'env', spec)!r}, "
                                          f"this simulator has envs 0..{self.n_envs - 1}")
            if spec.env in layouts:
                raise BadAct("bad_field", f"Act.resets names env {spec.env} twice")
            try:
                layouts[spec.env] = make_layout(spec, self.settings)
            except ValueError as err:
                raise BadAct("bad_field", f"Act.resets env {spec.env}: {err}") from None
        return layouts

    def _drive(self, rows: _Rows, actions: np.ndarray, stepping: np.ndarray) -> None:
        """New wheel speeds, failures due this tick, and the drive commands they give. Rows of
        envs that are not stepped get commands too; their worlds are about to be dropped."""
        drive.change_wheels(rows.wheels, actions, rows.alive)
        due = rows.fail_tick == self._tick[rows.robot_env]
        for row in due.nonzero()[0].tolist():
            env = int(rows.robot_env[row])
            if stepping[env] and rows.alive[row]:
                self._episodes[env].fail(int(rows.robot_index[row]))
                rows.alive[row] = False
                rows.wheels[row] = 0.0
        drive.command(rows.controls, rows.heading, rows.wheels)

    def _observe(self, stepping: np.ndarray, layouts: dict[int, Layout]) -> Step:
        """Read the worlds of every env with rows; sense, observe, score, decide the ends."""
        rows = self._rows
        poses = rows.moving.read()
        poses[:, 2] = wrap_angle(poses[:, 2])
        robot_pose = poses[: len(rows.robot_env)]
        rows.heading = robot_pose[:, 2]
        before = self._cylinder[:, :2].copy()
        self._cylinder[rows.envs] = poses[len(rows.robot_env) :]
        cylinder = self._cylinder[:, :2]
        proximity = self._sensors.read(robot_pose, poses[:, :2])
        obs = observe(robot_pose, rows.wheels, cylinder[rows.robot_env], rows.robot_goal,
                      proximity)

        direction = direction_term(before, cylinder, self._goal)
        reward = tick_reward(direction, rows.robot_env, proximity, self.settings)
        reward *= stepping[rows.robot_env]  # FIRST rows: 0
        success = reached_goal(cylinder, self._goal, self.settings) & stepping
        truncated = (self._tick >= self.settings.max_ticks) & stepping & ~success
        self._status = np.where(stepping, np.uint8(RUNNING), rows.unstepped_status)
        self._status[success | truncated] = DONE
        return self._message(robot_pose, obs, reward, success, truncated, layouts)

    # --- bookkeeping ------------------------------------------------------------------------

    def _message(self, robot_pose: np.ndarray, obs: np.ndarray, reward: np.ndarray,
                 success: np.ndarray, truncated: np.ndarray, layouts: dict[int, Layout]) -> Step:
        """The Step of the current state; per-env values are 0 for idle environments."""
        listed = [self._episodes[env] for env in sorted(layouts)]
        obstacle_counts = np.zeros(self.n_envs, dtype=np.int32)
        wall_counts = np.zeros(self.n_envs, dtype=np.int32)
        if listed:
            obstacle_counts[sorted(layouts)] = [len(w.layout.discs) for w in listed]
            wall_counts[sorted(layouts)] = [len(w.walls) for w in listed]
        return Step(
            seq=self._seq,
            status=self._status.copy(),
            robots=self._rows.robots.copy(),
            tick=self._tick.copy(),
            terminated=success.copy(),
            truncated=truncated,
            success=success,
            goal=self._goal.astype(np.float32),
            cylinder=self._cylinder.astype(np.float32),
            obs=obs,
            reward=reward.astype(np.float32),
            alive=self._rows.alive.copy(),
            robot_pose=robot_pose.astype(np.float32),
            obstacle_counts=obstacle_counts,
            obstacles=np.concatenate([w.layout.discs for w in listed], dtype=np.float32)
            if listed else _NO_DISCS,
            wall_counts=wall_counts,
            walls=np.concatenate([w.walls for w in listed], dtype=np.float32)
            if listed else _NO_BOXES,
        )

    def _layout_rows(self, new: dict[int, Layout], old: _Rows | None) -> _Rows:
        """Rows for every env that has an episode: the kept state of running ones, fresh state
        for ``new`` ones. Called only when the set of rows changes (episodes start or end)."""
        envs = np.array([e for e, ep in enumerate(self._episodes) if ep is not None], np.intp)
        worlds = [self._episodes[e] for e in envs.tolist()]
        robots = np.zeros(self.n_envs, dtype=np.int32)
        robots[envs] = [len(w.robots) for w in worlds]
        robot_env = np.repeat(np.arange(self.n_envs), robots)
        starts = _starts(robots)
        robot_index = np.arange(starts[-1]) - starts[robot_env]
        wheels, alive, fail_tick = [np.zeros((0, 2))], [np.zeros(0, bool)], [np.zeros(0, np.int64)]
        for env, world in zip(envs.tolist(), worlds, strict=True):
            if env in new or old is None:
                wheels.append(np.zeros((len(world.robots), 2)))
                alive.append(np.ones(len(world.robots), dtype=bool))
                fail_tick.append(world.layout.fail_tick)
            else:
                kept = slice(*_starts(old.robots)[env : env + 2])
                wheels.append(old.wheels[kept])
                alive.append(old.alive[kept])
                fail_tick.append(old.fail_tick[kept])
        self._sensors.configure(scene_of(worlds))
        return _Rows(
            envs=envs, robots=robots,
            unstepped_status=np.where(robots > 0, FIRST, IDLE).astype(np.uint8),
            robot_env=robot_env, robot_index=robot_index, robot_goal=self._goal[robot_env],
            wheels=np.concatenate(wheels), alive=np.concatenate(alive),
            fail_tick=np.concatenate(fail_tick), worlds=[w.world for w in worlds],
            moving=PoseReader([robot for w in worlds for robot in w.robots] + [w.cylinder for w in worlds]),
            controls=handles([control for w in worlds for control in w.controls]),
            heading=np.zeros(starts[-1]),
        )


def _starts(robots: np.ndarray) -> np.ndarray:
    """(E + 1,) first row of each environment, and the row count at the end."""
    return np.concatenate([[0], np.cumsum(robots)]).astype(np.intp)
