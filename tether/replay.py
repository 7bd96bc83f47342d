"""`tether replay`: read a message log, re-simulate it, draw its episodes.

A simulator is a pure function of the messages it receives: the Welcome names the world, each
Act names the episodes to start and the wheel-speed changes. So a log is verified by feeding
the logged learner messages to a fresh simulator and comparing every Step it produces with the
logged one, byte for byte, in the protocol version the logged Step was written in (a log
of version 1 verifies as it always did; a learner's log may hold several versions).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from protocol.codec import ProtocolError, decode, encode, frame_version
from protocol.log import MessageLogReader
from protocol.messages import Act, EnvStatus, Hello, Step, Welcome
from protocol.world import EpisodeSpec, WorldSettings

MAX_REPORTED_MISMATCHES = 10


@dataclass
class LoggedEpisode:
    """One episode as the log saw it: its spec and the poses of every tick."""

    number: int
    peer: str
    spec: EpisodeSpec
    cylinder: list[np.ndarray] = field(default_factory=list)
    robots: list[np.ndarray] = field(default_factory=list)
    goal: np.ndarray | None = None
    obstacles: np.ndarray | None = None
    walls: np.ndarray | None = None
    ticks: int = 0
    success: bool = False
    finished: bool = False


@dataclass
class VerifyReport:
    steps_compared: int = 0
    observations_compared: int = 0
    simulators: int = 0
    mismatches: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.steps_compared > 0 and not self.mismatches

    def as_dict(self) -> dict:
        return {"ok": self.ok, "simulators": self.simulators, "steps_compared": self.steps_compared,
                "observations_compared": self.observations_compared,
                "mismatches": self.mismatches[:MAX_REPORTED_MISMATCHES]}


@dataclass(frozen=True)
class Unreadable:
    """A logged frame the codec refuses: a learner's log keeps the bad messages it answered."""

    code: str


def conversations(path: Path) -> dict[str, list[tuple[bool, bytes, object]]]:
    """Each peer's messages in order: (sent by the simulator?, raw bytes, message or Unreadable)."""
    reader = MessageLogReader(path)
    sim_direction = "out" if reader.header.get("role") == "sim" else "in"
    talks: dict[str, list[tuple[bool, bytes, object]]] = {}
    for record in reader:
        peer = record.peer.hex() if isinstance(record.peer, bytes) else str(record.peer)
        try:
            message = decode(record.data)
        except ProtocolError as err:
            message = Unreadable(err.code)
        talks.setdefault(peer, []).append((record.direction == sim_direction, record.data, message))
    return talks


def episodes(talks: dict[str, list[tuple[bool, bytes, object]]]) -> Iterator[LoggedEpisode]:
    """Every episode of the decoded log (``conversations``), numbered in the order they started."""
    number = 0
    for peer, talk in talks.items():
        running: dict[int, LoggedEpisode] = {}
        for _, _, message in talk:
            if isinstance(message, Hello):
                peer = message.sim_name  # the name the records use, not the socket identity
            elif isinstance(message, Act):
                for spec in message.resets:
                    running[spec.env] = LoggedEpisode(number=number, peer=peer, spec=spec)
                    number += 1
            elif isinstance(message, Step):
                yield from _collect(message, running)
        yield from running.values()  # unfinished episodes (the run stopped mid-way)


def _collect(step: Step, running: dict[int, LoggedEpisode]) -> Iterator[LoggedEpisode]:
    starts = np.concatenate([[0], np.cumsum(step.robots)])
    obstacle_starts = np.concatenate([[0], np.cumsum(step.obstacle_counts)])
    wall_starts = np.concatenate([[0], np.cumsum(step.wall_counts)])
    for env, status in enumerate(step.status):
        episode = running.get(env)
        if episode is None or status == EnvStatus.IDLE:
            continue
        if status == EnvStatus.FIRST:
            episode.goal = step.goal[env].copy()
            episode.obstacles = step.obstacles[obstacle_starts[env] : obstacle_starts[env + 1]].copy()
            episode.walls = step.walls[wall_starts[env] : wall_starts[env + 1]].copy()
        episode.cylinder.append(step.cylinder[env].copy())
        episode.robots.append(step.robot_pose[starts[env] : starts[env + 1]].copy())
        episode.ticks = int(step.tick[env])
        if status == EnvStatus.DONE:
            episode.success = bool(step.success[env])
            episode.finished = True
            del running[env]
            yield episode


