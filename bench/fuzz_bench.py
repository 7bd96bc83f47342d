"""A million bad messages from concurrent clients while the learner trains an honest simulator.

    python -m bench.fuzz_bench                                   # 1,000,000 messages
    python -m bench.fuzz_bench --messages 5000 --episodes 10     # the short form `make bench` runs

A DDQN run with one real `tether sim` is flooded by bad messages (tests/fuzz_strategies.py, the
strategies of tests/test_fuzz.py) from several clients at once: before the simulator joins, a
peer that holds an episode sends Steps that lie about it; then, while the simulator is served,
sessions that said Hello and strangers that never did send the rest, each with several messages
in flight. Every answer must be a typed Error with the expected code and echoed seq. The run
must then end bit for bit as the same run without fuzzing (run first, alone): its checkpoints,
replay memory and records, so nothing of a refused Step was stored. Last, a simulator takes its
share of bad replies (as tests/test_fuzz.py does, in its handshake and mid-episode).

Hypothesis draws each kind of sender's messages once, a pool of distinct examples; the clients
replay the pool in turn. A refused message changes nothing, so it is refused the same way every
time it is sent. Prints, per kind of sender, what was sent and how it was answered, the
learner's stats.json error counts (which must add up to what was sent), the rate of refusals,
and the fuzzed run's wall time against the straight run's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zmq
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from learner.records import read_records
from protocol.codec import TRANSPORT_LIMIT_BYTES, decode, encode
from protocol.messages import Act, Error, Goodbye, Hello, Message, Welcome
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.vec_env import VecEnv
from tests.compare import assert_same_training
from tests.conftest import wait_for, wait_for_file
from tests.fake_learner import FakeLearner
from tests.fuzz_strategies import (
    BadMessage,
    LearnerView,
    SimView,
    bad_for_learner,
    bad_for_simulator,
    oversized,
    overwhelm,
)

WAIT_MS = 10_000
"""No answer in this long is a hang."""
IN_FLIGHT = 16
"""Messages a client sends before it reads their answers (the learner answers each in turn)."""
SESSIONS = 12
"""Clients that said Hello (for 3 environments; the learner gives them no episode). The learner
reads at most one message per session before it answers the waiting Steps, so the simulator's
turn comes round however many flood it; more sessions, more refusals per turn ..."""
STRANGERS = 4
"""... and clients that never said Hello."""
BUSY_SHARE = 0.02
"""Of the messages, those the peer holding an episode sends before the simulator joins."""
TRAINING = ["policy=ddqn", "message_log=false", "world.max_ticks=400", "episodes.robots=2",
            "training.tensorboard=false",
            "training.device=cpu", "training.updates_per_env_tick=0.25", "progress_bar=false"]
"""DDQN, learning from the first episode on (an update every 4 ticks, so that the learner's turns
go round faster); `--episodes` sets how many, and a checkpoint is kept every tenth of them."""
SIM_WORLD = WorldSettings(max_ticks=1_000_000)
"""No time limit: the fuzzed simulator's episode runs for the whole of its part."""


@dataclass
class Tally:
    """How one kind of sender's bad messages were answered."""

    sent: int = 0
    errors: int = 0
    wrong: int = 0
    hangs: int = 0

    def check(self, bad: BadMessage, reply: Message | None) -> None:
        self.sent += 1
        if reply is None:
            self.hangs += 1
        elif isinstance(reply, Error) and (reply.code, reply.seq) == (bad.code, bad.echo):
            self.errors += 1
        else:
            self.wrong += 1
            print(f"  wrong answer to {bad.what}: {reply}", flush=True)

    def add(self, other: Tally) -> None:
        self.sent, self.errors = self.sent + other.sent, self.errors + other.errors
        self.wrong, self.hangs = self.wrong + other.wrong, self.hangs + other.hangs

    @property
    def clean(self) -> bool:
        return self.sent == self.errors


