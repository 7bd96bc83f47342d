"""What a Step means, checked before the learner acts on it (docs/protocol.md, "What a Step
must mean").

The codec checks a Step's shape: keys, dtypes, lengths, finite floats. A buggy or foreign
simulator can still send a well-formed Step that no world produces: an episode the learner never
started, a tick going backwards, an episode running past ``max_ticks``, a success with the
cylinder far from the goal, an angle of 270 (degrees). Stored, such transitions poison the
replay memory for the rest of the run. Each rule below is one function over what the learner
knows (the episodes it started, the ticks it saw, the world settings it sent) and the Step
itself; it returns None, or a detail naming the field.
The first rule broken refuses the whole Step with an ``ImplausibleStep``: a typed ``Error``
(``bad_episode`` or ``bad_value``), counted by rule, with nothing of the Step stored. A Step
that passes comes back with its angles in one form (learner.angles). ``check_every_rule`` gives
every rule's verdict instead, for `tether conformance`, which reports each rule a simulator
breaks: one table, so the kit and the learner cannot disagree.

The Step handling is a hot path, so every rule is a few numpy operations over the whole batch;
Python runs per env or per row only to name what a broken rule found.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from learner.angles import OBS_ANGLES, PI_F32, TWO_PI_F32, signed_step
from protocol.codec import ProtocolError
from protocol.messages import EnvStatus, Step
from protocol.world import ATTACH_RADIUS_M, WHEEL_SPEED_MAX_CM_S, EpisodeSpec, WorldSettings

ATTACH_TOLERANCE_M = 0.05
"""How far a live robot may be from the attachment circle, m. The gripper is a Box2D revolute
joint: measured 0.11 mm at most over 24 episodes of pushing against discs, gate and walls."""
GEOMETRY_TOLERANCE_M = 1e-3
"""How far an observed distance may be from the one the Step's poses give, m. Both come from one
float64 state rounded to float32: measured 2e-6 m at most."""
SUCCESS_TOLERANCE_M = 1e-4
"""Slack around the success radius for the float32 rounding of the cylinder → goal distance, m."""
GOAL_TOLERANCE_M = 1e-3
"""How far a goal may stray from the one sent on FIRST before it counts as moved, m."""
NEW = -1
"""``EnvTrack.tick`` of an env whose episode the learner has just started: FIRST is due."""

_DISTANCE_COLUMNS = (0, "robot → goal"), (4, "robot → cylinder centre"), (6, "cylinder → goal")
_DISTANCE_INDEX = [0, 4, 6]
_MASKS = np.array([[status in group for status in EnvStatus] for group in (
    (EnvStatus.FIRST, EnvStatus.RUNNING, EnvStatus.DONE),  # live: the env has an episode
    (EnvStatus.FIRST,),
    (EnvStatus.RUNNING, EnvStatus.DONE),  # stepped one tick since the last Step
    (EnvStatus.DONE,),
)])
"""``_MASKS[:, step.status]``: the live, first, stepped and done masks in one look-up."""
_ENVS = np.arange(2**16)
_ANGLE_FIELDS = (lambda step: ("obs[:, 1:6:4]", step.obs[:, OBS_ANGLES]),
                 lambda step: ("robot_pose[:, 2]", step.robot_pose[:, 2]),
                 lambda step: ("cylinder[:, 2]", step.cylinder[:, 2]))
"""Where a Step's angles are, in the order of ``Seen.angle_max``: (name in a detail, values)."""
_FIRST_BYTE, _DONE_BYTE = bytes([EnvStatus.FIRST]), bytes([EnvStatus.DONE])


class ImplausibleStep(ProtocolError):
    """A well-formed Step that breaks rule ``rule`` (counted as ``step_checks.<rule>``)."""

    def __init__(self, rule: str, code: str, detail: str, seq: int) -> None:
        super().__init__(code, f"{detail} [{rule}]", seq)
        self.rule = rule


