"""Where a paper-mode tick's time goes in the learner, against the tick it took.

    python -m bench.tick_profile [--algo dqn] [--ticks 1500]

Runs the learner in this process and one simulator process (one environment, 4 robots, one
update per tick, as the paper mode does) for one training episode, with wall-clock timers around
the learner's parts: receiving, reading and checking the Steps, acting, storing transitions,
writing and sending the Acts, replay sampling, the update, and waiting in poll for the
simulator. Printed
per tick in µs with each part's share; the baseline is the episode's whole tick (its wall time
over its ticks), so the rest is what no timer covers.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import zmq

from learner import server
from learner.config import load_config
from learner.dqn import DQN
from learner.records import read_records
from learner.replay import ReplayBuffer
from learner.run import learn
from learner.run_dir import ENDPOINT_FILE
from learner.server import LearnerServer
from learner.td3 import TD3
from learner.trainer import TrainingController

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


def start_simulator(run_dir: Path) -> subprocess.Popen:
    endpoint_file = run_dir / ENDPOINT_FILE
    while not endpoint_file.exists():
        time.sleep(0.05)
    return subprocess.Popen([sys.executable, "-m", "sim_server", "--endpoint",
                             endpoint_file.read_text().strip(), "--envs", "1"],
                            stdout=subprocess.DEVNULL)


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
    with tempfile.TemporaryDirectory(prefix="tether-profile-") as scratch:
        run_dir = Path(scratch) / "run"
        simulator: list[subprocess.Popen] = []
        starter = threading.Thread(target=lambda: simulator.append(start_simulator(run_dir)))
        starter.start()
        learn(config, run_dir)
        starter.join()
        simulator[0].wait(timeout=60)
        (record,) = read_records(run_dir)
    ticks, wall = record["ticks"], record["wall_s"]
    print(f"tether paper-mode tick profile, {args.algo}: {ticks} ticks, {ticks / wall:.0f} "
          f"ticks/s, {wall / ticks * 1e6:.0f} µs a tick (the baseline: 100 %)")
    print(f"{'where the learner spends a tick':36s} {'µs':>6s} {'share':>6s}")
    parts = sorted(timers.totals.items(), key=lambda item: -item[1])
    parts.append(("the rest (no timer)", wall - sum(timers.totals.values())))
    for label, seconds in parts:
        print(f"{label:36s} {seconds / ticks * 1e6:6.0f} {seconds / wall:6.0%}")

if __name__ == "__main__":
    main()
