"""The protocol version is agreed in the handshake: a simulator that speaks version 3 is served
version 3, a version-2 simulator (one from before version 3) is still served version 2 and a
version-1 simulator (one from before version 2, or an outside implementation) version 1, all in
one training run over real processes and sockets; and the logs of every version, including one
written before version 2 existed, pass `tether replay verify`."""

from __future__ import annotations

import json
import subprocess
import sys

import zmq

from learner.records import read_records
from protocol.codec import decode, encode, frame_version
from protocol.log import MessageLogReader
from protocol.messages import Act, Error, Goodbye, Hello, Step, Welcome
from protocol.world import WorldSettings
from tests.conftest import HANG_S, ROOT, tether
from tests.fake_learner import FakeLearner

TRAINING = ["policy=ddqn", "world.max_ticks=30", "episodes.robots=2", "episodes.count=6",
            "sims.processes=3", "training.tensorboard=false", "training.device=cpu",
            "progress_bar=false"]
V1_LOG = ROOT / "tests" / "data" / "messages-v1.tlog"
"""A learner's log of a 2-episode run written by tether before protocol version 2."""
WAIT_MS = 30_000


def _sim(endpoint: str, name: str, *options: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tether", "sim", "--endpoint", endpoint, "--envs", "1",
                             "--name", name, *options], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _refused_hello(endpoint: str) -> Error:
    """The learner's answer to a Hello that offers no version it speaks."""
    dealer = zmq.Context.instance().socket(zmq.DEALER)
    dealer.setsockopt(zmq.LINGER, 0)
    dealer.connect(endpoint)
    try:
        dealer.send(encode(Hello(sim_name="from-the-future", n_envs=1, pid=1, versions=(7, 9))))
        assert dealer.poll(WAIT_MS), "the learner did not answer"
        return decode(dealer.recv())
    finally:
        dealer.close(linger=0)


def test_a_version_3_a_version_2_and_a_version_1_simulator_train_in_one_run(learner_process, tmp_path):
    learner, endpoint, run_dir = learner_process(*TRAINING)
    refusal = _refused_hello(endpoint)
    assert isinstance(refusal, Error) and refusal.code == "version", refusal
    sim_log = tmp_path / "sim-new.tlog"
    sims = {"sim-new": _sim(endpoint, "sim-new", "--message-log", str(sim_log)),
            "sim-v2": _sim(endpoint, "sim-v2", "--protocol", "2"),
            "sim-old": _sim(endpoint, "sim-old", "--protocol", "1")}
    outputs = {}
    for name, sim in sims.items():
        outputs[name], _ = sim.communicate(timeout=HANG_S)
        assert sim.returncode == 0, f"{name}:\n{outputs[name]}"
    assert "protocol v3" in outputs["sim-new"] and "protocol v1" in outputs["sim-old"]
    assert "protocol v2" in outputs["sim-v2"]
    assert learner.wait(timeout=HANG_S) == 0

    records = read_records(run_dir)
    assert len(records) == 6 and {r["sim"] for r in records} == set(sims)
    stats = json.loads((run_dir / "stats.json").read_text())
    assert stats["errors.version"] == 1 and sum(k.startswith("errors.") for k in stats) == 1

    # The new simulator offered every version and was told 3; its Steps and Acts are version 3.
    with MessageLogReader(sim_log) as log:
        talk = [(record.direction, record.data) for record in log]
    hello, welcome = decode(talk[0][1]), decode(talk[1][1])
    assert hello.versions == (1, 2, 3) and welcome.version == 3
    assert {frame_version(data) for _, data in talk[2:-1]} == {3}
    # In the learner's log the older simulators' frames are all of their version, the Acts'
    # resets in version 2's 40-byte records, byte for byte as before version 3.
    versions: dict[str, set[int]] = {}
    names: dict[bytes, str] = {}
    with MessageLogReader(run_dir / "messages.tlog") as log:
        for record in log:
            message = decode(record.data)
            if isinstance(message, Hello):
                names[record.peer] = message.sim_name
            elif isinstance(message, Step | Act):
                versions.setdefault(names[record.peer], set()).add(frame_version(record.data))
                if isinstance(message, Act) and frame_version(record.data) == 2:
                    assert len(record.data) == 20 + 8 * len(message.actions) + 40 * len(message.resets)
    assert versions == {"sim-new": {3}, "sim-v2": {2}, "sim-old": {1}}

    report = json.loads(tether("replay", "verify", str(run_dir / "messages.tlog")).stdout)
    assert report["ok"] and report["simulators"] == 4, report  # the refused peer: no Steps
    assert report["steps_compared"] >= sum(r["ticks"] + 1 for r in records)  # and idle Steps
    assert json.loads(tether("replay", "verify", str(sim_log)).stdout)["ok"]


def test_a_log_written_before_version_2_still_verifies():
    assert MessageLogReader(V1_LOG).header["protocol_version"] == 1
    report = json.loads(tether("replay", "verify", str(V1_LOG)).stdout)
    assert report == {"ok": True, "simulators": 1, "steps_compared": 14, "observations_compared": 52,
                      "mismatches": []}
    welcome = next(decode(r.data) for r in MessageLogReader(V1_LOG) if isinstance(decode(r.data), Welcome))
    assert welcome.version == 1


def test_a_welcome_of_a_version_not_offered_is_refused():
    learner = FakeLearner("--protocol", "1")
    try:
        hello = learner.receive()
        assert isinstance(hello, Hello) and hello.versions == (1,)
        assert b"versions" not in encode(hello)  # byte for byte a version-1 Hello
        refusal = learner.ask(Welcome(run_id="fake", world=WorldSettings(), version=2))
        assert isinstance(refusal, Error) and refusal.code == "version", refusal
        step = learner.ask(Welcome(run_id="fake", world=WorldSettings()))
        assert isinstance(step, Step) and frame_version(encode(step)) == 1
        learner.send(Goodbye(reason="done"))
        status, out, err = learner.finish()
        assert status == 0 and "protocol v1; 1 bad message from the learner" in out, err
    finally:
        learner.close()