@dataclass
class EnvTrack:
    """What the learner saw of one simulator's envs: which run an episode it started, with how
    many robots, the last accepted tick of each, its goal, its dead robots, and how many its
    spec lets die."""

    robots: np.ndarray  # int32 (E,) robots of the episode the learner started; 0: none runs
    running: np.ndarray  # bool (E,) an episode the learner started runs (robots > 0)
    tick: np.ndarray  # int64 (E,) last accepted tick; NEW right after a reset
    goal: np.ndarray  # float32 (E, 2) the goal sent on FIRST, m
    dead: np.ndarray  # int64 (E,) robots reported dead on the last accepted Step
    most_dead: np.ndarray  # int64 (E,) floor(failure_max_fraction * robots) of the episode
    resets_due: int = 0
    """Envs whose FIRST is due (tick NEW)."""
    last_goal: bytes = b""
    """The goal array of the last accepted Step, as sent: an unchanged one needs no check."""

    @classmethod
    def of(cls, n_envs: int) -> EnvTrack:
        zeros = np.zeros(n_envs, np.int64)
        return cls(np.zeros(n_envs, np.int32), np.zeros(n_envs, bool), zeros.copy(),
                   np.zeros((n_envs, 2), np.float32), zeros.copy(), zeros.copy())

    def started(self, spec: EpisodeSpec) -> None:
        """The learner handed out ``spec``: its env's next Step must be its FIRST."""
        self.resets_due += self.tick[spec.env] != NEW
        self.tick[spec.env] = NEW
        self.robots[spec.env] = spec.robots
        self.running[spec.env] = True
        # the simulator's own bound (sim_server.layout.draw_failures): 0.29 * 100 means 29
        self.most_dead[spec.env] = math.floor(spec.failure_max_fraction * spec.robots + 1e-9)


class Seen(NamedTuple):
    """One Step with what the rules share: status masks, each row's env, the track, the world."""

    step: Step
    track: EnvTrack
    world: WorldSettings
    live: np.ndarray  # (E,) env has an episode on this Step
    first: np.ndarray  # (E,) FIRST
    stepped: np.ndarray  # (E,) RUNNING or DONE: stepped one tick since the last Step
    done: np.ndarray  # (E,) DONE
    status: bytes  # step.status as sent
    env_of_row: np.ndarray  # (R,) env of each robot row
    dead: np.ndarray | None  # (E,) robots reported dead in each env; None: all alive
    obs_lo: list[float]  # (31,) smallest value of each observation column ([] with no rows)
    obs_hi: list[float]  # (31,) largest value of each observation column
    quiet: bool  # no terminated, truncated or success flag, and no obstacle or wall listed
    angle_max: tuple[float, float, float]  # largest |angle| in obs 1 and 5, headings, cylinders


def _first(bad: np.ndarray) -> int:
    return int(np.flatnonzero(bad)[0])


def _name(status: int) -> str:
    return EnvStatus(status).name


def _zero(*arrays: np.ndarray) -> bool:
    """Every byte of these arrays is 0 (bytes methods: a numpy reduction costs 10x more here)."""
    data = b"".join(a.tobytes() for a in arrays)
    return data.count(0) == len(data)


# --- the rules: each returns None, or what is wrong. Each first tries the cheap test that
# --- clears a Step of a running episode, then looks closer.


def status_transition(s: Seen) -> str | None:
    """An env has rows exactly while an episode the learner started runs there (from its reset
    to its DONE), and is FIRST exactly on the first Step after that reset."""
    track = s.track
    if not track.resets_due and _FIRST_BYTE not in s.status and s.live.tobytes() == track.running.tobytes():
        return None
    new = track.tick == NEW
    bad = (s.live != track.running) | (s.live & (s.first != new))
    if not bad.any():
        return None
    env = _first(bad)
    status = _name(s.step.status[env])
    if not track.running[env]:
        return (f"step.status[{env}]: {status} where the learner runs no episode (none started, "
                f"or it ended with DONE and no reset since)")
    if new[env]:
        return f"step.status[{env}]: {status} where the reset episode's FIRST is due"
    if s.first[env]:
        return (f"step.status[{env}]: FIRST mid-episode (last tick {track.tick[env]}) without "
                f"a reset from the learner")
    return f"step.status[{env}]: IDLE mid-episode (last tick {track.tick[env]}), without a DONE"


