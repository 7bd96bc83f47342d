"""A flood of bad messages against a running learner and a running simulator: they must survive it.

    python -m bench.fuzz_bench                      # 100,000 messages, ~4 min on 2 loaded cores
    python -m bench.fuzz_bench --messages 5000      # the short form `make bench` runs, ~15 s

Sends hypothesis-generated bad messages (tests/fuzz_strategies.py, the strategies of
tests/test_fuzz.py), 95 % to a running `tether learn` (from a session without episodes and from
two peers that never said Hello) and 5 % to a running `tether sim` (in its handshake
and mid-episode), plus frames over the codec's size limit and one over the transport's. Every
answer must be a typed Error with the expected code and echoed seq. Prints, per receiver, the
messages sent, the typed errors received, wrong answers, hangs and crashes (all 0 when it
survives), and the rate of bad-message round trips against the rate of valid ones (a Step and
its Act) measured in the same run, batch by batch; then the learner's stats.json error counts,
which must add up to what was sent. Rates count round-trip time only, not hypothesis's
generation of the messages (shown apart).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zmq
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from protocol.codec import TRANSPORT_LIMIT_BYTES, decode, encode
from protocol.messages import Act, Error, Goodbye, Hello, Message, Welcome
from protocol.world import EpisodeSpec, WorldSettings
from tests.fake_learner import FakeLearner
from tests.fuzz_strategies import (
    BadMessage,
    LearnerView,
    SimView,
    bad_for_learner,
    bad_for_simulator,
    make_step,
    oversized,
    overwhelm,
)

WAIT_MS = 10_000
"""No answer in this long is a hang."""
BATCH = 1000
"""Messages drawn per hypothesis run; each batch has its own seed, so a run is reproducible."""
VALID_PER_BATCH = 200
"""Valid round trips timed after each batch: the baseline, under the same load."""
SIM_SHARE = 0.05
LEARNER_SETS = ["policy=baseline", "sims.processes=3", "message_log=false", "progress_bar=false"]
"""A learner that never starts an episode: it waits for three simulators, and at most two of
our peers say Hello, so a fuzzing peer's Steps can only ever be wrong."""
WORLD = WorldSettings(max_ticks=1_000_000)
"""No time limit: the simulator's episode runs for the whole bench."""


@dataclass
class Tally:
    """What one receiver did with the bad messages, and the time their round trips took."""

    sent: int = 0
    errors: int = 0
    wrong: int = 0
    hangs: int = 0
    bad_s: float = 0.0
    valid: int = 0
    valid_s: float = 0.0
    drawing_s: float = 0.0

    def check(self, bad: BadMessage, reply: Message | None, seconds: float) -> None:
        self.sent += 1
        self.bad_s += seconds
        if reply is None:
            self.hangs += 1
        elif isinstance(reply, Error) and (reply.code, reply.seq) == (bad.code, bad.echo):
            self.errors += 1
        else:
            self.wrong += 1
            print(f"  wrong answer to {bad.what}: {reply}", flush=True)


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


def round_trip(socket: zmq.Socket, frames: list[bytes], receive) -> tuple[Message | None, float]:
    started = time.perf_counter()
    socket.send_multipart(frames)
    reply = receive()
    return reply, time.perf_counter() - started


# --- the learner --------------------------------------------------------------------------------


