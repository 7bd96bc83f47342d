"""A simulator process that lies once per episode: ``python -m tests.fake_sim ENDPOINT REPORT``.

It runs the real worlds (``sim_server.vec_env.VecEnv``, one env) and speaks through
``protocol.codec`` over its own DEALER, but in episode i it first sends, in place of the Step
at tick ``SPOILS[i].tick``, a copy spoilt by ``SPOILS[i].spoil``; it records the learner's
answer, then sends the true Step under the same seq (a refused Step does not use up its seq)
and goes on. REPORT gets one JSON line per episode: the spoil, the answer's code, detail and
seq, and the episode's return as accepted Steps gave it, to compare with the learner's record.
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
from protocol.messages import Act, EnvStatus, Error, Goodbye, Hello, Step, Welcome
from sim_server.vec_env import VecEnv

WAIT_MS = 20_000
"""A learner silent this long has hung: exit rather than wait."""
MAX_TICKS = 8
"""world.max_ticks of the run the test starts: every episode is truncated at tick 8."""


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
    Spoil("tick_backwards", "tick_sequence", "bad_episode", 4,
          lambda s: replace(s, tick=s.tick - 2)),
    Spoil("tick_jumps", "tick_sequence", "bad_episode", 4, lambda s: replace(s, tick=s.tick + 3)),
    Spoil("past_max_ticks", "max_ticks", "bad_episode", MAX_TICKS,
          lambda s: replace(_flags(s, truncated=False), status=np.array([EnvStatus.RUNNING], np.uint8))),
    Spoil("first_mid_episode", "status_transition", "bad_episode", 4,
          lambda s: replace(s, status=np.array([EnvStatus.FIRST], np.uint8), tick=s.tick * 0)),
    Spoil("done_without_reason", "outcome_flags", "bad_episode", 4,
          lambda s: replace(s, status=np.array([EnvStatus.DONE], np.uint8))),
    Spoil("obstacles_on_running", "layout_on_first_only", "bad_episode", 4, _obstacle),
    Spoil("angle_of_4_rad", "angles", "bad_value", 4,
          lambda s: _obs(s, lambda o: o.__setitem__((0, 1), 4.0))),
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
          lambda s: replace(_flags(s, terminated=True, success=True),
                            status=np.array([EnvStatus.DONE], np.uint8))),
)


def main(endpoint: str, report_path: str) -> int:
    socket = zmq.Context.instance().socket(zmq.DEALER)
    socket.setsockopt(zmq.LINGER, 0)
    socket.connect(endpoint)

    def ask(step_or_hello) -> object:
        socket.send(encode(step_or_hello))
        if not socket.poll(WAIT_MS):
            raise SystemExit("fake_sim: the learner did not answer")
        return decode(socket.recv())

    welcome = ask(Hello(sim_name="fake-sim", n_envs=1, pid=os.getpid()))
    if not isinstance(welcome, Welcome) or welcome.world.max_ticks != MAX_TICKS:
        raise SystemExit(f"fake_sim: expected a Welcome with max_ticks {MAX_TICKS}, got {welcome}")
    envs = VecEnv(1, welcome.world)
    step, episode, returned, spoilt_seq = envs.initial(), -1, 0.0, -1
    with open(report_path, "w") as report:
        while True:
            if step.status[0] == EnvStatus.FIRST:
                episode, returned, answer = episode + 1, 0.0, None
            spoil = SPOILS[episode] if 0 <= episode < len(SPOILS) else None
            if spoil and step.status[0] != EnvStatus.IDLE and step.tick[0] == spoil.tick:
                answer, spoilt_seq = ask(spoil.spoil(step)), step.seq
                if not isinstance(answer, Error):  # taken: the learner now expects the next seq
                    report.write(json.dumps({"episode": episode, "spoil": spoil.name,
                                             "answer": type(answer).__name__}) + "\n")
                    return 1
            reply = ask(step)
            if isinstance(reply, Error):
                raise SystemExit(f"fake_sim: the learner refused a true Step: {reply}")
            if step.status[0] != EnvStatus.IDLE:
                returned += float(step.reward.mean())
            if step.status[0] == EnvStatus.DONE and spoil:
                report.write(json.dumps({
                    "episode": episode, "spoil": spoil.name, "return": returned,
                    "answer": type(answer).__name__, "code": getattr(answer, "code", None),
                    "detail": getattr(answer, "detail", None), "seq": getattr(answer, "seq", None),
                    "spoilt_seq": spoilt_seq}) + "\n")
            if isinstance(reply, Goodbye):
                return 0
            if not isinstance(reply, Act):
                raise SystemExit(f"fake_sim: unexpected answer {reply}")
            step = envs.apply(reply)


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