def robot_count(s: Seen) -> str | None:
    """Each env's robots are those of the episode the learner started there."""
    if s.step.robots.tobytes() == s.track.robots.tobytes():
        return None
    env = _first(s.step.robots != s.track.robots)
    return (f"step.robots[{env}]: the learner started this episode with {s.track.robots[env]} "
            f"robots, got {s.step.robots[env]}")


def tick_sequence(s: Seen) -> str | None:
    """Tick 0 on FIRST, then one more per Step: no tick goes back, none is skipped."""
    bad = s.live & (s.step.tick != s.track.tick + 1)
    if not bad.any():
        return None
    env = _first(bad)
    return f"step.tick[{env}]: expected {s.track.tick[env] + 1}, got {s.step.tick[env]}"


def max_ticks(s: Seen) -> str | None:
    """The simulator ends the episode (DONE) at tick ``max_ticks``, and truncates it there and
    only there. (No tick comes past it: the Step at ``max_ticks`` is DONE, and tick_sequence
    has made each tick the last one + 1.)"""
    tick, limit = s.step.tick, s.world.max_ticks
    if s.quiet and max(tick.tolist(), default=0) < limit:
        return None
    bad = s.live & ((~s.done & (tick == limit)) | (s.step.truncated & (tick != limit)))
    if not bad.any():
        return None
    env = _first(bad)
    if s.step.truncated[env] and tick[env] != limit:
        return f"step.truncated[{env}]: at tick {tick[env]}, before world.max_ticks {limit}"
    return (f"step.tick[{env}]: {_name(s.step.status[env])} at tick {tick[env]}; the episode ends "
            f"(DONE) at world.max_ticks {limit}")


def outcome_flags(s: Seen) -> str | None:
    """terminated, truncated and success only on DONE; DONE is exactly one of terminated and
    truncated; terminated is success (the one terminal state of protocol version 1)."""
    step = s.step
    if s.quiet and _DONE_BYTE not in s.status:
        return None
    bad = (((step.terminated | step.truncated | step.success) & ~s.done)
           | (s.done & (step.terminated == step.truncated)) | (step.terminated != step.success))
    if not bad.any():
        return None
    env = _first(bad)
    flags = {name: bool(getattr(step, name)[env]) for name in ("terminated", "truncated", "success")}
    return f"step.status[{env}]: {_name(step.status[env])} with {flags}"


def layout_on_first_only(s: Seen) -> str | None:
    """Obstacles and walls are listed on FIRST only; every other Step's counts are 0."""
    if s.quiet:
        return None
    bad = ((s.step.obstacle_counts != 0) | (s.step.wall_counts != 0)) & ~s.first
    if not bad.any():
        return None
    env = _first(bad)
    return (f"step.obstacle_counts[{env}]: {s.step.obstacle_counts[env]} obstacles and "
            f"{s.step.wall_counts[env]} walls on a {_name(s.step.status[env])} Step (FIRST only)")


def first_reward(s: Seen) -> str | None:
    """FIRST is the initial state: no tick has been stepped, so no reward earned (every row 0)."""
    if _FIRST_BYTE not in s.status:
        return None
    bad = s.first[s.env_of_row] & (s.step.reward != 0.0)
    if not bad.any():
        return None
    row = _first(bad)
    return (f"step.reward[{row}]: {s.step.reward[row]:.4g} on FIRST (env {s.env_of_row[row]}), "
            f"which has no tick to reward: FIRST's reward is 0")