def draw(strategy: st.SearchStrategy, count: int, batch: int) -> list:
    """``count`` examples of ``strategy`` (hypothesis skips repeats, so perhaps a few fewer)."""
    drawn: list = []

    @seed(batch)
    @settings(max_examples=count, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def collect(example):
        drawn.append(example)

    collect()
    return drawn


def dealer(endpoint: str) -> zmq.Socket:
    socket = zmq.Context.instance().socket(zmq.DEALER)
    socket.setsockopt(zmq.LINGER, 0)
    socket.connect(endpoint)
    return socket


def receive(socket: zmq.Socket) -> Message | None:
    return decode(socket.recv()) if socket.poll(WAIT_MS) else None


def ask(socket: zmq.Socket, message: Message) -> Message | None:
    socket.send(encode(message))
    return receive(socket)


def flood(socket: zmq.Socket, pool: list[BadMessage], offset: int, quota: int,
          going: threading.Event | None = None) -> Tally:
    """Replay ``pool`` from ``offset`` until ``quota`` were sent (or ``going`` is cleared),
    ``IN_FLIGHT`` at a time; stops at the first hang, since later answers would be misread."""
    tally = Tally()
    while tally.sent < quota and not tally.hangs and (going is None or going.is_set()):
        window = [pool[(offset + tally.sent + k) % len(pool)]
                  for k in range(min(IN_FLIGHT, quota - tally.sent))]
        for bad in window:
            socket.send_multipart(list(bad.frames))
        for bad in window:
            tally.check(bad, receive(socket))
            if tally.hangs:
                break
    return tally


# --- the learner --------------------------------------------------------------------------------


def start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tether", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def finished(process: subprocess.Popen, what: str) -> None:
    out, _ = process.communicate(timeout=3600)
    if process.returncode:
        raise RuntimeError(f"{what} exited {process.returncode}:\n{out}")


def training(episodes: int) -> list[str]:
    sets = [*TRAINING, f"episodes.count={episodes}",
            f"training.checkpoint_every_episodes={max(1, episodes // 10)}"]
    return [arg for pair in sets for arg in ("--set", pair)]


def episodes_s(run_dir: Path) -> float:
    """The time the run's episodes took, from their records: the same measure in both runs."""
    return sum(record["wall_s"] for record in read_records(run_dir))


def take_an_episode(endpoint: str) -> zmq.Socket:
    """A peer that says Hello for one environment and is given the run's first episode (the
    simulator, joining after it leaves, then plays the episodes in the straight run's order)."""
    socket = dealer(endpoint)
    if not isinstance(ask(socket, Hello(sim_name="fuzz-busy", n_envs=1, pid=1)), Welcome):
        raise RuntimeError("the learner did not welcome the busy peer")
    act = ask(socket, VecEnv(1, WorldSettings()).initial())
    if not (isinstance(act, Act) and [(s.env, s.robots) for s in act.resets] == [(0, 2)]):
        raise RuntimeError(f"the busy peer was not given episode 0: {act}")
    return socket


def concurrent_clients(endpoint: str, pools: dict[str, list[BadMessage]], quota: int,
                       going: threading.Event) -> dict[str, Tally]:
    """``SESSIONS + STRANGERS`` clients, each in its thread, sending ``quota`` in all."""
    sockets = [(kind, dealer(endpoint)) for kind in ["session"] * SESSIONS + ["stranger"] * STRANGERS]
    for k, (kind, socket) in enumerate(sockets):
        if kind == "session" and not isinstance(
                ask(socket, Hello(sim_name=f"fuzz-session-{k}", n_envs=3, pid=10 + k)), Welcome):
            raise RuntimeError("the learner did not welcome a fuzzing session")
    results: list[tuple[str, Tally]] = []
    share = -(-quota // len(sockets))

    def client(k: int, kind: str, socket: zmq.Socket) -> None:
        results.append((kind, flood(socket, pools[kind], offset=k * 997, quota=share, going=going)))

    threads = [threading.Thread(target=client, args=(k, kind, socket))
               for k, (kind, socket) in enumerate(sockets)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    tallies = {"session": Tally(), "stranger": Tally()}
    for kind, tally in results:
        tallies[kind].add(tally)
    for kind, socket in sockets:
        if kind == "session":
            ask(socket, Goodbye(reason="fuzzed"))
        socket.close(linger=0)
    return tallies


def the_limits(endpoint: str) -> Tally:
    """Two frames over the message limit, answered; one over the transport's, which libzmq drops
    with its connection; and the learner still answers after it."""
    tally, socket = Tally(), dealer(endpoint)
    for extra in (1, TRANSPORT_LIMIT_BYTES // 2):
        socket.send(oversized(extra).frames[0], copy=False)
        tally.check(oversized(extra), receive(socket))
    if not overwhelm(endpoint, WAIT_MS):
        raise RuntimeError("the learner kept a connection that sent an oversized frame")
    socket.close(linger=0)
    return tally


def fuzz_training(scratch: Path, messages: int, episodes: int, pool_size: int) -> dict:
    straight_dir, fuzzed_dir = scratch / "straight", scratch / "fuzzed"
    finished(start(["run", "--run-dir", str(straight_dir), *training(episodes)]), "the straight run")

    learner = start(["learn", "--run-dir", str(fuzzed_dir), *training(episodes)])
    endpoint = wait_for_file(fuzzed_dir / "endpoint", learner, timeout=120)
    busy = take_an_episode(endpoint)
    drawing = time.perf_counter()
    pools = {"busy": draw(bad_for_learner(LearnerView(said_hello=True, n_envs=1, next_seq=1,
                                                      episode_robots=2)), pool_size, 0),
             "session": draw(bad_for_learner(LearnerView(said_hello=True, n_envs=3)), pool_size, 1),
             "stranger": draw(bad_for_learner(LearnerView(said_hello=False)), pool_size, 2)}
    drawing_s = time.perf_counter() - drawing
    tallies = {"busy": flood(busy, pools["busy"], 0, round(messages * BUSY_SHARE))}
    ask(busy, Goodbye(reason="fuzzed"))
    busy.close(linger=0)

    fuzzing = time.perf_counter()
    sim = start(["sim", "--endpoint", endpoint, "--envs", "1", "--name", "sim-0"])
    records = fuzzed_dir / "episodes.jsonl"
    wait_for(lambda: records.exists() and records.stat().st_size > 0, sim, "the first record",
             deadline_s=120)  # from here on the flood and the training overlap
    tallies["limits"] = the_limits(endpoint)
    going = threading.Event()
    going.set()
    watcher = threading.Thread(target=lambda: (sim.wait(), going.clear()), daemon=True)
    watcher.start()
    tallies |= concurrent_clients(endpoint, pools, messages - tallies["busy"].sent, going)
    overlapped = going.is_set()  # the clients sent their quota before the simulator finished
    fuzz_s = time.perf_counter() - fuzzing
    finished(sim, "the simulator")
    if learner.wait(timeout=600):
        raise RuntimeError(f"the learner exited {learner.returncode}: {learner.communicate()[0]}")
    assert_same_training(straight_dir, fuzzed_dir, episodes)
    stats = json.loads((fuzzed_dir / "stats.json").read_text())
    return {"tallies": tallies, "overlapped": overlapped, "drawing_s": drawing_s, "fuzz_s": fuzz_s,
            "straight_s": episodes_s(straight_dir), "fuzzed_s": episodes_s(fuzzed_dir),
            "pool_sizes": {k: len(v) for k, v in pools.items()},
            "errors": {k: n for k, n in stats.items() if k.startswith("errors.")},
            "episodes": stats["episodes_finished"]}


# --- the simulator ------------------------------------------------------------------------------


def fuzz_simulator(messages: int, batch_size: int = 1000) -> tuple[Tally, bool]:
    """Returns the tally and whether the simulator exited cleanly, its count matching."""
    tally, fake = Tally(), FakeLearner()
    try:
        fake.receive()  # its Hello
        _fuzz_sim_batch(fake, tally, SimView(handshake=True), max(1, messages // 20), batch=0)
        step = fake.ask(Welcome(run_id="bench", world=SIM_WORLD))
        step = fake.ask(Act(seq=step.seq, actions=np.zeros((0, 2), np.float32),
                            resets=(EpisodeSpec(env=0, seed=1, robots=4),)))
        batch = 1
        while tally.sent < messages and not tally.hangs:
            view = SimView(handshake=False, seq=step.seq, rows=len(step.obs))
            _fuzz_sim_batch(fake, tally, view, min(batch_size, messages - tally.sent), batch)
            step = fake.ask(Act(seq=step.seq, actions=np.zeros((len(step.obs), 2), np.float32)))
            batch += 1
        fake.send(b"\0" * (TRANSPORT_LIMIT_BYTES + 1))  # the simulator's libzmq hangs up ...
        fake.handshake(SIM_WORLD)  # ... and it rejoins
        fake.send(Goodbye(reason="bench done"))
        status, out, _ = fake.finish()
    finally:
        fake.close()
    counted = f"{tally.sent} bad messages from the learner answered with errors" in out
    return tally, status == 0 and counted


def _fuzz_sim_batch(fake: FakeLearner, tally: Tally, view: SimView, count: int, batch: int) -> None:
    for bad in draw(bad_for_simulator(view), count, batch):
        fake.router.send_multipart([fake.identity, *bad.frames])
        reply = None
        if fake.router.poll(WAIT_MS):
            fake.identity, payload = fake.router.recv_multipart()
            reply = decode(payload)
        tally.check(bad, reply)


# --- report -------------------------------------------------------------------------------------


def report(figures: dict, sim_tally: Tally, sim_clean: bool) -> bool:
    tallies: dict[str, Tally] = figures["tallies"]
    total = Tally()
    for tally in tallies.values():
        total.add(tally)
    print(f"{'sender':10s} {'sent':>9s} {'typed errors':>12s} {'wrong':>6s} {'hangs':>6s}")
    for kind, tally in [*tallies.items(), ("all", total)]:
        print(f"{kind:10s} {tally.sent:>9,d} {tally.errors:>12,d} {tally.wrong:>6d} {tally.hangs:>6d}")
    counted = sum(figures["errors"].values())
    print(f"learner stats.json: {', '.join(f'{k} {n:,}' for k, n in sorted(figures['errors'].items()))}; "
          f"{counted:,} in all, {'=' if counted == total.sent else '!='} {total.sent:,} sent")
    flooded = total.sent - tallies["busy"].sent - tallies["limits"].sent
    print(f"{flooded:,} sent by {SESSIONS + STRANGERS} concurrent clients in {figures['fuzz_s']:.0f} s "
          f"({flooded / figures['fuzz_s']:,.0f} refusals/s) while the simulator was served"
          f"{'' if figures['overlapped'] else ' (it finished first: raise --episodes)'}; "
          f"hypothesis drew {sum(figures['pool_sizes'].values()):,} distinct messages in "
          f"{figures['drawing_s']:.0f} s, replayed")
    print(f"the fuzzed run finished {figures['episodes']} episodes, bit for bit as the straight run; "
          f"its episodes took "
          f"{figures['fuzzed_s']:.0f} s against {figures['straight_s']:.0f} s without the flood "
          f"(x{figures['fuzzed_s'] / figures['straight_s']:.2f})")
    print(f"simulator: {sim_tally.sent:,} bad replies, {sim_tally.errors:,} typed errors, "
          f"{sim_tally.wrong} wrong, {sim_tally.hangs} hangs; exit status 0 and its count of "
          f"refusals matches: {sim_clean}")
    return (total.clean and counted == total.sent and figures["overlapped"]
            and sim_tally.clean and sim_clean)


def main(argv: list[str] | None = None) -> bool:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=1_000_000, help="bad messages to the learner")
    parser.add_argument("--episodes", type=int, default=300,
                        help="episodes of the training run (it must outlast the flood)")
    parser.add_argument("--pool", type=int, default=3000, help="distinct messages per kind of sender")
    parser.add_argument("--sim-messages", type=int, default=5000, help="bad replies to a simulator")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    print(f"tether fuzz bench: {args.messages:,} bad messages to a learner training DDQN for "
          f"{args.episodes} episodes, {args.sim_messages:,} to a simulator", flush=True)
    with tempfile.TemporaryDirectory(prefix="tether-fuzz-") as scratch:
        figures = fuzz_training(Path(scratch), args.messages, args.episodes, args.pool)
    sim_tally, sim_clean = fuzz_simulator(args.sim_messages)
    survived = report(figures, sim_tally, sim_clean)
    print(f"survived: {survived}; wall time {time.perf_counter() - started:.0f} s")
    return survived


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
