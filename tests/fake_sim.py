"""A simulator process that lies once per episode:
``python -m tests.fake_sim ENDPOINT REPORT [--unsigned-angles]``.

It runs the real worlds (``sim_server.vec_env.VecEnv``, one env) and speaks protocol version 1
(its Hello offers no versions) through ``protocol.codec`` over its own DEALER, but in episode i
it first sends, in place of the Step at tick ``SPOILS[i].tick`` (``BEFORE`` or ``AFTER``: the
IDLE Step before the episode's FIRST or after its DONE), a copy spoilt by ``SPOILS[i].spoil``;
it records the learner's answer, then sends the true Step under the same seq (a refused Step
does not use up its seq) and goes on. The last episode is a second session's, which joins as
the first starts its last episode and leaves after its lie: only there is a DONE not answered
by a reset while the run goes on. REPORT gets one JSON line per episode: the spoil, the
answer's code, detail and seq, the episode's return as accepted Steps gave it, to compare with
the learner's record, and how many angles it sent above π. With ``--unsigned-angles`` every
Step it sends, true or spoilt, carries its angles in [0, 2π), as a simulator from before the
angle rule did.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from dataclasses import replace
from typing import NamedTuple

import numpy as np
import zmq

from protocol.codec import decode, encode
from protocol.messages import OBS_SIZE, Act, EnvStatus, Error, Goodbye, Hello, Step, Welcome
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.vec_env import VecEnv

WAIT_MS = 20_000
"""A learner silent this long has hung: exit rather than wait."""
MAX_TICKS = 8
"""world.max_ticks of the run the test starts: every episode is truncated at tick 8."""
ROBOTS = 2
"""episodes.robots of the run the test starts."""
BEFORE, AFTER = -1, -2
"""``Spoil.tick`` of a lie told on the IDLE Step before the episode's FIRST, or after its DONE."""


def _obs(step: Step, change: Callable[[np.ndarray], None]) -> Step:
    obs = step.obs.copy()
    change(obs)
    return replace(step, obs=obs)


def _flags(step: Step, **flags: bool) -> Step:
    return replace(step, **{name: np.array([value]) for name, value in flags.items()})


def _moved_goal(step: Step) -> Step:
    """The goal moved 1 m, the observations moved with it: only the FIRST's goal tells."""
    goal = step.goal + np.float32(1.0)
    robot, cylinder = step.robot_pose[:, :2], step.cylinder[0, :2]
    obs = step.obs.copy()
    obs[:, 0] = np.hypot(*(goal[0] - robot).T)
    obs[:, 6] = np.hypot(*(goal[0] - cylinder))
    return replace(step, goal=goal, obs=obs)


def _status(step: Step, status: EnvStatus) -> Step:
    return replace(step, status=np.array([status], np.uint8))


def _idle(step: Step) -> Step:
    """The Step an idle env sends: no rows, every per-env value 0."""
    zeros = {name: np.zeros_like(getattr(step, name)) for name in (
        "robots", "tick", "terminated", "truncated", "success", "goal", "cylinder",
        "obstacle_counts", "wall_counts")}
    return replace(step, status=np.array([EnvStatus.IDLE], np.uint8), **zeros,
                   obs=np.zeros((0, OBS_SIZE), np.float32), reward=np.zeros(0, np.float32),
                   alive=np.zeros(0, bool), robot_pose=np.zeros((0, 3), np.float32),
                   obstacles=np.zeros((0, 3), np.float32), walls=np.zeros((0, 5), np.float32))


def _first_of_nothing(step: Step) -> Step:
    """A true-looking FIRST, in place of an IDLE Step: an episode the learner never started."""
    envs = VecEnv(1, WorldSettings(max_ticks=MAX_TICKS))
    reset = Act(seq=0, actions=np.zeros((0, 2), np.float32), resets=(EpisodeSpec(0, 7, ROBOTS),))
    return replace(envs.apply(reset), seq=step.seq)


def _one_robot_short(step: Step) -> Step:
    """The episode's rows, but its last robot's left out."""
    return replace(step, robots=step.robots - 1, obs=step.obs[:-1], reward=step.reward[:-1],
                   alive=step.alive[:-1], robot_pose=step.robot_pose[:-1])


def _pose(step: Step, row: int, heading: float) -> Step:
    pose = step.robot_pose.copy()
    pose[row, 2] = heading
    return replace(step, robot_pose=pose)