def angles(s: Seen) -> str | None:
    """Every angle (obs 1 and 5, the robots' headings, the cylinders' angles) within ±2π:
    signed (-π, π] and unsigned [0, 2π) radians are both taken (learner.angles); beyond is
    most likely degrees."""
    if max(s.angle_max) <= TWO_PI_F32:
        return None
    name, values = _ANGLE_FIELDS[int(np.argmax(s.angle_max))](s.step)
    worst = float(values.flat[np.abs(values).argmax()])
    return (f"step.{name}: angle {worst:.4g} is beyond ±2π, so not radians (degrees?); angles are "
            f"rad, signed in (-π, π] or unsigned in [0, 2π)")


def proximity(s: Seen) -> str | None:
    """Proximity readings (obs 7 … 30) in [0, 1]."""
    if not s.obs_lo or (min(s.obs_lo[7:]) >= 0.0 and max(s.obs_hi[7:]) <= 1.0):
        return None
    readings = s.step.obs[:, 7:]
    row, col = np.unravel_index(np.abs(readings - 0.5).argmax(), readings.shape)
    return f"step.obs[{row}, {col + 7}]: proximity reading {readings[row, col]:.4g} is outside [0, 1]"


def distances(s: Seen) -> str | None:
    """Distances (obs 0, 4 and 6) are not negative."""
    for col, what in _DISTANCE_COLUMNS:
        if s.obs_lo and s.obs_lo[col] < 0.0:
            row = int(s.step.obs[:, col].argmin())
            return f"step.obs[{row}, {col}]: distance {what} {s.step.obs[row, col]:.4g} m is negative"
    return None


def wheel_speeds(s: Seen) -> str | None:
    """Observed wheel speeds (obs 2, 3) within the wheels' limit."""
    if not s.obs_lo or (min(s.obs_lo[2:4]) >= -WHEEL_SPEED_MAX_CM_S
                        and max(s.obs_hi[2:4]) <= WHEEL_SPEED_MAX_CM_S):
        return None
    wheels = s.step.obs[:, 2:4]
    row, col = np.unravel_index(np.abs(wheels).argmax(), wheels.shape)
    return (f"step.obs[{row}, {col + 2}]: wheel speed {wheels[row, col]:.4g} cm/s is beyond "
            f"±{WHEEL_SPEED_MAX_CM_S:g}")


def attachment(s: Seen) -> str | None:
    """A live robot is gripping the cylinder: its centre 0.6 m from the cylinder's (obs 4)."""
    if not s.obs_lo or (s.dead is None and s.obs_lo[4] >= ATTACH_RADIUS_M - ATTACH_TOLERANCE_M
                        and s.obs_hi[4] <= ATTACH_RADIUS_M + ATTACH_TOLERANCE_M):
        return None
    bad = s.step.alive & (np.abs(s.step.obs[:, 4] - ATTACH_RADIUS_M) > ATTACH_TOLERANCE_M)
    if not bad.any():
        return None
    row = _first(bad)
    return (f"step.obs[{row}, 4]: a live robot {s.step.obs[row, 4]:.4g} m from the cylinder "
            f"centre; attached robots are at {ATTACH_RADIUS_M} m")


def goal_fixed(s: Seen) -> str | None:
    """The goal stays where FIRST put it for the whole episode."""
    if s.step.goal.tobytes() == s.track.last_goal:  # each was checked on the last Step
        return None
    moved = s.stepped & (np.abs(s.step.goal - s.track.goal).max(axis=1) > GOAL_TOLERANCE_M)
    if not moved.any():
        return None
    env = _first(moved)
    return (f"step.goal[{env}]: {s.step.goal[env].tolist()} mid-episode, FIRST put it at "
            f"{s.track.goal[env].tolist()}")


