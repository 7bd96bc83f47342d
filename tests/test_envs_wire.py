"""tether.envs gives what a real `tether sim` process sends over the wire.

A fake learner (tests/fake_learner.py: a bare ROUTER) hands the simulator process the world
settings and episode specs that the vector env runs, and each tick the wheel changes that the
learner's own action mapping makes of the same actions; every Step's observations, rewards,
alive flags and episode ends must equal the env's, bit for bit, across an autoreset and
through robot failures. The parallel env is held to world 0's first episode the same way.
"""

from __future__ import annotations

import numpy as np
import pytest

import tether.envs
from learner.spaces import DiscreteWheelActions
from protocol.messages import Act, EnvStatus, Goodbye, Step
from protocol.world import WorldSettings
from sim_server.layout import NEVER, make_layout
from tests.fake_learner import FakeLearner

TICKS, WORLDS, ROBOTS = 120, 2, 4
SETTINGS = {"scenario": "cylinders", "obstacles": 2, "robots": ROBOTS, "failures": 1.0,
            "max_ticks": TICKS}


@pytest.fixture
def learner():
    fake = FakeLearner("--envs", str(WORLDS))
    yield fake
    fake.close()


def first_seed_with_a_failure(config) -> int:
    """A reset seed whose world 0 loses a robot within the first episode."""
    for seed in range(10_000):
        fail = make_layout(config.spec(env=0, seed=seed), config.world).fail_tick
        if ((fail != NEVER) & (fail < TICKS - 20)).any():
            return seed
    raise AssertionError("no seed with an early failure")


def test_the_envs_match_the_simulator_process_step_for_step(learner):
    envs = tether.envs.vector_env(worlds=WORLDS, **SETTINGS)
    single = tether.envs.parallel_env(**SETTINGS)
    seed = first_seed_with_a_failure(envs.config)
    wire = learner.handshake(WorldSettings(max_ticks=TICKS))

    obs, infos = envs.reset(seed=seed)
    single_obs, _ = single.reset(seed=seed)
    seeds = infos["episode_seed"][::ROBOTS]
    resets = tuple(envs.config.spec(env=w, seed=int(seeds[w])) for w in range(WORLDS))
    wire = learner.ask(Act(seq=wire.seq, actions=np.zeros((0, 2), np.float32), resets=resets))
    assert isinstance(wire, Step) and (wire.status == EnvStatus.FIRST).all()
    np.testing.assert_array_equal(wire.obs, obs)
    np.testing.assert_array_equal(wire.obs[:ROBOTS], np.stack(list(single_obs.values())))

    mapping, rng = DiscreteWheelActions(), np.random.default_rng(1)
    dead = np.zeros(WORLDS * ROBOTS, dtype=bool)
    compared = {"steps": 0, "failures": 0, "autoresets": 0, "single": 0}
    for _ in range(2 * TICKS + 2):
        actions = rng.integers(0, 9, size=WORLDS * ROBOTS)
        obs, rewards, terminated, truncated, infos = envs.step(actions)
        ended = np.flatnonzero(wire.status == EnvStatus.DONE).tolist()
        resets = tuple(envs.config.spec(env=w, seed=int(infos["episode_seed"][w * ROBOTS]))
                       for w in ended)
        wire = learner.ask(Act(seq=wire.seq, actions=mapping.to_wheel_deltas(actions), resets=resets))
        assert isinstance(wire, Step), wire

        np.testing.assert_array_equal(wire.obs, obs)
        np.testing.assert_array_equal(wire.alive, infos["alive"])
        first = np.repeat(wire.status == EnvStatus.FIRST, ROBOTS)
        dead &= ~first
        np.testing.assert_array_equal(np.where(dead, 0.0, wire.reward), rewards)
        np.testing.assert_array_equal(np.repeat(wire.truncated, ROBOTS) & wire.alive, truncated)
        np.testing.assert_array_equal((np.repeat(wire.terminated, ROBOTS) | ~wire.alive) & ~first,
                                      terminated)
        compared["steps"] += 1
        compared["failures"] += int(infos["failed"].sum())
        compared["autoresets"] += len(ended)
        dead |= ~wire.alive

        if single.agents:  # world 0's first episode, robot by robot
            out = single.step({a: int(actions[int(a.split("_")[1])]) for a in single.agents})
            for agent, value in out[0].items():
                row = int(agent.split("_")[1])
                np.testing.assert_array_equal(wire.obs[row], value)
                assert np.float32(out[1][agent]) == wire.reward[row]
                assert out[2][agent] == (bool(wire.terminated[0]) or not wire.alive[row])
                compared["single"] += 1

    assert compared["failures"] >= 1 and compared["autoresets"] >= WORLDS
    assert compared["single"] > TICKS  # several agents over the whole first episode
    learner.send(Goodbye(reason="compared"))
    assert learner.finish()[0] == 0
