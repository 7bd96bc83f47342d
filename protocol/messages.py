"""The messages of the tether wire protocol, as typed values.

One simulator process (DEALER) talks to one learner (ROUTER) in strict turns: every message the
simulator sends is answered by exactly one message. The turns are

    sim: Hello          -> learner: Welcome       (handshake: who I am / what world to build,
                                                   which protocol version the session speaks)
    sim: Step(seq=0)    -> learner: Act           (all envs idle; Act.resets starts episodes)
    sim: Step(seq=k)    -> learner: Act | Goodbye (observations / wheel-speed changes + resets)
    sim: Goodbye        -> learner: Goodbye       (either side may end the run)
    any bad message     -> Error                  (typed, the receiver keeps serving)

A ``Step`` batches every environment of the simulator process. Per-robot arrays are
concatenated over the environments in env order (``robots[e]`` rows for env ``e``), so envs with
different robot counts share one message without padding. See docs/protocol.md for units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, TypeVar

import numpy as np

from protocol.world import EpisodeSpec, WorldSettings

PROTOCOL_VERSIONS = (1, 2, 3)
"""The wire versions this code speaks. A session speaks the highest that both peers speak and
that carries the run's scenario, agreed in the handshake (Hello.versions, Welcome.version).
Versions 2 and 3 change only how Steps and Acts travel (protocol.binary), so version 1 is every
peer's common ground; version 3 differs from 2 only in an Act's reset record, which names any
scenario where version 2's numbers the built-ins."""
PROTOCOL_VERSION = PROTOCOL_VERSIONS[-1]
"""The newest version this code speaks."""
SPOKEN_VERSIONS = ", ".join(map(str, PROTOCOL_VERSIONS))
"""PROTOCOL_VERSIONS as an error message words them: "1, 2, 3"."""
OBS_SIZE = 31
"""Values per robot observation (docs/task.md, Observation): goal, wheels, cylinder, 24 proximity readings."""


class EnvStatus(IntEnum):
    """What a Step's row for one environment means."""

    IDLE = 0
    """No episode: no robot rows for this env."""
    FIRST = 1
    """Episode just reset: observations are the initial state, reward is 0."""
    RUNNING = 2
    """Mid-episode: observations follow the last actions."""
    DONE = 3
    """Episode ended this tick (terminated or truncated); the final state is in the rows."""


@dataclass(frozen=True)
class Hello:
    """Simulator introduces itself and its capacity."""

    sim_name: str
    n_envs: int
    pid: int
    versions: tuple[int, ...] = (1,)
    """The protocol versions the simulator speaks; a version-1 simulator's Hello says none."""


@dataclass(frozen=True)
class Welcome:
    """Learner accepts a simulator and says which world to build."""

    run_id: str
    world: WorldSettings
    version: int = 1
    """The protocol version of the session: the highest of the Hello's versions the learner
    speaks; 1 is not written (a version-1 simulator reads no such key)."""


@dataclass(frozen=True)
class Step:
    """One control tick of every environment of a simulator process."""

    seq: int
    status: np.ndarray  # uint8 (E,) EnvStatus
    robots: np.ndarray  # int32 (E,) robot count of each env's episode (0 when idle)
    tick: np.ndarray  # int32 (E,) ticks elapsed in the episode (0 on FIRST)
    terminated: np.ndarray  # bool (E,) success reached (a terminal state)
    truncated: np.ndarray  # bool (E,) time limit reached (not terminal)
    success: np.ndarray  # bool (E,) cylinder within success radius of the goal
    goal: np.ndarray  # float32 (E, 2) goal position, m
    cylinder: np.ndarray  # float32 (E, 3) cylinder x, y (m), angle (rad)
    obs: np.ndarray  # float32 (R, 31) per-robot observation, R = robots.sum()
    reward: np.ndarray  # float32 (R,) per-robot reward of the last tick
    alive: np.ndarray  # bool (R,) robot has not failed
    robot_pose: np.ndarray  # float32 (R, 3) robot x, y (m), heading (rad)
    obstacle_counts: np.ndarray  # int32 (E,) circles listed for each env (FIRST only, else 0)
    obstacles: np.ndarray  # float32 (K, 3) static discs x, y, radius (m), K = counts.sum()
    wall_counts: np.ndarray  # int32 (E,) boxes listed for each env (FIRST only, else 0)
    walls: np.ndarray  # float32 (W, 5) static boxes cx, cy, half_w, half_h (m), angle (rad)


@dataclass(frozen=True)
class Act:
    """Learner's answer to a Step: wheel-speed changes and episodes to start."""

    seq: int
    """Echo of the Step's seq, so a stale answer is recognised."""
    actions: np.ndarray  # float32 (R, 2) change of left/right wheel speed, cm/s; rows as Step
    resets: tuple[EpisodeSpec, ...] = field(default=())
    """Episodes to start now; each named env begins a new episode on this tick."""


@dataclass(frozen=True)
class Error:
    """A message was refused; the sender of the bad message may go on."""

    code: str
    """One of ERROR_CODES."""
    detail: str
    """Human-readable reason naming the offending field."""
    seq: int = -1
    """seq of the refused message when it had one, else -1."""


@dataclass(frozen=True)
class Goodbye:
    """The sender is leaving (or tells the simulator to leave)."""

    reason: str


ERROR_CODES = (
    "malformed",  # not msgpack, wrong envelope, unknown type
    "bad_field",  # a field missing, of the wrong type, dtype or shape, or not finite
    "too_large",  # over the size limits
    "version",  # protocol version mismatch
    "out_of_turn",  # valid message that the receiver did not expect now (e.g. stale seq)
    "unknown_peer",  # a Step from a simulator that never said Hello
    "bad_episode",  # a valid Step whose episode contradicts what the learner started or saw
    "bad_value",  # a valid Step holding a value the world cannot produce (learner/step_checks.py)
)

Message = Hello | Welcome | Step | Act | Error | Goodbye

T = TypeVar("T")


def filler(cls: type[T]) -> Callable[[dict[str, Any]], T]:
    """A constructor for frozen dataclass ``cls`` from a dict holding every field.

    A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__``: 5.8 us for a
    Step's 17 fields, against 0.7 us to fill the instance's ``__dict__`` at once. This skips
    nothing as long as ``cls`` has no ``__post_init__`` and keeps its fields in ``__dict__``,
    which is checked here, once.
    """
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        raise TypeError(f"{cls.__name__}: __init__ does more than set fields")

    def fill(values: dict[str, Any]) -> T:
        obj = object.__new__(cls)
        obj.__dict__.update(values)
        return obj

    return fill