class LearnerPeers:
    """A valid simulator session for the baseline, and the fuzzing peers."""

    def __init__(self, endpoint: str) -> None:
        self.context = zmq.Context.instance()
        self.valid = self._dealer(endpoint)
        self.seq = 0
        assert isinstance(self._ask(self.valid, Hello(sim_name="bench-valid", n_envs=1, pid=1)), Welcome)
        session = self._dealer(endpoint)
        assert isinstance(self._ask(session, Hello(sim_name="bench-fuzz", n_envs=2, pid=2)), Welcome)
        self.fuzzing = [(session, LearnerView(said_hello=True, n_envs=2)),
                        (self._dealer(endpoint), LearnerView(said_hello=False)),
                        (self._dealer(endpoint), LearnerView(said_hello=False))]

    def valid_round_trip(self) -> float:
        step = make_step(self.seq, [0], [0], [0], self.seq)
        started = time.perf_counter()
        act = self._ask(self.valid, step)
        seconds = time.perf_counter() - started
        assert isinstance(act, Act) and act.seq == self.seq and not act.resets, act
        self.seq += 1
        return seconds

    def close(self) -> None:
        for socket in (self.valid, *(peer for peer, _ in self.fuzzing)):
            socket.close(linger=0)

    def _dealer(self, endpoint: str) -> zmq.Socket:
        dealer = self.context.socket(zmq.DEALER)
        dealer.setsockopt(zmq.LINGER, 0)
        dealer.connect(endpoint)
        return dealer

    @staticmethod
    def _ask(socket: zmq.Socket, message: Message) -> Message | None:
        socket.send(encode(message))
        return receive(socket)


def receive(socket: zmq.Socket) -> Message | None:
    return decode(socket.recv()) if socket.poll(WAIT_MS) else None


def fuzz_learner(endpoint: str, messages: int) -> Tally:
    tally, peers = Tally(), LearnerPeers(endpoint)
    try:
        batch = 0
        while tally.sent < messages and not tally.hangs:
            socket, view = peers.fuzzing[batch % len(peers.fuzzing)]  # the peers take turns
            started = time.perf_counter()
            examples = draw(bad_for_learner(view), min(BATCH, messages - tally.sent), batch)
            tally.drawing_s += time.perf_counter() - started
            for bad in examples:
                tally.check(bad, *round_trip(socket, list(bad.frames), lambda s=socket: receive(s)))
            tally.valid_s += sum(peers.valid_round_trip() for _ in range(VALID_PER_BATCH))
            tally.valid += VALID_PER_BATCH
            batch += 1
        stranger = peers.fuzzing[1][0]
        for _ in range(2):  # counted, not timed: their cost is moving 64 MiB
            stranger.send(oversized().frames[0], copy=False)
            tally.check(oversized(), receive(stranger), 0.0)
        if not overwhelm(endpoint, WAIT_MS):
            raise RuntimeError("the learner kept a connection that sent an oversized frame")
        peers.valid_round_trip()  # still serving
    finally:
        peers.close()
    return tally


def start_learner(run_dir: Path) -> tuple[subprocess.Popen, str]:
    argv = [sys.executable, "-m", "tether", "learn", "--run-dir", str(run_dir)]
    for pair in LEARNER_SETS:
        argv += ["--set", pair]
    learner = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    endpoint = run_dir / "endpoint"
    deadline = time.monotonic() + 60
    while not endpoint.exists():
        if learner.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"the learner did not start: {learner.stderr.read()}")
        time.sleep(0.05)
    return learner, endpoint.read_text().strip()


def stop_learner(learner: subprocess.Popen, run_dir: Path) -> tuple[bool, dict[str, int]]:
    """Whether it was still running (no crash), and its stats once SIGTERM has unwound it."""
    alive = learner.poll() is None
    learner.send_signal(signal.SIGTERM)
    learner.wait(timeout=60)
    stats = json.loads((run_dir / "stats.json").read_text())
    return alive, {k: n for k, n in stats.items() if k.startswith("errors.")}


# --- the simulator ------------------------------------------------------------------------------