def describe(path: Path) -> dict:
    """What a log holds: its header, message counts and a line per episode."""
    talks = conversations(path)  # decoding is the cost of a long log: do it once
    counts: dict[str, int] = {}
    for talk in talks.values():
        for _, _, message in talk:
            name = type(message).__name__
            counts[name] = counts.get(name, 0) + 1
    listed = [
        {"episode": e.number, "sim": e.peer, "env": e.spec.env, "seed": e.spec.seed,
         "robots": e.spec.robots, "scenario": e.spec.scenario, "ticks": e.ticks,
         "success": e.success, "finished": e.finished}
        for e in sorted(episodes(talks), key=lambda e: e.number)
    ]
    return {"header": MessageLogReader(path).header, "messages": counts, "episodes": listed}


def verify(path: Path) -> VerifyReport:
    """Re-simulate every simulator of the log and compare each Step bit for bit."""
    from sim_server.vec_env import VecEnv

    report = VerifyReport()
    for peer, talk in conversations(path).items():
        report.simulators += 1
        n_envs, envs, produced = 0, None, None
        for from_sim, raw, message in talk:
            if isinstance(message, Hello):
                n_envs, envs, produced = message.n_envs, None, None
            elif isinstance(message, Welcome):
                envs = VecEnv(n_envs, message.world)
                produced = envs.initial()
            elif isinstance(message, Act) and envs is not None:
                produced = envs.apply(message)
            elif isinstance(message, Step) and from_sim:
                report.steps_compared += 1
                report.observations_compared += len(message.obs)
                if produced is None or encode(produced, frame_version(raw)) != raw:
                    report.mismatches.append(_mismatch(peer, message, produced))
                    break  # the rest of this simulator diverges from here on
    return report


def _mismatch(peer: str, logged: Step, produced: Step | None) -> str:
    if produced is None:
        return f"{peer}: step {logged.seq} has no re-simulated counterpart"
    for name in Step.__dataclass_fields__:
        a, b = getattr(logged, name), getattr(produced, name)
        if not np.array_equal(np.asarray(a), np.asarray(b)):
            return f"{peer}: step {logged.seq} differs in {name}"
    return f"{peer}: step {logged.seq} differs in its encoding"


def render_episode(path: Path, number: int, out: Path, *, every: int | None = None,
                   fps: int | None = None) -> None:
    """Draw episode ``number`` of the log (see `tether replay info`): its trajectories to a PNG,
    or, for ``out`` ending in .gif or .mp4, an animation of ``every``-th ticks at ``fps``."""
    for episode in episodes(conversations(path)):
        if episode.number == number:
            break
    else:
        raise FileNotFoundError(f"{path} has no episode {number} (see `tether replay info`)")
    if not episode.cylinder:
        raise FileNotFoundError(f"{path}: episode {number} has no logged tick to draw")
    outcome = "success" if episode.success else ("failure" if episode.finished else "unfinished")
    spec = episode.spec
    what = f"episode {number}: {spec.scenario}, {spec.robots} robots, seed {spec.seed}"
    radius = _success_radius(path)
    arrays = {"cylinder": np.stack(episode.cylinder), "robots": np.stack(episode.robots),
              "goal": episode.goal, "obstacles": episode.obstacles, "walls": episode.walls,
              "success_radius_m": radius}
    if out.suffix.lower() in (".gif", ".mp4"):
        from sim_server.animate import animate_episode

        animate_episode(out, title=what, outcome=f"{outcome} after {episode.ticks} ticks",
                        every=every, fps=fps, **arrays)
        return
    from sim_server.render import render_trajectory

    render_trajectory(out, title=f"{what} — {outcome} after {episode.ticks} ticks", **arrays)


def _success_radius(path: Path) -> float:
    """The success radius of the logged run (its header holds the resolved config)."""
    world = MessageLogReader(path).header.get("config", {}).get("world", {})
    radius = world.get("success_radius_m") if isinstance(world, dict) else None
    return float(radius) if isinstance(radius, int | float) else WorldSettings().success_radius_m
