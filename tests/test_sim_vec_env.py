"""VecEnv: status turns, independent environments, Step layout, determinism, the baseline bar."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import fields

import numpy as np
import pytest

from bench.baseline_success import run_episodes
from learner.policies import BaselinePolicy
from protocol.codec import decode, encode
from protocol.messages import OBS_SIZE, Act, EnvStatus, Step
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.geometry import wrap_angle
from sim_server.layout import NEVER, make_layout
from sim_server.observe import (
    CYLINDER_DISTANCE,
    CYLINDER_GOAL_DISTANCE,
    GOAL_DISTANCE,
    PROXIMITY,
    WHEELS,
)
from sim_server.physics import ATTACH_RADIUS_M
from sim_server.sensing import ProximitySensors, scene_of, sensor_model
from sim_server.vec_env import BadAct, VecEnv

IDLE, FIRST, RUNNING, DONE = EnvStatus.IDLE, EnvStatus.FIRST, EnvStatus.RUNNING, EnvStatus.DONE
PER_ENV = {"status": (np.uint8, ()), "robots": (np.int32, ()), "tick": (np.int32, ()),
           "terminated": (np.bool_, ()), "truncated": (np.bool_, ()), "success": (np.bool_, ()),
           "goal": (np.float32, (2,)), "cylinder": (np.float32, (3,)),
           "obstacle_counts": (np.int32, ()), "wall_counts": (np.int32, ())}
PER_ROW = {"obs": (np.float32, "robots", (OBS_SIZE,)), "reward": (np.float32, "robots", ()),
           "alive": (np.bool_, "robots", ()), "robot_pose": (np.float32, "robots", (3,)),
           "obstacles": (np.float32, "obstacle_counts", (3,)),
           "walls": (np.float32, "wall_counts", (5,))}


def check_step(step: Step, n_envs: int) -> None:
    """Every array of ``step`` has the dtype and shape protocol/messages.py gives it."""
    for name, (dtype, tail) in PER_ENV.items():
        value = getattr(step, name)
        assert value.dtype == dtype and value.shape == (n_envs, *tail), name
    for name, (dtype, count, tail) in PER_ROW.items():
        value = getattr(step, name)
        assert value.dtype == dtype and value.shape == (getattr(step, count).sum(), *tail), name
    idle = step.status == IDLE
    assert not step.robots[idle].any() and not step.tick[idle].any()
    assert not step.obstacle_counts[step.status != FIRST].any()
    assert not step.wall_counts[step.status != FIRST].any()
    assert np.array_equal(step.terminated, step.success)
    assert not (step.terminated & step.truncated).any()
    assert not (step.terminated | step.truncated)[step.status != DONE].any()


def no_actions(step: Step) -> np.ndarray:
    return np.zeros((len(step.obs), 2), dtype=np.float32)


def advance(envs: VecEnv, step: Step, *resets: EpisodeSpec, actions=None) -> Step:
    """One turn: apply ``actions`` (default: no change) and start ``resets``; checks the Step."""
    actions = no_actions(step) if actions is None else actions
    step = envs.apply(Act(seq=step.seq, actions=actions, resets=resets))
    check_step(step, envs.n_envs)
    return step


def test_initial_step_is_all_idle_and_empty():
    step = VecEnv(3, WorldSettings()).initial()
    check_step(step, 3)
    assert step.seq == 0 and list(step.status) == [IDLE] * 3 and len(step.obs) == 0
    assert decode(encode(step)).seq == 0


def test_status_goes_idle_first_running_done_idle():
    envs = VecEnv(2, WorldSettings(max_ticks=3))
    step = advance(envs, envs.initial(), EpisodeSpec(env=0, seed=1, robots=4))
    assert step.seq == 1 and list(step.status) == [FIRST, IDLE] and list(step.robots) == [4, 0]
    assert list(step.wall_counts) == [4, 0] and not step.reward.any() and step.tick[0] == 0
    statuses = []
    for _ in range(4):
        step = advance(envs, step)
        statuses.append((EnvStatus(step.status[0]), int(step.tick[0])))
        if step.status[0] == DONE:
            assert step.truncated[0] and not step.terminated[0] and len(step.obs) == 4
    assert statuses == [(RUNNING, 1), (RUNNING, 2), (DONE, 3), (IDLE, 0)]
    assert len(step.obs) == 0 and envs.episode(0) is None


def test_success_ends_the_episode_as_terminal():
    envs = VecEnv(1, WorldSettings(success_radius_m=19.0))
    step = advance(envs, envs.initial(), EpisodeSpec(env=0, seed=2, robots=3))
    assert step.status[0] == FIRST and not step.success[0]
    step = advance(envs, step)
    assert step.status[0] == DONE and step.terminated[0] and step.success[0]
    assert not step.truncated[0] and step.tick[0] == 1


def test_first_step_observations_match_the_world():
    envs = VecEnv(2, WorldSettings())
    specs = (EpisodeSpec(env=0, seed=3, robots=5),
             EpisodeSpec(env=1, seed=4, robots=3, scenario="cylinders", params={"obstacles": 2}))
    step = advance(envs, envs.initial(), *specs)
    assert list(step.obstacle_counts) == [0, 2] and len(step.obstacles) == 2
    for env, rows in enumerate((slice(0, 5), slice(5, 8))):
        obs, pose = step.obs[rows], step.robot_pose[rows]
        np.testing.assert_allclose(obs[:, CYLINDER_DISTANCE], ATTACH_RADIUS_M, atol=1e-5)
        assert not obs[:, WHEELS].any() and step.alive[rows].all()
        goal, cylinder = step.goal[env], step.cylinder[env, :2]
        np.testing.assert_allclose(obs[:, GOAL_DISTANCE],
                                   np.hypot(*(goal - pose[:, :2]).T), atol=1e-5)
        np.testing.assert_allclose(obs[:, CYLINDER_GOAL_DISTANCE],
                                   math.hypot(*(goal - cylinder)), atol=1e-5)
    layout = make_layout(specs[1], WorldSettings())
    np.testing.assert_allclose(step.obstacles, layout.discs, atol=1e-6)
    np.testing.assert_allclose(step.goal[1], layout.goal_xy, atol=1e-6)


def env_actions(step: Step, rngs: list[np.random.Generator]) -> np.ndarray:
    """Random wheel changes drawn from each env's own generator, so an env's actions do not
    depend on what the other envs are doing."""
    parts = [rng.uniform(-0.1, 0.1, (n, 2)) for rng, n in zip(rngs, step.robots.tolist(), strict=True)]
    return np.concatenate(parts).astype(np.float32)


def rows_of(step: Step, env: int) -> slice:
    starts = np.concatenate([[0], np.cumsum(step.robots)])
    return slice(starts[env], starts[env + 1])


def run_three(reset_middle_at: int | None) -> list[Step]:
    """Three envs stepped 40 ticks with random actions, env 1 restarted at one tick."""
    envs = VecEnv(3, WorldSettings())
    rngs = [np.random.default_rng(e) for e in range(3)]
    specs = [EpisodeSpec(env=e, seed=10 + e, robots=3 + e, scenario="cylinders", params={"obstacles": 3})
             for e in range(3)]
    steps = [advance(envs, envs.initial(), *specs)]
    for tick in range(40):
        resets = [EpisodeSpec(env=1, seed=99, robots=2)] if tick == reset_middle_at else []
        steps.append(advance(envs, steps[-1], *resets, actions=env_actions(steps[-1], rngs)))
    return steps


def test_resetting_one_env_leaves_the_others_untouched():
    plain, reset = run_three(None), run_three(15)
    assert reset[16].status[1] == FIRST and reset[16].tick[1] == 0 and reset[16].robots[1] == 2
    assert list(reset[16].status[[0, 2]]) == [RUNNING, RUNNING] and reset[16].tick[0] == 16
    for a, b in zip(plain, reset, strict=True):
        for env in (0, 2):
            for name in ("obs", "reward", "robot_pose", "alive"):
                assert np.array_equal(getattr(a, name)[rows_of(a, env)],
                                      getattr(b, name)[rows_of(b, env)]), name
            assert np.array_equal(a.cylinder[env], b.cylinder[env])


def random_steps(envs: VecEnv, n_ticks: int) -> Iterator[Step]:
    """Mixed scenarios, failures and restarts at pseudo-random moments, random actions."""
    rng = np.random.default_rng(5)
    scenarios = [{"scenario": "open"}, {"scenario": "cylinders", "params": {"obstacles": 4}},
                 {"scenario": "gate", "params": {"gate_opening_m": 4.0}}]
    step = envs.initial()
    yield step
    for tick in range(n_ticks):
        resets = [EpisodeSpec(env=e, seed=1000 * tick + e, robots=int(rng.integers(1, 9)),
                              failure_max_fraction=0.75, **scenarios[(tick + e) % 3])
                  for e in range(4) if step.status[e] in (IDLE, DONE) or rng.random() < 0.01]
        actions = rng.uniform(-0.1, 0.1, (len(step.obs), 2)).astype(np.float32)
        step = advance(envs, step, *resets, actions=actions)
        yield step


def random_run(n_ticks: int) -> list[Step]:
    return list(random_steps(VecEnv(4, WorldSettings(max_ticks=60)), n_ticks))


def test_same_acts_give_identical_steps():
    first, second = random_run(150), random_run(150)
    assert sum(s.status.tolist().count(FIRST) for s in first) > 8
    for a, b in zip(first, second, strict=True):
        for field in fields(Step):
            x, y = getattr(a, field.name), getattr(b, field.name)
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
            else:
                assert x == y
        assert encode(a) == encode(b)


def fresh_read(envs: VecEnv, step: Step) -> tuple[np.ndarray, np.ndarray]:
    """Robot poses and readings of ``step``'s worlds read afresh, with none of the VecEnv's kept
    state: through Box2D's own properties and newly configured sensors."""
    worlds = [envs.episode(env) for env in np.flatnonzero(step.robots).tolist()]
    bodies = [robot for w in worlds for robot in w.robots] + [w.cylinder for w in worlds]
    poses = np.array([(b.position.x, b.position.y, b.angle) for b in bodies]).reshape(-1, 3)
    poses[:, 2] = wrap_angle(poses[:, 2])
    sensors = ProximitySensors(sensor_model(envs.settings))
    sensors.configure(scene_of(worlds))
    robots = len(step.obs)
    return poses[:robots], sensors.read(poses[:robots], poses[:, :2])


