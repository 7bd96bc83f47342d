"""Integration: real learner and simulator processes over loopback TCP."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from dataclasses import replace
from urllib.parse import urlsplit

import msgpack
import numpy as np
import pytest
import zmq

from learner.records import read_events, read_records
from protocol.codec import decode, encode
from protocol.log import MessageLogReader, MessageLogWriter
from protocol.messages import PROTOCOL_VERSION, Act, EnvStatus, Error, Goodbye, Hello, Step, Welcome
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.vec_env import VecEnv
from tests.conftest import HANG_S, ROOT, tether, wait_for_file
from tests.fake_learner import FakeLearner
from tests.observe import wait_for_event, wait_until_mid_episode

SHORT = ["--set", "world.max_ticks=150", "--set", "episodes.robots=3"]


@pytest.fixture(scope="module")
def two_sim_run(tmp_path_factory):
    """One `tether run` with two simulator processes of two environments each."""
    run_dir = tmp_path_factory.mktemp("pipeline") / "run"
    tether("run", "--run-dir", str(run_dir), *SHORT, "--set", "episodes.count=6",
           "--set", "sims.processes=2", "--set", "sims.envs=2")
    return run_dir


def test_run_records_every_episode_from_both_simulators(two_sim_run):
    records = read_records(two_sim_run)
    assert sorted(r["episode"] for r in records) == list(range(6))
    assert {r["sim"] for r in records} == {"sim-0", "sim-1"}
    assert all(1 <= r["ticks"] <= 150 and r["robots"] == 3 for r in records)
    assert all(r["success"] or r["ticks"] == 150 for r in records)
    summary = json.loads((two_sim_run / "summary.json").read_text())
    assert summary["episodes"] == 6
    stats = json.loads((two_sim_run / "stats.json").read_text())
    assert stats["episodes_finished"] == 6 and not any(k.startswith("errors") for k in stats)
    # The serving clock holds the waits for the simulators and the learner's own work.
    assert 0 < stats["waiting_s"] < stats["serving_s"]


def test_replay_verify_passes_on_the_two_simulator_log(two_sim_run):
    report = json.loads(tether("replay", "verify", str(two_sim_run / "messages.tlog")).stdout)
    assert report["ok"] and report["simulators"] == 2
    assert report["steps_compared"] > 100 and report["observations_compared"] > 300


def test_replay_verify_catches_a_changed_observation(two_sim_run, tmp_path):
    source = MessageLogReader(two_sim_run / "messages.tlog")
    tampered_path = tmp_path / "tampered.tlog"
    changed = False
    with MessageLogWriter(tampered_path, source.header) as tampered:
        for record in source:
            data = record.data
            message = decode(data)
            if not changed and isinstance(message, Step) and len(message.obs) and message.seq > 20:
                obs = message.obs.copy()
                obs[0, 4] += np.float32(1e-3)
                data = encode(replace(message, obs=obs))
                changed = True
            tampered.write(record.direction, record.peer, data)
    result = tether("replay", "verify", str(tampered_path), check=False)
    assert result.returncode == 1
    assert "differs in obs" in result.stdout


def test_replay_reads_past_the_bad_frames_a_learner_logged(two_sim_run, tmp_path):
    source = MessageLogReader(two_sim_run / "messages.tlog")
    with_garbage = tmp_path / "garbage.tlog"
    with MessageLogWriter(with_garbage, source.header) as log:
        log.write("in", b"prober", b"\xc1 not msgpack")  # what a fuzzing peer leaves in the log
        for record in source:
            log.write(record.direction, record.peer, record.data)
    info = json.loads(tether("replay", "info", str(with_garbage)).stdout)
    assert info["messages"]["Unreadable"] == 1 and len(info["episodes"]) == 6
    assert json.loads(tether("replay", "verify", str(with_garbage)).stdout)["ok"]


def test_replay_info_and_render(two_sim_run, tmp_path):
    info = json.loads(tether("replay", "info", str(two_sim_run / "messages.tlog")).stdout)
    assert len(info["episodes"]) == 6 and all(e["finished"] for e in info["episodes"])
    assert {e["sim"] for e in info["episodes"]} == {"sim-0", "sim-1"}
    out = tmp_path / "episode.png"
    tether("replay", "render", str(two_sim_run / "messages.tlog"), "--episode", "2", "--out", str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_eval_prints_a_json_summary(tmp_path):
    result = tether("eval", "--policy", "baseline", "--robots", "4", "--episodes", "4",
                    "--run-dir", str(tmp_path / "eval"))
    summary = json.loads(result.stdout)
    assert summary["episodes"] == 4
    assert summary["success_rate"] == summary["successes"] / 4
    assert summary["successes"] >= 3 and 0 < summary["mean_ticks"] < 4500


def test_malformed_messages_get_typed_errors_and_the_learner_keeps_serving(learner_process):
    process, endpoint, run_dir = learner_process(
        "episodes.count=1", "episodes.robots=2", "world.max_ticks=30")
    context = zmq.Context.instance()
    dealer = context.socket(zmq.DEALER)
    dealer.setsockopt(zmq.LINGER, 0)
    dealer.connect(endpoint)

    def ask(payload: bytes):
        dealer.send(payload)
        if not dealer.poll(10_000):
            raise AssertionError("learner did not answer")
        return decode(dealer.recv())

    step = VecEnv(1, WorldSettings()).initial()
    hello = Hello(sim_name="probe", n_envs=1, pid=os.getpid())
    bad_version = msgpack.packb({"v": PROTOCOL_VERSION + 1, "type": "hello", "sim_name": "p",
                                 "n_envs": 1, "pid": 1})
    for payload, code in [
        (b"\xc1 not msgpack", "malformed"),
        (encode(step), "unknown_peer"),
        (bad_version, "version"),
    ]:
        reply = ask(payload)
        assert isinstance(reply, Error) and reply.code == code
    welcome = ask(encode(hello))
    assert isinstance(welcome, Welcome) and welcome.world.max_ticks == 30
    assert ask(encode(replace(step, seq=7))).code == "out_of_turn"
    assert ask(encode(VecEnv(2, welcome.world).initial())).code == "bad_field"
    envs = VecEnv(1, welcome.world)
    step = envs.initial()
    ticks = 0
    while True:  # the learner still serves a whole episode after all that
        reply = ask(encode(step))
        if isinstance(reply, Goodbye):
            break
        assert isinstance(reply, Act)
        step = envs.apply(reply)
        ticks += 1
    assert process.wait(timeout=HANG_S) == 0
    assert ticks >= 2
    stats = json.loads((run_dir / "stats.json").read_text())
    for code in ("malformed", "unknown_peer", "version", "out_of_turn", "bad_field"):
        assert stats[f"errors.{code}"] == 1
    assert stats["episodes_finished"] == 1


@pytest.fixture
def simulator_socket(learner_process):
    """A hand-driven simulator: (learner process, run dir, connect(name) -> ask)."""
    context = zmq.Context.instance()
    sockets = []

    def start(*sets):
        process, endpoint, run_dir = learner_process(*sets)

        def connect(name: str):
            dealer = context.socket(zmq.DEALER)
            dealer.setsockopt(zmq.LINGER, 0)
            dealer.connect(endpoint)
            sockets.append(dealer)

            def ask(message):
                dealer.send(encode(message))
                assert dealer.poll(10_000), "learner did not answer"
                return decode(dealer.recv())

            assert isinstance(ask(Hello(sim_name=name, n_envs=1, pid=os.getpid())), Welcome)
            return ask

        return process, run_dir, connect

    yield start
    for dealer in sockets:
        dealer.close()


def test_a_silent_simulators_episode_is_handed_out_again(simulator_socket):
    process, run_dir, connect = simulator_socket("episodes.count=1", "idle_timeout_s=1")
    (spec,) = connect("silent")(VecEnv(1, WorldSettings()).initial()).resets
    wait_for_event(run_dir, "episode_aborted", process, sim="silent", episode=0)  # dropped
    (again,) = connect("next")(VecEnv(1, WorldSettings()).initial()).resets
    assert again.seed == spec.seed
    process.terminate()
    process.wait(timeout=HANG_S)
    stats = json.loads((run_dir / "stats.json").read_text())
    assert stats["episodes_aborted"] == 1


def test_an_episode_refused_by_its_simulator_is_handed_out_again(simulator_socket):
    process, run_dir, connect = simulator_socket("episodes.count=1", "world.max_ticks=5")

    ask_first = connect("first")
    act = ask_first(VecEnv(1, WorldSettings()).initial())
    (spec,) = act.resets
    bye = ask_first(Error(code="bad_field", detail="act.actions: nonsense", seq=act.seq))
    assert isinstance(bye, Goodbye)
    (again,) = connect("second")(VecEnv(1, WorldSettings()).initial()).resets
    assert again.seed == spec.seed
    process.terminate()
    process.wait(timeout=HANG_S)
    stats = json.loads((run_dir / "stats.json").read_text())
    assert stats["refused_by_sim.bad_field"] == 1 and stats["episodes_aborted"] == 1


def _free_endpoint() -> str:
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{probe.getsockname()[1]}"


def test_simulator_without_learner_exits_with_a_clear_message():
    result = tether("sim", "--endpoint", _free_endpoint(), "--reply-timeout", "1", "--rejoin", "0",
                    check=False, timeout=HANG_S)
    assert result.returncode == 2
    assert "no answer" in result.stderr and "not rejoining" in result.stderr
    assert "Traceback" not in result.stderr


def test_simulator_gives_up_rejoining_when_its_budget_is_spent():
    endpoint = _free_endpoint()
    started = time.monotonic()
    result = tether("sim", "--endpoint", endpoint, "--reply-timeout", "0.5", "--rejoin", "2",
                    check=False, timeout=HANG_S)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert time.monotonic() - started >= 2.5  # the first wait, then the whole budget
    gave_up = re.search(r"no answer from (\S+) in 0.5 s; gave up after ([\d.]+) s and (\d+) "
                        r"attempts to rejoin", result.stderr)
    assert gave_up, result.stderr
    assert gave_up[1] == endpoint and 2.0 <= float(gave_up[2]) < 3.0
    assert int(gave_up[3]) == 3  # after 0.25 s, then 0.5 s of backoff, then what is left


def test_two_simulators_started_without_names_share_the_run(learner_process):
    """The learner takes a Hello from a name it knows for a restart and drops the old session;
    default names are unique, so two default simulators do not keep replacing each other."""
    process, endpoint, run_dir = learner_process(
        "episodes.count=2", "episodes.robots=2", "world.max_ticks=30", "sims.processes=2")
    sims = [subprocess.Popen([sys.executable, "-m", "tether", "sim", "--endpoint", endpoint],
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for _ in range(2)]
    try:
        assert process.wait(timeout=HANG_S) == 0
        outputs = [sim.communicate(timeout=HANG_S)[0] for sim in sims]
    finally:
        for sim in sims:
            if sim.poll() is None:
                sim.kill()
    assert [sim.returncode for sim in sims] == [0, 0], outputs
    assert len({r["sim"] for r in read_records(run_dir)}) == 2
    assert "episodes_aborted" not in json.loads((run_dir / "stats.json").read_text())


@pytest.fixture
def fake_learner():
    learner = FakeLearner()
    yield learner
    learner.close()


def _start_episode(learner: FakeLearner, step: Step, envs: VecEnv) -> Step:
    """Start a 2-robot episode in env 0, here and in the simulator; both Steps must agree."""
    act = Act(seq=step.seq, actions=np.zeros((0, 2), np.float32),
              resets=(EpisodeSpec(env=0, seed=3, robots=2),))
    first = learner.ask(act)
    assert encode(first) == encode(envs.apply(act))
    return first


def test_simulator_refuses_bad_replies_and_keeps_its_state(fake_learner):
    envs = VecEnv(1, WorldSettings())
    first = _start_episode(fake_learner, fake_learner.handshake(), envs)
    wrong = [
        (b"\x92\x01", "malformed", -1),
        (Act(seq=first.seq - 1, actions=np.zeros((2, 2), np.float32)), "out_of_turn", first.seq - 1),
        (Act(seq=first.seq, actions=np.zeros((3, 2), np.float32)), "bad_field", first.seq),
        (Welcome(run_id="again", world=WorldSettings()), "out_of_turn", -1),
    ]
    for reply, code, seq in wrong:
        refusal = fake_learner.ask(reply)
        assert isinstance(refusal, Error) and (refusal.code, refusal.seq) == (code, seq), refusal
    good = Act(seq=first.seq, actions=np.full((2, 2), 0.1, np.float32))
    after = fake_learner.ask(good)
    assert after.seq == first.seq + 1 and after.status[0] == EnvStatus.RUNNING
    assert encode(after) == encode(envs.apply(good))  # bit for bit: the worlds were untouched
    fake_learner.send(Goodbye(reason="done"))
    status, out, err = fake_learner.finish()
    assert status == 0, err
    assert "learner said goodbye (done)" in out
    assert "4 bad messages from the learner answered with errors (bad_field 1, malformed 1, " \
           "out_of_turn 2)" in out


def test_simulator_exits_non_zero_when_the_learner_leaves_after_a_refusal(fake_learner):
    first = fake_learner.handshake()
    refusal = fake_learner.ask(Act(seq=first.seq, actions=np.zeros((3, 2), np.float32)))
    assert isinstance(refusal, Error) and refusal.code == "bad_field" and refusal.seq == first.seq
    assert "actions" in refusal.detail
    fake_learner.send(Goodbye(reason="learner error: bad_field"))
    status, _, err = fake_learner.finish()
    assert status == 2
    assert "learner said goodbye (learner error: bad_field) after we refused its message" in err


def test_simulator_rejoins_a_learner_that_restarted(fake_learner):
    _start_episode(fake_learner, fake_learner.handshake(), VecEnv(1, WorldSettings()))
    old = fake_learner.identity
    fake_learner.restart()  # the simulator waits for an Act that will never come
    fake_learner.handshake(WorldSettings(max_ticks=7))  # a new Hello, then seq 0, all idle
    assert fake_learner.identity != old
    act = Act(seq=0, actions=np.zeros((0, 2), np.float32), resets=(EpisodeSpec(0, 3, 2),))
    first = fake_learner.ask(act)
    assert encode(first) == encode(VecEnv(1, WorldSettings(max_ticks=7)).apply(act))
    fake_learner.send(Goodbye(reason="done"))
    status, out, err = fake_learner.finish()
    assert status == 0, err
    assert "rejoined the learner 1 time\n" in out
    assert "rejoined the learner at" in err


def test_simulator_says_hello_again_to_a_learner_that_forgot_it(fake_learner):
    first = fake_learner.handshake()
    old = fake_learner.identity
    again = fake_learner.ask(Error(code="unknown_peer", detail="Step before Hello", seq=first.seq))
    assert isinstance(again, Hello) and fake_learner.identity != old
    fake_learner.ask(Welcome(run_id="fake", world=WorldSettings()))
    fake_learner.send(Goodbye(reason="done"))
    status, out, err = fake_learner.finish()
    assert status == 0 and "rejoined the learner 1 time\n" in out, err


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_interrupting_the_launcher_stops_the_whole_run(tmp_path, how):
    run_dir = tmp_path / "run"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "tether", "run", "--run-dir", str(run_dir),
         "--set", "episodes.count=1000", "--set", "sims.processes=2"],
        cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True)
    endpoint = wait_for_file(run_dir / "endpoint", launcher)
    records = run_dir / "episodes.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (records.exists() and records.stat().st_size):
        time.sleep(0.05)  # every process is up and an episode has finished
    if how == "ctrl-c":
        os.killpg(launcher.pid, signal.SIGINT)  # the terminal signals the whole group
    else:
        launcher.send_signal(signal.SIGTERM)  # only the launcher: it must stop its children
    assert launcher.wait(timeout=HANG_S) != 0
    port = urlsplit(endpoint).port
    with pytest.raises(ConnectionRefusedError), socket.create_connection(("127.0.0.1", port), 1):
        pass
    assert (run_dir / "stats.json").exists()  # the learner unwound and wrote its stats



def test_a_simulator_killed_mid_episode_costs_only_its_unfinished_episode(learner_process):
    process, endpoint, run_dir = learner_process(
        "episodes.count=3", "episodes.robots=2", "idle_timeout_s=1", "sims.processes=2")
    sims = [subprocess.Popen([sys.executable, "-m", "tether", "sim", "--endpoint", endpoint,
                              "--name", name], cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL) for name in ("doomed", "steady")]
    try:
        # Mid-episode by the message log: 2 robots need ~2,000 ticks to the goal, so the episode
        # is still running when the kill lands a moment later.
        spec = wait_until_mid_episode(run_dir, "doomed", process, *sims)
        sims[0].send_signal(signal.SIGKILL)
        assert process.wait(timeout=HANG_S) == 0
    finally:
        for sim in sims:
            if sim.poll() is None:
                sim.kill()
    records = read_records(run_dir)
    assert sorted(r["episode"] for r in records) == [0, 1, 2]
    assert {r["sim"] for r in records} <= {"doomed", "steady"}
    stats = json.loads((run_dir / "stats.json").read_text())
    assert stats["episodes_aborted"] == 1 and stats["episodes_finished"] == 3
    (aborted,) = [e for e in read_events(run_dir) if e["event"] == "episode_aborted"]
    assert (aborted["sim"], aborted["seed"]) == ("doomed", spec.seed)
    assert next(r for r in records if r["episode"] == aborted["episode"])["sim"] == "steady"