def _unsigned(step: Step) -> Step:
    """``step`` with every angle in [0, 2π): obs 1 and 5, the headings, the cylinder's angle."""
    obs, pose, cylinder = step.obs.copy(), step.robot_pose.copy(), step.cylinder.copy()
    for angles in (obs[:, 1], obs[:, 5], pose[:, 2], cylinder[:, 2]):
        angles[:] = np.where(angles < 0.0, angles.astype(np.float64) + 2.0 * np.pi, angles)
    return replace(step, obs=obs, robot_pose=pose, cylinder=cylinder)


def _over_pi(step: Step) -> int:
    angles = (step.obs[:, [1, 5]], step.robot_pose[:, 2], step.cylinder[:, 2])
    return sum(int((a > np.pi).sum()) for a in angles)


def _obstacle(step: Step) -> Step:
    return replace(step, obstacle_counts=np.array([1], np.int32),
                   obstacles=np.array([[-2.0, 0.0, 0.5]], np.float32))


def _alive(step: Step) -> Step:
    alive = step.alive.copy()
    alive[0] = False
    return replace(step, alive=alive)


class Spoil(NamedTuple):
    name: str
    rule: str
    code: str
    tick: int
    """Which Step of the episode it replaces."""
    spoil: Callable[[Step], Step]


SPOILS = (
    Spoil("first_where_no_episode", "status_transition", "bad_episode", BEFORE, _first_of_nothing),
    Spoil("idle_where_first_is_due", "status_transition", "bad_episode", 0, _idle),
    Spoil("running_where_first_is_due", "status_transition", "bad_episode", 0,
          lambda s: _status(s, EnvStatus.RUNNING)),
    Spoil("first_mid_episode", "status_transition", "bad_episode", 4,
          lambda s: replace(_status(s, EnvStatus.FIRST), tick=s.tick * 0)),
    Spoil("idle_mid_episode", "status_transition", "bad_episode", 4, _idle),
    Spoil("a_robot_short", "robot_count", "bad_episode", 4, _one_robot_short),
    Spoil("tick_backwards", "tick_sequence", "bad_episode", 4,
          lambda s: replace(s, tick=s.tick - 2)),
    Spoil("tick_jumps", "tick_sequence", "bad_episode", 4, lambda s: replace(s, tick=s.tick + 3)),
    Spoil("past_max_ticks", "max_ticks", "bad_episode", MAX_TICKS,
          lambda s: _status(_flags(s, truncated=False), EnvStatus.RUNNING)),
    Spoil("truncated_early", "max_ticks", "bad_episode", 4,
          lambda s: _status(_flags(s, truncated=True), EnvStatus.DONE)),
    Spoil("done_without_reason", "outcome_flags", "bad_episode", 4,
          lambda s: _status(s, EnvStatus.DONE)),
    Spoil("obstacles_on_running", "layout_on_first_only", "bad_episode", 4, _obstacle),
    Spoil("first_with_reward", "first_reward", "bad_episode", 0,
          lambda s: replace(s, reward=s.reward - np.float32(1000.0))),
    Spoil("goal_angle_in_degrees", "angles", "bad_value", 4,
          lambda s: _obs(s, lambda o: o.__setitem__((0, 1), 270.0))),
    Spoil("heading_in_degrees", "angles", "bad_value", 4, lambda s: _pose(s, 1, 180.0)),
    Spoil("proximity_of_1_5", "proximity", "bad_value", 4,
          lambda s: _obs(s, lambda o: o.__setitem__((1, 12), 1.5))),
    Spoil("negative_distance", "distances", "bad_value", 4,
          lambda s: _obs(s, lambda o: o.__setitem__((0, 6), -1.0))),
    Spoil("wheel_of_25_cm_s", "wheel_speeds", "bad_value", 4,
          lambda s: _obs(s, lambda o: o.__setitem__((0, 2), 25.0))),
    Spoil("detached_but_alive", "attachment", "bad_value", 4,
          lambda s: _obs(s, lambda o: o.__setitem__((0, 4), 1.5))),
    Spoil("goal_moved", "goal_fixed", "bad_episode", 4, _moved_goal),
    Spoil("goal_moved_in_obs_only", "geometry", "bad_value", 4,
          lambda s: _obs(s, lambda o: o.__setitem__((slice(None), 0), o[:, 0] + 1.0))),
    Spoil("dead_with_failures_off", "failures", "bad_episode", 4, _alive),
    Spoil("success_far_from_goal", "success_distance", "bad_episode", 4,
          lambda s: _status(_flags(s, terminated=True, success=True), EnvStatus.DONE)),
    Spoil("first_after_done_without_reset", "status_transition", "bad_episode", AFTER,
          _first_of_nothing),
)
"""One lie per episode, in episode order. The first session's one IDLE Step is seq 0, before
episode 0 (with one env, every later DONE is answered by the next reset); the last lie is the
second session's."""