def test_kept_state_reads_the_worlds_as_a_fresh_read_does():
    """The hot path keeps Box2D pointers and work arrays from tick to tick (sim_server.bodies,
    sim_server.sensing); every Step must still be what the worlds give when read from scratch."""
    envs = VecEnv(4, WorldSettings(max_ticks=60))
    for step in random_steps(envs, 100):
        pose, proximity = fresh_read(envs, step)
        assert step.robot_pose.tobytes() == pose.astype(np.float32).tobytes()
        assert step.obs[:, PROXIMITY].tobytes() == proximity.tobytes()


def early_failure() -> tuple[EpisodeSpec, np.ndarray]:
    """An episode in which some robot fails within its first 30 ticks, and its fail ticks."""
    for seed in range(1000):
        spec = EpisodeSpec(env=0, seed=seed, robots=4, failure_max_fraction=1.0)
        fail_tick = make_layout(spec, WorldSettings()).fail_tick
        if np.any((fail_tick != NEVER) & (fail_tick < 30)):
            return spec, fail_tick
    raise AssertionError("no seed below 1000 fails a robot early")


def test_a_failed_robot_reports_dead_and_stops_its_wheels():
    spec, fail_tick = early_failure()
    envs = VecEnv(1, WorldSettings())
    step = advance(envs, envs.initial(), spec)
    accelerate = np.full((4, 2), 0.1, dtype=np.float32)
    for tick in range(1, 40):
        step = advance(envs, step, actions=accelerate)
        dead = (fail_tick != NEVER) & (fail_tick < tick)  # fails during the step from its tick
        np.testing.assert_array_equal(~step.alive, dead)
        assert not step.obs[dead][:, WHEELS].any()
        np.testing.assert_allclose(step.obs[~dead][:, WHEELS], 0.1 * tick, atol=1e-5)
        assert [joint is None for joint in envs.episode(0).grippers] == dead.tolist()
    assert dead.any()


