"""Fuzzing (issue 5): bad messages against a running learner and a running simulator.

Every bad message must be answered with a typed Error of the expected code and echo, be
counted, and change nothing: the learner keeps training, and its fuzzed run ends with the same
checkpoints, bit for bit, as the same run without fuzzing; the simulator's worlds step on as if
nothing had been sent. A bounded version; bench/fuzz_bench.py sends 100,000 and more.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import zmq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.codec import TRANSPORT_LIMIT_BYTES, ProtocolError, decode, encode
from protocol.messages import Act, Error, Goodbye, Hello, Message, Welcome
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.vec_env import VecEnv
from tests.compare import assert_same_training
from tests.conftest import HANG_S, ROOT, wait_for
from tests.fake_learner import FakeLearner
from tests.fuzz_strategies import (
    BadMessage,
    LearnerView,
    SimView,
    bad_for_learner,
    bad_for_simulator,
    oversized,
    overwhelm,
    random_bytes,
    spoilt,
    truncated,
)

WAIT_MS = 10_000
"""An answer this late means the receiver hung: fail rather than wait."""
TRAINING = ["policy=ddqn", "message_log=false", "world.max_ticks=60", "episodes.robots=2",
            "episodes.count=3", "training.checkpoint_every_episodes=1", "training.tensorboard=false",
            "training.device=cpu", "progress_bar=false"]
"""DDQN through real processes, three short episodes, learning from the first one on."""
STRANGER = LearnerView(said_hello=False)


def fuzzing(examples: int):
    """Hypothesis settings that CI reproduces exactly."""
    return settings(max_examples=examples, database=None, deadline=None, derandomize=True,
                    suppress_health_check=list(HealthCheck))


class Peer:
    """A DEALER that sends bad messages to the learner, and what the learner knows of it."""

    def __init__(self, endpoint: str, view: LearnerView = STRANGER) -> None:
        self.socket = zmq.Context.instance().socket(zmq.DEALER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(endpoint)
        self.view = view

    def ask(self, message: Message) -> Message:
        self.socket.send(encode(message))
        return self._answer()

    def refused(self, bad: BadMessage) -> None:
        self.socket.send_multipart(list(bad.frames))
        _check_refusal(bad, self._answer())

    def close(self) -> None:
        self.socket.close(linger=0)

    def _answer(self) -> Message:
        assert self.socket.poll(WAIT_MS), "the learner did not answer"
        return decode(self.socket.recv())


def _check_refusal(bad: BadMessage, reply: Message) -> None:
    assert isinstance(reply, Error), f"{bad.what}: answered with {type(reply).__name__}"
    assert (reply.code, reply.seq) == (bad.code, bad.echo), f"{bad.what}: {reply}"


def fuzz_learner(peers: list[Peer], examples: int) -> int:
    """Send ``examples`` bad messages, each from one of ``peers``; returns how many were sent."""
    sent = 0

    @fuzzing(examples)
    @given(st.data())
    def send_one(data):
        nonlocal sent
        peer = data.draw(st.sampled_from(peers))
        peer.refused(data.draw(bad_for_learner(peer.view)))
        sent += 1

    send_one()
    return sent


def test_the_codec_refuses_every_spoilt_truncated_or_random_frame():
    @fuzzing(600)
    @given(st.one_of(spoilt(), truncated(), random_bytes))
    def refused(bad):
        try:
            decode(bad.frames[0])
        except ProtocolError as err:
            assert (err.code, err.seq) == (bad.code, bad.echo), f"{bad.what}: {err}"
            return
        raise AssertionError(f"{bad.what}: accepted")

    refused()


def _start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", *argv], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _finished(process: subprocess.Popen, what: str) -> None:
    out, _ = process.communicate(timeout=HANG_S)
    assert process.returncode == 0, f"{what} exited {process.returncode}:\n{out}"


def test_a_fuzzed_training_run_ends_bit_for_bit_as_one_without(learner_process, tmp_path):
    straight = _start(["tether", "run", "--run-dir", str(tmp_path / "straight"),
                       *[arg for pair in TRAINING for arg in ("--set", pair)]])
    learner, endpoint, run_dir = learner_process(*TRAINING)
    # Before the simulator joins, a peer takes episode 0 and gives it back: the simulator then
    # runs the episodes in the same order as without it. Meanwhile it claims other robots,
    # idles mid-episode, and so on.
    busy = Peer(endpoint)
    assert isinstance(busy.ask(Hello(sim_name="fuzz-busy", n_envs=1, pid=1)), Welcome)
    act = busy.ask(VecEnv(1, WorldSettings()).initial())
    assert isinstance(act, Act) and [(s.env, s.robots) for s in act.resets] == [(0, 2)]
    busy.view = LearnerView(said_hello=True, n_envs=1, next_seq=1, episode_robots=2)
    sent = fuzz_learner([busy], 60)
    assert isinstance(busy.ask(Goodbye(reason="fuzzed")), Goodbye)

    sim = _start(["tether", "sim", "--endpoint", endpoint, "--envs", "1", "--name", "sim-0"])
    records = run_dir / "episodes.jsonl"
    wait_for(lambda: records.exists() and records.stat().st_size > 0, sim, "the first record",
             deadline_s=60)  # from here on, the fuzzing and the training overlap
    idle = Peer(endpoint, LearnerView(said_hello=True, n_envs=3))
    assert isinstance(idle.ask(Hello(sim_name="fuzz-idle", n_envs=3, pid=2)), Welcome)
    strangers = [Peer(endpoint), Peer(endpoint)]  # they never say Hello
    sent += fuzz_learner([idle, *strangers], 300)
    strangers[0].refused(oversized())
    assert overwhelm(endpoint, WAIT_MS), "the learner kept a connection that sent an oversized frame"
    strangers[1].refused(oversized(extra=TRANSPORT_LIMIT_BYTES // 2))  # still serving
    sent += 2
    assert isinstance(idle.ask(Goodbye(reason="fuzzed")), Goodbye)
    for peer in (busy, idle, *strangers):
        peer.close()

    _finished(sim, "the simulator")
    assert learner.wait(timeout=HANG_S) == 0
    _finished(straight, "the run without fuzzing")
    stats = json.loads((run_dir / "stats.json").read_text())
    assert sum(n for key, n in stats.items() if key.startswith("errors.")) == sent
    assert not any(key.startswith("refused_by_sim") for key in stats)
    assert stats["episodes_finished"] == 3
    assert_same_training(tmp_path / "straight", run_dir, episodes=3)


def fuzz_simulator(learner: FakeLearner, view: SimView, examples: int) -> int:
    sent = 0

    @fuzzing(examples)
    @given(bad_for_simulator(view))
    def send_one(bad):
        nonlocal sent
        learner.router.send_multipart([learner.identity, *bad.frames])
        _check_refusal(bad, learner.receive())
        sent += 1

    send_one()
    return sent


def test_a_fuzzed_simulator_refuses_every_bad_reply_and_steps_on():
    learner = FakeLearner()
    try:
        assert isinstance(learner.receive(), Hello)
        sent = fuzz_simulator(learner, SimView(handshake=True), 100)
        envs = VecEnv(1, WorldSettings())
        assert encode(learner.ask(Welcome(run_id="fake", world=WorldSettings()))) == encode(envs.initial())
        sent += fuzz_simulator(learner, SimView(handshake=False, seq=0, rows=0), 100)
        acts = [Act(seq=0, actions=np.zeros((0, 2), np.float32), resets=(EpisodeSpec(0, 5, 2),)),
                Act(seq=1, actions=np.full((2, 2), 0.1, np.float32))]
        step = learner.ask(acts[0])
        assert encode(step) == encode(envs.apply(acts[0]))  # the worlds are as if nothing was sent
        sent += fuzz_simulator(learner, SimView(handshake=False, seq=1, rows=2), 200)
        learner.send(oversized().frames[0])
        _check_refusal(oversized(), learner.receive())
        assert encode(learner.ask(acts[1])) == encode(envs.apply(acts[1]))
        learner.send(b"\0" * (TRANSPORT_LIMIT_BYTES + 1))  # the simulator's libzmq hangs up ...
        learner.handshake()  # ... and it says Hello again
        learner.send(Goodbye(reason="done"))
        status, out, err = learner.finish()
        assert status == 0, err
        assert f"{sent + 1} bad messages from the learner answered with errors" in out
        assert "rejoined the learner 1 time\n" in out
    finally:
        learner.close()
