"""tether.envs: the PettingZoo and Gymnasium contracts, failures, determinism, and that the
wrappers are the simulator's own world (the wire comparison is tests/test_envs_wire.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers.vector import RecordEpisodeStatistics
from pettingzoo.test import parallel_api_test, parallel_seed_test

import tether.envs
from sim_server.layout import NEVER, make_layout
from sim_server.scenarios import scenario_names
from tether.envs import TetherParallelEnv
from tether.envs.config import world_config

SCENARIOS = {"open": {}, "cylinders": {"obstacles": 3}, "gate": {"gate_opening_m": 4.0}}
FAST = {"robots": 10, "failures": 1.0, "max_ticks": 300}
"""Short episodes; with these, a robot fails (tick 255) in an episode that parallel_api_test runs."""


def test_every_registered_scenario_is_covered():
    assert set(SCENARIOS) == set(scenario_names())


class CountingFailures(TetherParallelEnv):
    """The env itself (not a wrapper, which parallel_api_test refuses), counting failed agents."""

    failed_agents = 0

    def step(self, actions):
        out = super().step(actions)
        terminations, infos = out[2], out[4]
        self.failed_agents += sum(t and not infos[a]["success"] for a, t in terminations.items())
        return out


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("continuous", [False, True])
def test_parallel_api_with_failures(scenario, continuous):
    config = world_config(scenario, **SCENARIOS[scenario], **FAST)
    env = CountingFailures(config, continuous=continuous)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the API test only warns about wrong key sets
        parallel_api_test(env, num_cycles=1000)
    assert env.failed_agents > 0, "no robot failed: the test did not exercise failures"


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("continuous", [False, True])
def test_parallel_seed_with_failures(scenario, continuous):
    parallel_seed_test(lambda: tether.envs.parallel_env(
        scenario, **SCENARIOS[scenario], **FAST, continuous=continuous), num_cycles=200)


def early_failure_seed(config, before_tick: int) -> tuple[int, np.ndarray]:
    """The first episode seed in which a robot fails before ``before_tick``, and its fail ticks."""
    for seed in range(10_000):
        fail = make_layout(config.spec(env=0, seed=seed), config.world).fail_tick
        if ((fail != NEVER) & (fail < before_tick)).any():
            return seed, fail
    raise AssertionError("no seed with an early failure")


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_a_failed_robot_leaves_at_its_failure_and_never_returns(scenario):
    env = tether.envs.parallel_env(scenario, **SCENARIOS[scenario], robots=4, failures=1.0,
                                   max_ticks=250)
    seed, fail_tick = early_failure_seed(env.config, 200)
    env.reset(seed=seed)
    left_at: dict[str, int] = {}
    while env.agents:
        before = list(env.agents)
        _, rewards, terminations, truncations, infos = env.step({a: 8 for a in env.agents})
        assert set(rewards) == set(before)  # every agent live before the step gets its result
        for agent in before:
            if agent not in env.agents and not (truncations[agent] or infos[agent]["success"]):
                assert terminations[agent]
                left_at[agent] = infos[agent]["tick"]
        assert not set(env.agents) & set(left_at), "a failed robot came back"
        robots_alive = env.state()[6 + 5 :: 6][: env.config.robots]
        assert [bool(x) for x in robots_alive] == [a not in left_at for a in env.possible_agents]
    expected = {f"robot_{i}": int(t) + 1 for i, t in enumerate(fail_tick) if 0 <= t < 249}
    assert left_at == expected  # reported dead from the tick after its failure tick


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_observations_and_state_stay_in_their_spaces(scenario):
    env = tether.envs.parallel_env(scenario, **SCENARIOS[scenario], **FAST, render_mode="rgb_array")
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(0)
    assert env.state().shape == env.state_space.shape
    while env.agents:
        for agent, value in obs.items():
            assert env.observation_space(agent).contains(value), (agent, value)
        assert env.state_space.contains(env.state())
        obs, *_ = env.step({a: int(rng.integers(9)) for a in env.agents})
    frame = env.render()
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert frame.dtype == np.uint8 and frame.shape[2] == 3 and len(colours) > 4


def test_state_size_is_fixed_by_the_config():
    sizes = {name: tether.envs.parallel_env(name, robots=3, **SCENARIOS[name]).state_space.shape[0]
             for name in SCENARIOS}
    assert sizes == {"open": 6 + 18, "cylinders": 6 + 18 + 2 * 3, "gate": 6 + 18 + 3}
    env = tether.envs.parallel_env("gate", robots=3, gate_opening_m=4.0)
    env.reset(seed=2)
    wall_x, low, high = env.state()[-3:]
    assert -5.0 <= wall_x <= 0.0 and high - low == pytest.approx(4.0, abs=1e-5)


def test_actions_decode_as_the_learner_decodes_them():
    discrete = tether.envs.parallel_env(robots=2)
    discrete.reset(seed=1)
    obs, *_ = discrete.step({"robot_0": 8, "robot_1": 1})  # both +0.1; left -0.1, right 0
    np.testing.assert_allclose(obs["robot_0"][2:4], [0.1, 0.1], atol=1e-6)
    np.testing.assert_allclose(obs["robot_1"][2:4], [-0.1, 0.0], atol=1e-6)
    continuous = tether.envs.parallel_env(robots=2, continuous=True)
    continuous.reset(seed=1)
    obs, *_ = continuous.step({"robot_0": np.array([1.0, -0.5], np.float32),
                               "robot_1": np.array([3.0, 0.0], np.float32)})  # clipped at 1
    np.testing.assert_allclose(obs["robot_0"][2:4], [0.1, -0.05], atol=1e-6)
    np.testing.assert_allclose(obs["robot_1"][2:4], [0.1, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match="missing"):
        discrete.step({"robot_0": 4})
    with pytest.raises(ValueError):
        discrete.step({"robot_0": 9, "robot_1": 4})


def test_reset_seed_reproduces_the_episode_and_its_successors():
    def roll(env, seed):
        seeds, trace = [], []
        env.reset(seed=seed)
        for episode in range(3):
            if episode:
                env.reset()
            seeds.append(env.episode_seed)
            for tick in range(40):
                obs, rewards, *_ = env.step({a: (tick + i) % 9 for i, a in enumerate(env.agents)})
                trace.append((obs, rewards))
        return seeds, trace

    a_seeds, a = roll(tether.envs.parallel_env("cylinders", obstacles=2, failures=0.5), 11)
    b_seeds, b = roll(tether.envs.parallel_env("cylinders", obstacles=2, failures=0.5), 11)
    c_seeds, c = roll(tether.envs.parallel_env("cylinders", obstacles=2, failures=0.5), 12)
    assert a_seeds[0] == 11 and a_seeds == b_seeds and len(set(a_seeds)) == 3
    assert data_equivalence(a, b, exact=True)
    assert not data_equivalence(a, c) and c_seeds[0] == 12


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="robots"):
        tether.envs.parallel_env(robots=0)
    with pytest.raises(ValueError, match="fit around the cylinder"):
        tether.envs.parallel_env(robots=30)
    with pytest.raises(ValueError, match="gate_opening_m"):
        tether.envs.vector_env(scenario="gate", gate_opening_m=2.0)
    with pytest.raises(ValueError, match="render_mode"):
        tether.envs.parallel_env(render_mode="human")
    with pytest.raises(ValueError, match="worlds"):
        tether.envs.vector_env(worlds=0)


# --- the vector env ----------------------------------------------------------------------------


@pytest.mark.parametrize("continuous", [False, True])
def test_vector_spaces_shapes_and_dtypes(continuous):
    envs = tether.envs.vector_env(worlds=3, robots=4, continuous=continuous, max_ticks=20)
    assert envs.num_envs == 12 and envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.observation_space.shape == (12, 31) and envs.single_observation_space.shape == (31,)
    assert envs.action_space.shape == ((12, 2) if continuous else (12,))
    obs, infos = envs.reset(seed=0)
    assert obs.dtype == np.float32 and envs.observation_space.contains(obs)
    assert (infos["world"] == np.repeat(np.arange(3), 4)).all() and (infos["tick"] == 0).all()
    envs.action_space.seed(0)
    for _ in range(25):
        obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
        assert envs.observation_space.contains(obs)
        assert rewards.shape == (12,) and rewards.dtype == np.float32
        assert terminated.dtype == truncated.dtype == np.bool_ and terminated.shape == (12,)
    with pytest.raises(ValueError):
        envs.step(envs.action_space.sample()[:5])


def test_vector_worlds_are_the_parallel_env_episodes_with_next_step_autoreset():
    """World w after reset(seed=s) plays what parallel_env plays after reset(seed=s + w) and
    then reset(): same observations and rewards, and the step after the end is the reset."""
    ticks, worlds, robots = 30, 2, 3
    envs = tether.envs.vector_env(worlds=worlds, robots=robots, failures=1.0, max_ticks=ticks)
    singles = [tether.envs.parallel_env(robots=robots, failures=1.0, max_ticks=ticks)
               for _ in range(worlds)]
    obs, infos = envs.reset(seed=40)
    firsts = [env.reset(seed=40 + w)[0] for w, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.concatenate([list(f.values()) for f in firsts]))
    rng = np.random.default_rng(3)
    for step in range(2 * ticks + 1):
        actions = rng.integers(0, 9, size=worlds * robots)
        obs, rewards, terminated, truncated, infos = envs.step(actions)
        for w, env in enumerate(singles):
            rows = slice(w * robots, (w + 1) * robots)
            if step == ticks:  # the step after the time limit starts the next episode
                expected, _ = env.reset()
                assert (infos["tick"][rows] == 0).all() and not truncated[rows].any()
                assert (rewards[rows] == 0).all() and infos["episode_seed"][rows.start] == env.episode_seed
                np.testing.assert_array_equal(obs[rows], list(expected.values()))
                continue
            out = env.step({a: int(actions[rows][i]) for i, a in enumerate(env.agents)})
            for i, agent in enumerate(env.possible_agents):
                if agent in out[0]:
                    np.testing.assert_array_equal(obs[rows][i], out[0][agent])
                    assert rewards[rows][i] == np.float32(out[1][agent])
                    assert terminated[rows][i] == out[2][agent]
                    assert truncated[rows][i] == out[3][agent]
        assert truncated.any() == (step in (ticks - 1, 2 * ticks))


def test_vector_failed_slot_stays_terminated_with_reward_zero_until_its_world_resets():
    config = world_config("open", robots=4, failures=1.0, max_ticks=200)
    seed, fail_tick = early_failure_seed(config, 100)
    envs = tether.envs.vector_env(worlds=1, robots=4, failures=1.0, max_ticks=200)
    envs.reset(seed=seed)
    robot = int(np.argmin(np.where(fail_tick == NEVER, 10**9, fail_tick)))
    for step in range(201):
        _, rewards, terminated, truncated, infos = envs.step(np.full(4, 8))
        tick = step + 1
        if tick <= fail_tick[robot]:
            assert not terminated[robot] and infos["alive"][robot]
        elif tick == fail_tick[robot] + 1:
            assert terminated[robot] and infos["failed"][robot] and rewards[robot] != 0
        elif step < 200:
            assert terminated[robot] and not infos["failed"][robot] and rewards[robot] == 0
            assert not truncated[robot]
    assert infos["tick"][robot] == 0 and infos["alive"][robot] and not terminated[robot]


def test_vector_env_runs_under_gymnasium_vector_wrappers_and_is_deterministic():
    def run(seed):
        envs = RecordEpisodeStatistics(tether.envs.vector_env(worlds=2, robots=2, max_ticks=15))
        out = [envs.reset(seed=seed)[0]]
        lengths = []
        for tick in range(40):
            obs, rewards, *_, infos = envs.step(np.full(4, tick % 9))
            out.append((obs, rewards))
            if "episode" in infos:
                lengths += infos["episode"]["l"][infos["_episode"]].tolist()
        return out, lengths

    a, lengths = run(7)
    b, _ = run(7)
    assert data_equivalence(a, b, exact=True) and not data_equivalence(a, run(8)[0])
    assert lengths and set(lengths) == {15}


def test_vector_render_gives_one_frame_per_world():
    envs = tether.envs.vector_env(worlds=2, robots=2, scenario="gate", gate_opening_m=5.0,
                                  render_mode="rgb_array")
    envs.reset(seed=1)
    frames = envs.render()
    assert len(frames) == 2 and frames[0].shape == frames[1].shape and frames[0].dtype == np.uint8
    assert not np.array_equal(frames[0], frames[1])
