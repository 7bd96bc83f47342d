"""The server's per-tick accounting, in process: the records it writes from a real simulator's
Steps, against each episode's own rows summed tick by tick here (its answers are taken from
``_send``, so no socket is needed between the two)."""

from __future__ import annotations

import pytest

from learner.config import load_config
from learner.controller import PolicyController
from learner.director import Director
from learner.metrics import Sinks
from learner.policies import RandomPolicy
from learner.server import LearnerServer
from protocol.codec import encode
from protocol.messages import EnvStatus, Goodbye, Hello
from sim_server.vec_env import VecEnv


class Kept:
    """A record sink that keeps what it is given."""

    def __init__(self) -> None:
        self.records = []

    def write(self, record, extra) -> None:
        self.records.append(record)

    def close(self) -> None:
        pass


@pytest.mark.parametrize("teams", [{"episodes.robots": 3}, {"episodes.robots_cycle": [2, 8, 3]}])
def test_each_record_sums_its_own_envs_mean_reward_over_its_ticks_bit_for_bit(teams):
    config = load_config(None, {"episodes.count": 7, "world.max_ticks": 40,
                                "episodes.failure_max_fraction": 0.5, **teams})
    kept = Kept()
    server = LearnerServer(endpoints=("tcp://127.0.0.1:0",), run_id="t", world=config.world,
                           director=Director(config.episodes, 0),
                           controller=PolicyController(RandomPolicy(0.5, seed=1)),
                           records=Sinks([kept]), idle_timeout_s=60)
    answers = []
    server._send = lambda identity, message, version=1: answers.append(message)
    envs = VecEnv(3, config.world)
    seed_of, returns, expected = {}, {}, {}
    try:
        server._take([b"sim", encode(Hello(sim_name="s", n_envs=3, pid=1))])
        step = envs.initial()
        while True:
            starts = [0, *step.robots.cumsum().tolist()]
            for env, status in enumerate(step.status.tolist()):
                if status != EnvStatus.IDLE:
                    returns[env] += float(step.reward[starts[env]:starts[env + 1]].mean())
                if status == EnvStatus.DONE:
                    expected[seed_of[env]] = (returns[env], int(step.tick[env]))
            server._take([b"sim", encode(step)])
            server._answer_steps()
            reply = answers.pop()
            if isinstance(reply, Goodbye):
                break
            for spec in reply.resets:
                seed_of[spec.env], returns[spec.env] = spec.seed, 0.0
            step = envs.apply(reply)
    finally:
        server.close()
    got = {r.seed: (r.return_mean, r.ticks) for r in kept.records}
    assert got == expected and len(got) == 7
    cycle = config.episodes.robots_cycle or (3,)
    assert [r.robots for r in sorted(kept.records, key=lambda r: r.episode)] == [
        cycle[index % len(cycle)] for index in range(7)]