def fuzz_simulator(messages: int) -> tuple[Tally, bool]:
    """Returns the tally and whether the simulator exited cleanly, its counts matching."""
    tally, fake = Tally(), FakeLearner()
    try:
        fake.receive()  # its Hello
        _fuzz_sim_batch(fake, tally, SimView(handshake=True), max(1, messages // 20), batch=0)
        step = fake.ask(Welcome(run_id="bench", world=WORLD))
        step = fake.ask(Act(seq=step.seq, actions=np.zeros((0, 2), np.float32),
                            resets=(EpisodeSpec(env=0, seed=1, robots=4),)))
        batch = 1
        while tally.sent < messages and not tally.hangs:
            view = SimView(handshake=False, seq=step.seq, rows=len(step.obs))
            _fuzz_sim_batch(fake, tally, view, min(BATCH, messages - tally.sent), batch)
            step = _valid_sim_turns(fake, tally, step)
            batch += 1
        for _ in range(2):  # counted, not timed
            fake.send(oversized().frames[0])
            tally.check(oversized(), _sim_answer(fake), 0.0)
        fake.send(b"\0" * (TRANSPORT_LIMIT_BYTES + 1))  # the simulator's libzmq hangs up ...
        fake.handshake(WORLD)  # ... and it rejoins
        fake.send(Goodbye(reason="bench done"))
        status, out, _ = fake.finish()
    finally:
        fake.close()
    counted = f"{tally.sent} bad messages from the learner answered with errors" in out
    return tally, status == 0 and counted


def _fuzz_sim_batch(fake: FakeLearner, tally: Tally, view: SimView, count: int, batch: int) -> None:
    started = time.perf_counter()
    examples = draw(bad_for_simulator(view), count, batch)
    tally.drawing_s += time.perf_counter() - started
    for bad in examples:
        reply, seconds = round_trip(fake.router, [fake.identity, *bad.frames], lambda: _sim_answer(fake))
        tally.check(bad, reply, seconds)


def _valid_sim_turns(fake: FakeLearner, tally: Tally, step):
    for _ in range(VALID_PER_BATCH):
        started = time.perf_counter()
        step = fake.ask(Act(seq=step.seq, actions=np.zeros((len(step.obs), 2), np.float32)))
        tally.valid_s += time.perf_counter() - started
        tally.valid += 1
    return step


def _sim_answer(fake: FakeLearner) -> Message | None:
    if not fake.router.poll(WAIT_MS):
        return None
    fake.identity, payload = fake.router.recv_multipart()
    return decode(payload)


# --- report -------------------------------------------------------------------------------------


def report(name: str, tally: Tally, crashes: int) -> None:
    bad_rate = tally.sent / tally.bad_s
    valid_rate = tally.valid / tally.valid_s
    print(f"{name:9s} {tally.sent:>8d} {tally.errors:>12d} {tally.wrong:>6d} {tally.hangs:>6d} "
          f"{crashes:>8d} {bad_rate:>8.0f} {valid_rate:>9.0f} {bad_rate / valid_rate:>6.2f} "
          f"{tally.drawing_s:>8.0f}", flush=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=100_000, help="bad messages in all")
    parser.add_argument("--quick", action="store_true", help="a fifth of the messages")
    args = parser.parse_args(argv)
    messages = args.messages // 5 if args.quick else args.messages
    to_sim = max(1, round(messages * SIM_SHARE))
    started = time.perf_counter()
    print(f"tether fuzz bench: {messages:,} bad messages, {messages - to_sim:,} to a learner, "
          f"{to_sim:,} to a simulator")
    with tempfile.TemporaryDirectory(prefix="tether-fuzz-") as scratch:
        run_dir = Path(scratch) / "run"
        learner, endpoint = start_learner(run_dir)
        try:
            learner_tally = fuzz_learner(endpoint, messages - to_sim)
        finally:
            alive, errors = stop_learner(learner, run_dir)
    sim_tally, sim_clean = fuzz_simulator(to_sim)
    print(f"{'receiver':9s} {'sent':>8s} {'typed errors':>12s} {'wrong':>6s} {'hangs':>6s} "
          f"{'crashes':>8s} {'bad/s':>8s} {'valid/s':>9s} {'ratio':>6s} {'drawing s':>8s}")
    report("learner", learner_tally, crashes=0 if alive else 1)
    report("simulator", sim_tally, crashes=0 if sim_clean else 1)
    counted = sum(errors.values())
    print(f"learner stats.json: {', '.join(f'{k} {n}' for k, n in sorted(errors.items()))}; "
          f"{counted} in all, {'=' if counted == learner_tally.sent else '!='} {learner_tally.sent} sent")
    print(f"simulator: exit status 0 and its count of refusals matches: {sim_clean}")
    print(f"wall time {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
