"""The learner checks what a Step means (learner/step_checks.py), not only its shape.

A real learner (`tether learn`, training DDQN) serves a real simulator process that lies once
per episode (tests/fake_sim.py): each lie must be answered with a typed Error (the rule's code,
the Step's seq echoed, the rule named), counted in stats.json (``step_checks.<rule>`` and
``errors.<code>``), and leave nothing behind. What shows that nothing was stored: after the
refusal the simulator sends the true Step under the same seq, so every episode's record must
have the return of the true Steps alone and the replay memory exactly 8 ticks x 2 robots more
transitions per episode. And the real worlds never trip a rule.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter

import msgpack
import numpy as np
import pytest

from learner.policies import BaselinePolicy
from learner.records import read_records
from learner.step_checks import RULES, EnvTrack, check_step
from protocol.codec import ProtocolError, decode, encode
from protocol.messages import Act, EnvStatus
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.vec_env import VecEnv
from tests.conftest import ROOT, wait_for_file
from tests.fake_sim import MAX_TICKS, SPOILS

ROBOTS = 2
LEARNER = ["policy=ddqn", f"world.max_ticks={MAX_TICKS}", f"episodes.robots={ROBOTS}",
           f"episodes.count={len(SPOILS)}", "sims.processes=1", "message_log=false",
           "training.tensorboard=false", "training.device=cpu", "progress_bar=false"]


@pytest.fixture(scope="module")
def lied_to(tmp_path_factory):
    """(report line per episode, records by episode, stats) of a run served by fake_sim."""
    tmp = tmp_path_factory.mktemp("step_checks")
    run_dir, report = tmp / "run", tmp / "report.jsonl"
    argv = [sys.executable, "-m", "tether", "learn", "--run-dir", str(run_dir)]
    learner = subprocess.Popen([*argv, *(a for pair in LEARNER for a in ("--set", pair))], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        endpoint = wait_for_file(run_dir / "endpoint", learner, timeout=60)
        sim = subprocess.run([sys.executable, "-m", "tests.fake_sim", endpoint, str(report)],
                             cwd=ROOT, capture_output=True, text=True, timeout=180)
        if sim.returncode != 0:  # a lie was taken: the learner waits for the rest of the episode
            learner.terminate()
        out, _ = learner.communicate(timeout=60)
    finally:
        if learner.poll() is None:
            learner.kill()
            learner.communicate()
    lies = report.read_text() if report.exists() else ""
    assert sim.returncode == 0, f"fake_sim exited {sim.returncode}: {sim.stderr}\n{lies}"
    assert learner.returncode == 0, out
    lines = [json.loads(line) for line in report.read_text().splitlines()]
    records = {r["episode"]: r for r in read_records(run_dir)}
    return lines, records, json.loads((run_dir / "stats.json").read_text())


@pytest.mark.parametrize("index", range(len(SPOILS)), ids=[s.name for s in SPOILS])
def test_a_lying_step_is_refused_counted_and_not_stored(lied_to, index):
    lines, records, stats = lied_to
    spoil, line = SPOILS[index], lines[index]
    assert line["spoil"] == spoil.name and line["episode"] == index
    # refused: a typed Error naming the rule, for the seq of the Step it refuses
    assert (line["answer"], line["code"]) == ("Error", spoil.code), line
    assert line["detail"].endswith(f"[{spoil.rule}]") and line["seq"] == line["spoilt_seq"], line
    # counted, once for each spoil of this rule
    assert stats[f"step_checks.{spoil.rule}"] == sum(s.rule == spoil.rule for s in SPOILS)
    # not stored: the record is the true episode's, the memory grew by its transitions alone
    record = records[index]
    assert record["ticks"] == MAX_TICKS and not record["success"]
    assert record["return_mean"] == pytest.approx(line["return"], rel=1e-12, abs=0.0)
    assert record["replay_size"] == (index + 1) * MAX_TICKS * ROBOTS


def test_every_refusal_is_counted_by_rule_and_by_code(lied_to):
    _, records, stats = lied_to
    rules = Counter(s.rule for s in SPOILS)
    codes = Counter(s.code for s in SPOILS)
    assert {k: v for k, v in stats.items() if k.startswith("step_checks.")} == {
        f"step_checks.{rule}": n for rule, n in rules.items()}
    assert {k: v for k, v in stats.items() if k.startswith("errors.")} == {
        f"errors.{code}": n for code, n in codes.items()}
    assert stats["episodes_finished"] == len(SPOILS) == len(records)
    assert set(rules) == {rule for rule, _, _ in RULES}  # every rule has its lie


def test_the_real_worlds_never_trip_a_rule():
    """Four envs of every scenario, failures on and off, episodes that succeed and that time out."""
    world = WorldSettings(max_ticks=1200)
    envs, track, policy = VecEnv(4, world), EnvTrack.of(4), BaselinePolicy(10.0)
    kinds = [dict(scenario="open", failure_max_fraction=1.0), dict(scenario="gate", gate_opening_m=6.0),
             dict(scenario="open"), dict(scenario="cylinders", obstacles=3, failure_max_fraction=0.5)]
    step, started, ends = envs.initial(), 0, []
    check_step(step, track, world)
    while started < 8 or any(step.status != EnvStatus.IDLE):
        resets = []
        for env in np.flatnonzero((step.status == EnvStatus.IDLE) | (step.status == EnvStatus.DONE)):
            if step.status[env] == EnvStatus.DONE:
                rows = slice(step.robots[:env].sum(), step.robots[: env + 1].sum())
                ends.append((bool(step.success[env]), not step.alive[rows].all()))
            if started < 8:
                spec = EpisodeSpec(int(env), 100 + started, 3 + started % 4, **kinds[started % 4])
                resets.append(spec)
                track.started(spec)
                started += 1
        actions = policy.wheel_deltas(step.obs).astype(np.float32)
        step = envs.apply(Act(seq=step.seq, actions=actions.reshape(-1, 2), resets=tuple(resets)))
        check_step(step, track, world)  # raises ImplausibleStep on any rule broken
    assert len(ends) == 8
    assert any(success for success, _ in ends) and not all(success for success, _ in ends)
    assert any(failed for _, failed in ends)


def test_bytes_packed_without_bin_types_are_refused_naming_the_field():
    envs = VecEnv(1, WorldSettings())
    envs.initial()
    step = envs.apply(Act(seq=0, actions=np.zeros((0, 2), np.float32), resets=(EpisodeSpec(0, 1, 2),)))
    as_str = msgpack.packb(msgpack.unpackb(encode(step)), use_bin_type=False)
    with pytest.raises(ProtocolError) as refused:
        decode(as_str)
    assert refused.value.code in ("malformed", "bad_field")  # bad_field when every str is UTF-8
    assert "step." in refused.value.detail and "use_bin_type=True" in refused.value.detail
