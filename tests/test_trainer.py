"""The training controller turns Steps into the right transitions and paces the updates."""

from __future__ import annotations

import numpy as np
import pytest

from learner.algorithms import make_algorithm
from learner.controller import ActRequest, PolicyController
from learner.policies import BaselinePolicy
from learner.replay import ReplayBuffer
from learner.trainer import TrainingController, load_trained
from protocol.messages import OBS_SIZE, EnvStatus, Step

F, R, D, IDLE = EnvStatus.FIRST, EnvStatus.RUNNING, EnvStatus.DONE, EnvStatus.IDLE


def make_step(seq, status, robots, *, alive=None, terminated=None, truncated=None, fill=0.0):
    envs, rows = len(status), int(sum(robots))
    obs = np.full((rows, OBS_SIZE), fill, np.float32)
    obs[:, 0] = np.arange(rows) + fill  # tells rows apart
    return Step(
        seq=seq,
        status=np.array(status, np.uint8),
        robots=np.array(robots, np.int32),
        tick=np.zeros(envs, np.int32),
        terminated=np.array(terminated or [False] * envs),
        truncated=np.array(truncated or [False] * envs),
        success=np.array(terminated or [False] * envs),
        goal=np.zeros((envs, 2), np.float32),
        cylinder=np.zeros((envs, 3), np.float32),
        obs=obs,
        reward=np.full(rows, -1.5 - fill, np.float32),
        alive=np.array(alive if alive is not None else [True] * rows),
        robot_pose=np.zeros((rows, 3), np.float32),
        obstacle_counts=np.zeros(envs, np.int32),
        obstacles=np.zeros((0, 3), np.float32),
        wall_counts=np.zeros(envs, np.int32),
        walls=np.zeros((0, 5), np.float32),
    )


def make_controller(tmp_path, name="dqn", updates=1.0, **overrides):
    settings = {"replay_capacity": 100, "batch_size": 4, "learning_starts": 4} | overrides
    algorithm = make_algorithm(name, settings, seed=0, device="cpu")
    space = algorithm.space
    replay = ReplayBuffer(100, space.action_shape, space.action_dtype)
    controller = TrainingController(
        algorithm, replay, name=name, seed=0, updates_per_env_tick=updates,
        config_data={"algorithm": settings, "seed": 0},
    )
    return controller, replay


def request(sim, step):
    """Built here, not by ActRequest.of, so that the test does not trust the server's tables."""
    envs_acting = np.isin(step.status, (F, R))
    return ActRequest(sim, step, np.repeat(envs_acting, step.robots),
                      np.concatenate([[0], np.cumsum(step.robots)]), int(envs_acting.sum()))


def feed(controller, sim, step):
    (wheel,) = controller.actions([request(sim, step)])
    return wheel


def test_failed_robots_and_truncation(tmp_path):
    controller, replay = make_controller(tmp_path)
    feed(controller, "a", make_step(0, [F, F], [2, 3]))
    # env 0 runs on; env 1 is cut by the time limit; robot 4 (env 1) failed this tick.
    feed(controller, "a", make_step(1, [R, D], [2, 3], alive=[True, True, True, True, False],
                                    truncated=[False, True], fill=10.0))
    assert len(replay) == 4
    assert not replay.terminated[:4].any()
    assert replay.truncated[:4].tolist() == [False, False, True, True]
    assert replay.next_obs[:4, 0].tolist() == [10.0, 11.0, 12.0, 13.0]
    assert replay.obs[:4, 0].tolist() == [0.0, 1.0, 2.0, 3.0]


def test_terminal_success_is_terminated_and_a_reset_env_starts_fresh(tmp_path):
    controller, replay = make_controller(tmp_path)
    feed(controller, "a", make_step(0, [F], [2]))
    feed(controller, "a", make_step(1, [D], [2], terminated=[True], fill=1.0))
    feed(controller, "a", make_step(2, [F], [2], fill=2.0))  # new episode: no transition into it
    assert len(replay) == 2 and replay.terminated[:2].all()


def test_a_simulator_that_left_leaves_no_half_transition(tmp_path):
    controller, replay = make_controller(tmp_path)
    feed(controller, "a", make_step(0, [F], [2]))
    controller.forget("a")
    feed(controller, "a", make_step(0, [F], [2]))
    assert len(replay) == 0


def test_idle_and_done_rows_get_no_wheel_change(tmp_path):
    controller, _ = make_controller(tmp_path)
    wheel = feed(controller, "a", make_step(0, [F, IDLE], [3, 0]))
    assert wheel.shape == (3, 2)
    wheel = feed(controller, "a", make_step(1, [D], [3], truncated=[True]))
    assert not wheel.any()


def test_steps_of_two_simulators_decided_together_go_to_their_own_rows(tmp_path):
    controller, replay = make_controller(tmp_path)
    first = [request("a", make_step(0, [F], [2])), request("b", make_step(0, [F, IDLE], [3, 0]))]
    wheels = controller.actions(first)
    assert [w.shape for w in wheels] == [(2, 2), (3, 2)]
    controller.actions([request("b", make_step(1, [R, IDLE], [3, 0], fill=20.0)),
                        request("a", make_step(1, [R], [2], fill=10.0))])
    assert replay.obs[:5, 0].tolist() == [0.0, 1.0, 2.0, 0.0, 1.0]  # b's rows, then a's
    assert replay.next_obs[:5, 0].tolist() == [20.0, 21.0, 22.0, 10.0, 11.0]

    baseline = PolicyController(BaselinePolicy(0.1))
    steps = [request("a", make_step(0, [F], [2], fill=0.3)), request("b", make_step(0, [F], [3]))]
    together = baseline.actions(steps)
    apart = [baseline.actions([one])[0] for one in steps]
    for a, b in zip(together, apart, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(("updates", "expected"), [(1.0, 6), (0.5, 3)])
def test_updates_follow_the_environment_ticks(tmp_path, updates, expected):
    controller, _ = make_controller(tmp_path, updates=updates)
    feed(controller, "a", make_step(0, [F, F], [2, 2]))
    controller.after_reply()  # 2 env ticks of credit, but the memory is still empty
    for seq in range(1, 4):
        feed(controller, "a", make_step(seq, [R, R], [2, 2], fill=float(seq)))
        controller.after_reply()
    assert controller.algorithm.learn_steps == expected


@pytest.mark.parametrize("name", ["ddqn", "td3"])
def test_a_checkpoint_acts_as_the_saved_controller_did(tmp_path, name):
    controller, _ = make_controller(tmp_path, name=name)
    for seq in range(6):
        feed(controller, "a", make_step(seq, [F if seq == 0 else R], [4], fill=float(seq)))
        controller.after_reply()
    path = tmp_path / "c.pt"
    controller.save(path)
    loaded = load_trained(path, "cpu")
    obs = np.random.default_rng(3).normal(size=(16, OBS_SIZE)).astype(np.float32)
    expected = controller.algorithm.act(obs, explore=False)
    np.testing.assert_array_equal(loaded.act(obs, explore=False), expected)
