"""Simulator throughput: robot-ticks per second of ``VecEnv.apply``, sensing on.

Random wheel-speed changes drive E open-arena environments of N robots; every tick is a full
``apply`` (drive, physics, sensing, observations, rewards, the Step). Rates are per CPU second
of this process (``time.process_time``), so other load on the machine does not count against
them; wall-clock rates are shown beside them. Each figure is the median of the repetitions.

Ratio baselines, measured in the same run: the E = 1 rate, and the sensing pass alone against
the same rays cast one by one through ``b2World.RayCast`` with a Python callback. Last, where
a tick at the target size goes: the CPU time of its Box2D calls and of sensing, timed inside
``apply``, and the rest (numpy and Python: drive, observations, rewards, the Step).

    python -m bench.sim_bench            # ~20 s
    python -m bench.sim_bench --quick    # ~6 s
"""

from __future__ import annotations

import argparse
import contextlib
import math
import statistics
import time
from unittest import mock

import Box2D
import numpy as np

from protocol.messages import Act
from protocol.world import EpisodeSpec, WorldSettings
from sim_server import drive, vec_env
from sim_server.bodies import PoseReader
from sim_server.physics import ROBOT_RADIUS_M
from sim_server.sensing import SENSOR_ANGLES_RAD, ProximitySensors, scene_of, sensor_model
from sim_server.vec_env import VecEnv

SETTINGS = WorldSettings(max_ticks=1_000_000)
"""No time limit, so that no episode ends while it is timed."""
ENV_COUNTS = (1, 16, 64, 256)
ROBOT_COUNTS = (2, 4, 8, 10)
TARGET_E, TARGET_ROBOTS = 64, 4
TARGET_RATE = 200_000
"""Robot-ticks per CPU second wanted at E = 64, 4 robots (the issue's target)."""
TICK_PARTS = {
    "Box2D step": (vec_env, "step_worlds"),
    "Box2D pose reads": (PoseReader, "read"),
    "Box2D velocity writes": (drive, "set_velocities"),
    "sensing": (ProximitySensors, "read"),
}
"""The parts of a tick timed apart, and the function each one is."""


def started(n_envs: int, robots: int) -> tuple[VecEnv, object]:
    """A VecEnv with every env running an open-arena episode, warmed up a few ticks."""
    envs = VecEnv(n_envs, SETTINGS)
    specs = tuple(EpisodeSpec(env=e, seed=e, robots=robots) for e in range(n_envs))
    step = envs.apply(Act(seq=0, actions=np.zeros((0, 2), np.float32), resets=specs))
    for _ in range(5):
        step = envs.apply(Act(seq=step.seq, actions=np.zeros((len(step.obs), 2), np.float32)))
    return envs, step


def throughput(n_envs: int, robots: int, robot_ticks: int, repeats: int) -> dict[str, float]:
    """Median robot-ticks per CPU second and per wall second of ``apply``."""
    envs, step = started(n_envs, robots)
    ticks = max(10, robot_ticks // (n_envs * robots))
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.1, 0.1, (ticks, n_envs * robots, 2)).astype(np.float32)
    cpu, wall = [], []
    for _ in range(repeats):
        cpu_start, wall_start = time.process_time(), time.perf_counter()
        for tick in range(ticks):
            step = envs.apply(Act(seq=step.seq, actions=actions[tick]))
        cpu.append(time.process_time() - cpu_start)
        wall.append(time.perf_counter() - wall_start)
    work = ticks * n_envs * robots
    return {"cpu": work / statistics.median(cpu), "wall": work / statistics.median(wall),
            "tick_us": statistics.median(cpu) / ticks * 1e6}


class _Nearest(Box2D.b2RayCastCallback):
    """Box2D ray-cast callback keeping the closest fixture not on the sensing robot."""

    def __init__(self) -> None:
        super().__init__()
        self.robot, self.fraction = None, 1.0

    def ReportFixture(self, fixture, point, normal, fraction):  # noqa: N802 (Box2D's name)
        if fixture.body == self.robot:
            return -1.0
        self.fraction = min(self.fraction, fraction)
        return fraction


def box2d_sensing(worlds, model) -> np.ndarray:
    """The readings of every robot of ``worlds``, one ``b2World.RayCast`` per ray."""
    nearest, out = _Nearest(), []
    for episode in worlds:
        for robot in episode.robots:
            x, y, heading = robot.position.x, robot.position.y, robot.angle
            for alpha in SENSOR_ANGLES_RAD:
                ux, uy = math.cos(heading + alpha), math.sin(heading + alpha)
                start = (x + ROBOT_RADIUS_M * ux, y + ROBOT_RADIUS_M * uy)
                nearest.robot, nearest.fraction = robot, 1.0
                episode.world.RayCast(nearest, start, (start[0] + model.range_m * ux,
                                                       start[1] + model.range_m * uy))
                out.append(nearest.fraction * model.range_m if nearest.fraction < 1.0 else math.inf)
    return model.readings(np.array(out))