class Session:
    """One simulator session: its DEALER, its worlds, the lies of its episodes."""

    def __init__(self, endpoint: str, name: str, sent: Callable[[Step], Step]) -> None:
        self.socket = zmq.Context.instance().socket(zmq.DEALER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(endpoint)
        self.endpoint, self.sent = endpoint, sent
        welcome = self.ask(Hello(sim_name=name, n_envs=1, pid=os.getpid()))
        if not isinstance(welcome, Welcome) or welcome.world.max_ticks != MAX_TICKS:
            raise SystemExit(f"fake_sim: expected a Welcome with max_ticks {MAX_TICKS}, got {welcome}")
        self.envs = VecEnv(1, welcome.world)

    def ask(self, message) -> object:
        self.socket.send(encode(message))
        if not self.socket.poll(WAIT_MS):
            raise SystemExit("fake_sim: the learner did not answer")
        return decode(self.socket.recv())

    def run(self, first: int, count: int, report, late: int | None = None) -> int:
        """Serve until Goodbye, telling the lies of episodes ``first`` … ``first + count - 1``
        (the learner's numbers, handed to this session in order); an episode lied to after its
        DONE is its last, and it leaves then. As episode ``late`` starts, a second session runs
        the episode after this one's."""
        step, episode, returned, over_pi = self.envs.initial(), first - 1, 0.0, 0
        answer, spoilt_seq = None, -1
        lies = {e: SPOILS[e] for e in range(first, first + count)}
        while True:
            status = step.status[0]
            if status == EnvStatus.FIRST:
                episode, returned, over_pi = episode + 1, 0.0, 0
                if episode == late:
                    failed = Session(self.endpoint, "fake-sim-late", self.sent).run(first + count, 1, report)
                    if failed:
                        return failed
            due = [(episode + 1, BEFORE), (episode, AFTER)] if status == EnvStatus.IDLE else [
                (episode, step.tick[0])]
            told = next((lies[e] for e, tick in due if e in lies and lies[e].tick == tick), None)
            if told:
                answer, spoilt_seq = self.ask(self.sent(told.spoil(step))), step.seq
                if not isinstance(answer, Error):  # taken: the learner now expects the next seq
                    report.write(json.dumps({"episode": SPOILS.index(told), "spoil": told.name,
                                             "answer": type(answer).__name__}) + "\n")
                    return 1
            true = self.sent(step)
            reply = self.ask(true)
            if isinstance(reply, Error):
                raise SystemExit(f"fake_sim: the learner refused a true Step: {reply}")
            if status != EnvStatus.IDLE:
                returned += float(step.reward.mean())
                over_pi += _over_pi(true)
            spoil = lies.get(episode)
            if spoil and (told is spoil if spoil.tick == AFTER else status == EnvStatus.DONE):
                report.write(json.dumps({
                    "episode": episode, "spoil": spoil.name, "return": returned,
                    "answer": type(answer).__name__, "code": getattr(answer, "code", None),
                    "detail": getattr(answer, "detail", None), "seq": getattr(answer, "seq", None),
                    "spoilt_seq": spoilt_seq, "angles_over_pi": over_pi}) + "\n")
                if spoil.tick == AFTER:
                    return 0 if isinstance(self.ask(Goodbye(reason="lies told")), Goodbye) else 1
            if isinstance(reply, Goodbye):
                return 0
            if not isinstance(reply, Act):
                raise SystemExit(f"fake_sim: unexpected answer {reply}")
            step = self.envs.apply(reply)


def main(endpoint: str, report_path: str, *options: str) -> int:
    sent = _unsigned if "--unsigned-angles" in options else (lambda step: step)
    with open(report_path, "w") as report:
        first = Session(endpoint, "fake-sim", sent)
        return first.run(0, len(SPOILS) - 1, report, late=len(SPOILS) - 2)


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