def geometry(s: Seen) -> str | None:
    """Observed distances agree with the Step's poses: obs 0 with goal and robot_pose, obs 4
    with cylinder and robot_pose, obs 6 with goal and cylinder (a goal moved in the
    observations alone shows here)."""
    step = s.step
    if not s.obs_lo:
        return None
    robot, robots = step.robot_pose[:, :2], step.robots
    goal, cylinder = np.repeat(step.goal, robots, axis=0), np.repeat(step.cylinder[:, :2], robots, axis=0)
    vectors = np.empty((3, *robot.shape), np.float32)  # what obs 0, 4 and 6 measure, per row
    np.subtract(goal, robot, out=vectors[0])
    np.subtract(cylinder, robot, out=vectors[1])
    np.subtract(goal, cylinder, out=vectors[2])
    vectors *= vectors
    sent = np.sqrt(vectors.sum(axis=2))
    off = np.abs(step.obs.T[_DISTANCE_INDEX] - sent)
    if off.max() <= GEOMETRY_TOLERANCE_M:
        return None
    i, row = np.unravel_index(off.argmax(), off.shape)
    col, what = _DISTANCE_COLUMNS[i]
    return (f"step.obs[{row}, {col}]: distance {what} {step.obs[row, col]:.4g} m, but the "
            f"Step's poses put them {sent[i, row]:.4g} m apart")


def failures(s: Seen) -> str | None:
    """Robots fail only as the episode's spec allows (none with failures off), never on FIRST,
    and a failed robot stays failed."""
    track = s.track
    if s.dead is None and not track.dead.any():
        return None
    dead = np.zeros(len(s.live), np.int64) if s.dead is None else s.dead
    bad = (dead > track.most_dead) | (s.first & (dead > 0)) | (s.stepped & (dead < track.dead))
    if not bad.any():
        return None
    env = _first(bad)
    if s.stepped[env] and dead[env] < track.dead[env]:
        return f"step.alive: env {env} has {dead[env]} failed robots, {track.dead[env]} before"
    allowed = "on FIRST" if s.first[env] else f"with at most {track.most_dead[env]} to fail"
    return f"step.alive: env {env} reports {dead[env]} failed robots {allowed}"


def success_distance(s: Seen) -> str | None:
    """After a tick, success exactly when the cylinder → goal distance it is sent (obs 6) is
    below ``world.success_radius_m``."""
    radius = s.world.success_radius_m
    if not s.obs_lo or (s.quiet and s.obs_lo[6] >= radius - SUCCESS_TOLERANCE_M):
        return None
    gap = s.step.obs[:, 6]
    success = s.step.success[s.env_of_row]
    bad = s.stepped[s.env_of_row] & (
        (success & (gap >= radius + SUCCESS_TOLERANCE_M)) | (~success & (gap < radius - SUCCESS_TOLERANCE_M)))
    if not bad.any():
        return None
    row = _first(bad)
    env = int(s.env_of_row[row])
    verb = "success" if success[row] else "no success"
    return (f"step.success[{env}]: {verb} with the cylinder {gap[row]:.4g} m from the goal "
            f"(world.success_radius_m {radius:g})")


Rule = Callable[[Seen], "str | None"]
RULES: tuple[tuple[str, str, Rule], ...] = tuple(
    (rule.__name__, code, rule) for code, rule in (
        ("bad_episode", status_transition),
        ("bad_episode", robot_count),
        ("bad_episode", tick_sequence),
        ("bad_episode", max_ticks),
        ("bad_episode", outcome_flags),
        ("bad_episode", layout_on_first_only),
        ("bad_episode", first_reward),
        ("bad_value", angles),
        ("bad_value", proximity),
        ("bad_value", distances),
        ("bad_value", wheel_speeds),
        ("bad_value", attachment),
        ("bad_episode", goal_fixed),
        ("bad_value", geometry),
        ("bad_episode", failures),
        ("bad_episode", success_distance),
    )
)
"""(rule, error code, check), in the order they are tried: the episode's course first, then the
values, then what needs both (a goal moved in its field is goal_fixed, before it trips geometry)."""