def sensing_costs(n_envs: int, robots: int, repeats: int) -> dict[str, float]:
    """µs per robot of one sensing pass: numpy over all robots at once vs Box2D callbacks."""
    envs, _ = started(n_envs, robots)
    worlds = [envs.episode(e) for e in range(n_envs)]
    model = sensor_model(SETTINGS)
    sensors = ProximitySensors(model)
    sensors.configure(scene_of(worlds))
    poses = PoseReader([r for w in worlds for r in w.robots] + [w.cylinder for w in worlds]).read()
    robot_pose = poses[: n_envs * robots]
    ours = sensors.read(robot_pose, poses[:, :2])
    reference = box2d_sensing(worlds, model).reshape(ours.shape)
    agreement = float(np.abs(ours - reference).max())
    timings = {}
    for name, sense in (("numpy", lambda: sensors.read(robot_pose, poses[:, :2])),
                        ("box2d", lambda: box2d_sensing(worlds, model))):
        runs = []
        for _ in range(repeats):
            start = time.process_time()
            sense()
            runs.append(time.process_time() - start)
        timings[name] = statistics.median(runs) / (n_envs * robots) * 1e6
    return {**timings, "max_difference": agreement}


def tick_parts(n_envs: int, robots: int, ticks: int) -> dict[str, float]:
    """CPU µs per tick of ``apply`` ("tick") and of each of ``TICK_PARTS``, timed in place: each
    part's function is wrapped in a timer for the run."""
    envs, step = started(n_envs, robots)
    actions = np.random.default_rng(0).uniform(-0.1, 0.1, (ticks, n_envs * robots, 2)).astype(np.float32)
    spent = dict.fromkeys(TICK_PARTS, 0.0)

    def timed(part, function):
        def run(*args, **kwargs):
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                spent[part] += time.process_time() - start
        return run

    with contextlib.ExitStack() as patches:
        for part, (owner, name) in TICK_PARTS.items():
            patches.enter_context(mock.patch.object(owner, name, timed(part, getattr(owner, name))))
        start = time.process_time()
        for tick in range(ticks):
            step = envs.apply(Act(seq=step.seq, actions=actions[tick]))
        spent["tick"] = time.process_time() - start
    return {part: seconds / ticks * 1e6 for part, seconds in spent.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer ticks and repetitions")
    args = parser.parse_args(argv)
    robot_ticks, repeats = (15_000, 3) if args.quick else (50_000, 5)

    print(f"VecEnv.apply, open arena, random actions, sensing on; median of {repeats}")
    print(f"{'envs':>5} {'robots':>6} {'robot-ticks/CPU s':>18} {'(wall s)':>10} "
          f"{'µs/tick':>8} {'vs E=1':>7}")
    rates: dict[tuple[int, int], dict[str, float]] = {}
    configs = [(e, TARGET_ROBOTS) for e in ENV_COUNTS]
    configs += [(TARGET_E, n) for n in ROBOT_COUNTS if n != TARGET_ROBOTS]
    for n_envs, robots in configs:
        rate = rates[n_envs, robots] = throughput(n_envs, robots, robot_ticks, repeats)
        ratio = rate["cpu"] / rates[1, TARGET_ROBOTS]["cpu"]
        print(f"{n_envs:>5} {robots:>6} {rate['cpu']:>18,.0f} {rate['wall']:>10,.0f} "
              f"{rate['tick_us']:>8,.0f} {ratio:>6.1f}x")
    target = rates[TARGET_E, TARGET_ROBOTS]["cpu"]
    print(f"target: {TARGET_RATE:,} robot-ticks/CPU s at E={TARGET_E}, {TARGET_ROBOTS} robots: "
          f"{target:,.0f} ({'met' if target >= TARGET_RATE else 'NOT met'})")

    costs = sensing_costs(TARGET_E, TARGET_ROBOTS, 3 if args.quick else 5)
    print(f"sensing alone, E={TARGET_E}, {TARGET_ROBOTS} robots, 24 rays each: numpy "
          f"{costs['numpy']:.2f} µs/robot, Box2D RayCast callbacks {costs['box2d']:.2f} µs/robot "
          f"({costs['box2d'] / costs['numpy']:.0f}x); readings agree to "
          f"{costs['max_difference']:.1e}")

    parts = tick_parts(TARGET_E, TARGET_ROBOTS, 300 if args.quick else 1000)
    rest = parts["tick"] - sum(parts[part] for part in TICK_PARTS)
    print(f"one tick, E={TARGET_E}, {TARGET_ROBOTS} robots: {parts['tick']:,.0f} µs: "
          + ", ".join(f"{part} {parts[part]:,.0f}" for part in TICK_PARTS)
          + f", the rest {rest:,.0f}")


if __name__ == "__main__":
    main()
