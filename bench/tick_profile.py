"""Where a paper-mode tick's time goes in the learner, against the tick it took.

    python -m bench.tick_profile [--algo dqn] [--ticks 1500]

Runs the learner in this process and one simulator process (one environment, 4 robots, one
update per tick, as the paper mode does) for one training episode, with wall-clock timers around
the learner's parts: receiving, reading and checking the Steps, acting, storing transitions,
writing and sending the Acts, replay sampling, the update, and waiting in poll for the
simulator. Printed per tick in µs with each part's share of the whole tick (the episode's wall
time over its ticks), so the rest is what no timer covers. The default run is the baseline; a
second run pins the two processes apart as `sims.pin_cpus` does (tether/affinity.py), on a
machine with the CPUs for it, and the ratio of their ticks per second is printed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import zmq

from learner import server
from learner.config import ExperimentConfig, load_config
from learner.dqn import DQN
from learner.records import read_records
from learner.replay import ReplayBuffer
from learner.run import learn
from learner.run_dir import ENDPOINT_FILE
from learner.server import LearnerServer
from learner.td3 import TD3
from learner.trainer import TrainingController
from tether.affinity import PinningError, Placement, pin, this_machine

ALGORITHMS = {"dqn": DQN, "td3": TD3}


class Timers:
    """Wall time per label of wrapped methods, counted from the episode's first action on."""

    def __init__(self) -> None:
        self.totals: Counter[str] = Counter()
        self.running = False

    def wrap(self, owner: object, name: str, label: str) -> None:
        original = getattr(owner, name)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                if self.running:
                    self.totals[label] += time.perf_counter() - start

        setattr(owner, name, timed)

    def start_at_first(self, owner: object, name: str) -> None:
        original = getattr(owner, name)

        def starting(*args, **kwargs):
            self.running = True
            return original(*args, **kwargs)

        setattr(owner, name, starting)


def instrument(algo: str) -> Timers:
    algorithm = ALGORITHMS[algo]
    timers = Timers()
    for owner, name, label in (
        (zmq.Poller, "poll", "waiting for the simulator (poll)"),
        (zmq.Socket, "recv_multipart", "receiving Steps (ZeroMQ)"),
        (LearnerServer, "_take", "reading + checking Steps"),
        (TrainingController, "_store", "storing transitions"),
        (algorithm, "act", "acting (forward, exploration)"),
        (server, "encode", "writing Acts"),
        (zmq.Socket, "send_multipart", "sending Acts (ZeroMQ)"),
        (ReplayBuffer, "sample", "replay sampling"),
        (algorithm, "update", "learning update"),
    ):
        timers.wrap(owner, name, label)
    timers.start_at_first(TrainingController, "actions")
    return timers


def start_simulator(run_dir: Path, cpus: frozenset[int] | None) -> subprocess.Popen:
    endpoint_file = run_dir / ENDPOINT_FILE
    while not endpoint_file.exists():
        time.sleep(0.05)
    simulator = subprocess.Popen([sys.executable, "-m", "tether", "sim", "--endpoint",
                                  endpoint_file.read_text().strip(), "--envs", "1"],
                                 stdout=subprocess.DEVNULL)
    if cpus:
        pin(simulator.pid, cpus)
    return simulator


def profile(config: ExperimentConfig, timers: Timers, cpus: Placement | None) -> tuple[int, float]:
    """One episode with the learner here and a simulator process; its ticks and wall time.
    With ``cpus`` the two are pinned as `sims.pin_cpus` pins them."""
    timers.totals.clear()
    timers.running = False
    everywhere = os.sched_getaffinity(0)
    if cpus:
        pin(0, cpus.learner)
    try:
        with tempfile.TemporaryDirectory(prefix="tether-profile-") as scratch:
            run_dir = Path(scratch) / "run"
            simulator: list[subprocess.Popen] = []
            starter = threading.Thread(target=lambda: simulator.append(
                start_simulator(run_dir, cpus and cpus.sims)))
            starter.start()
            learn(config, run_dir)
            starter.join()
            simulator[0].wait(timeout=60)
            (record,) = read_records(run_dir)
    finally:
        pin(0, frozenset(everywhere))
    return record["ticks"], record["wall_s"]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), default="dqn")
    parser.add_argument("--ticks", type=int, default=1500, help="ticks of the one episode")
    parser.add_argument("--quick", action="store_true", help="600 ticks")
    args = parser.parse_args(argv)
    ticks = 600 if args.quick else args.ticks
    config = load_config(f"configs/{args.algo}.yaml", {
        "episodes.count": 1, "world.max_ticks": ticks, "progress_bar": False,
        "message_log": False, "training.tensorboard": False, "training.device": "cpu"})
    timers = instrument(args.algo)
    runs = {"default": None}
    try:
        runs["sims.pin_cpus"] = this_machine(config.training.torch_threads)
    except PinningError as err:
        print(f"(no pinned run: {err})")
    columns = {}
    for name, cpus in runs.items():
        ticks, wall = profile(config, timers, cpus)
        parts = dict(timers.totals)
        parts["the rest (no timer)"] = wall - sum(parts.values())
        columns[name] = (ticks, wall, parts)
    print(f"tether paper-mode tick profile, {args.algo}, one episode of {ticks} ticks; the "
          f"baseline is the default run, µs a tick and share of the tick")
    print(f"{'':36s}" + "".join(f" {name:>22s}" for name in columns))
    print(f"{'ticks/s':36s}" + "".join(f" {t / w:22.0f}" for t, w, _ in columns.values()))
    labels = sorted(columns["default"][2], key=lambda label: -columns["default"][2][label])
    for label in labels:
        print(f"{label:36s}" + "".join(f" {p[label] / t * 1e6:15.0f} {p[label] / w:6.0%}"
                                       for t, w, p in columns.values()))
    if len(columns) == 2:
        (t0, w0, _), (t1, w1, _) = columns.values()
        print(f"pinned / default ticks/s: {(t1 / w1) / (t0 / w0):.2f}")


if __name__ == "__main__":
    main()