def check_turn(step: Step, next_seq: int, n_envs: int) -> None:
    """Refuse a Step out of turn (not the ``next_seq`` due: ``out_of_turn``) or with other
    envs than its Hello's ``n_envs`` (``bad_field``): the session's checks, before the rules."""
    if step.seq != next_seq:
        raise ProtocolError("out_of_turn", f"step.seq: expected {next_seq}, got {step.seq}", step.seq)
    if len(step.status) != n_envs:
        raise ProtocolError(
            "bad_field", f"step.status: simulator declared {n_envs} envs, sent {len(step.status)}",
            step.seq)


def check_step(step: Step, track: EnvTrack, world: WorldSettings) -> Step:
    """Refuse ``step`` (``ImplausibleStep``) if it breaks a rule; else record it in ``track``
    and return it with its angles in (-π, π] (itself when they are already: no copy).

    The caller has checked that the Step has the session's number of envs.
    """
    seen = _seen(step, track, world)
    for rule, code, check in RULES:
        detail = check(seen)
        if detail is not None:
            raise ImplausibleStep(rule, code, detail, step.seq)
    return _accept(seen)


def check_every_rule(step: Step, track: EnvTrack, world: WorldSettings
                     ) -> tuple[Step | None, tuple[ImplausibleStep, ...]]:
    """Every rule's verdict on ``step``, where check_step stops at the first rule broken (the
    conformance kit reports them all): the refusal of each rule broken, in the order of RULES,
    so the first is check_step's; or, when none is, ``step`` recorded in ``track`` and
    returned as check_step returns it. A rule tried after one that broke may be broken only
    by the consequence (a FIRST no reset asked for has the wrong robot count too)."""
    seen = _seen(step, track, world)
    broken = tuple(ImplausibleStep(rule, code, detail, step.seq)
                   for rule, code, check in RULES if (detail := check(seen)) is not None)
    return (None, broken) if broken else (_accept(seen), ())


def _seen(step: Step, track: EnvTrack, world: WorldSettings) -> Seen:
    """What the rules share of ``step``, computed once."""
    status, robots, alive = step.status, step.robots, step.alive
    live, first, stepped, done = _MASKS[:, status]
    env_of_row = np.repeat(_ENVS[: len(status)], robots)
    dead = None if _zero(~alive) else np.bincount(env_of_row[~alive], minlength=len(status))
    lo = hi = []
    obs_angle = 0.0
    if len(step.obs):
        lo, hi = step.obs.min(axis=0).tolist(), step.obs.max(axis=0).tolist()
        obs_angle = max(-lo[1], hi[1], -lo[5], hi[5])
    quiet = _zero(step.terminated, step.truncated, step.success, step.obstacle_counts,
                  step.wall_counts)
    angle_max = (obs_angle, float(np.abs(step.robot_pose[:, 2]).max(initial=0.0)),
                 float(np.abs(step.cylinder[:, 2]).max(initial=0.0)))
    return Seen(step, track, world, live, first, stepped, done, status.tobytes(), env_of_row,
                dead, lo, hi, quiet, angle_max)


def _accept(seen: Seen) -> Step:
    """Record a Step that broke no rule in its track; the Step to act on."""
    step, track, live, first, done, dead = (seen.step, seen.track, seen.live, seen.first,
                                            seen.done, seen.dead)
    np.copyto(track.tick, step.tick, where=live)
    if track.resets_due:
        track.goal[first] = step.goal[first]
        track.resets_due = int((track.tick == NEW).sum())
    track.last_goal = step.goal.tobytes()
    if dead is not None:
        track.dead[:] = dead
    elif track.dead.any():
        track.dead[:] = 0
    if _DONE_BYTE in seen.status:
        track.robots[done] = 0
        track.running[done] = False
    return signed_step(step) if max(seen.angle_max) > PI_F32 else step