def test_bad_acts_are_refused_and_leave_the_envs_as_they_were():
    envs = VecEnv(2, WorldSettings())
    step = advance(envs, envs.initial(), EpisodeSpec(env=0, seed=0, robots=4))
    bad = [
        (Act(seq=step.seq - 1, actions=no_actions(step)), "out_of_turn"),
        (Act(seq=step.seq, actions=np.zeros((3, 2), np.float32)), "bad_field"),
        (Act(seq=step.seq, actions=np.full((4, 2), np.nan, np.float32)), "bad_field"),
        (Act(seq=step.seq, actions=np.zeros((4, 2), np.int32)), "bad_field"),
        (Act(seq=step.seq, actions=no_actions(step), resets=(EpisodeSpec(env=2, seed=0, robots=1),)),
         "bad_field"),
        (Act(seq=step.seq, actions=no_actions(step),
             resets=(EpisodeSpec(env=1, seed=0, robots=1),) * 2), "bad_field"),
        (Act(seq=step.seq, actions=no_actions(step), resets=(EpisodeSpec(env=1, seed=0, robots=40),)),
         "bad_field"),
    ]
    for act, code in bad:
        with pytest.raises(BadAct) as refused:
            envs.apply(act)
        assert refused.value.code == code
    after = advance(envs, step)
    assert after.seq == step.seq + 1 and after.status[0] == RUNNING and after.tick[0] == 1


def test_baseline_carries_the_cylinder_home():
    """The end-to-end bar, small: the scripted controller succeeds on the open arena."""
    specs = [EpisodeSpec(env=0, seed=seed, robots=4) for seed in range(12)]
    outcomes = run_episodes(specs, BaselinePolicy(max_delta_cm_s=0.1), 12, WorldSettings())
    assert len(outcomes) == 12
    assert sum(o.success for o in outcomes) >= 0.9 * 12
    assert max(o.ticks for o in outcomes if o.success) < 4500
