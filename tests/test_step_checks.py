"""The learner checks what a Step means (learner/step_checks.py), not only its shape.

A real learner (`tether learn`, training DDQN) serves a real simulator process that lies once
per episode (tests/fake_sim.py): each lie must be answered with a typed Error (the code that
docs/protocol.md's rule table names, the Step's seq echoed, the rule named), counted in
stats.json (``step_checks.<rule>`` and ``errors.<code>``), and leave nothing behind. What shows
that nothing was stored: after the refusal the simulator sends the true Step under the same seq,
so every episode's record must have the return of the true Steps alone and the replay memory
exactly 8 ticks x 2 robots more transitions per episode. That simulator speaks protocol version
1 and writes its angles unsigned, in [0, 2π), as one from before the angle rule did: it is
served to the end, and the learner stores its angles signed. And the real worlds never trip a
rule.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from collections import Counter

import msgpack
import numpy as np
import pytest

from learner.angles import PI_F32, signed
from learner.records import read_records
from learner.step_checks import RULES
from protocol.codec import ProtocolError, decode, encode
from protocol.messages import Act
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.geometry import wrap_angle
from sim_server.vec_env import VecEnv
from tests.conftest import HANG_S, ROOT, wait_for_file
from tests.fake_sim import MAX_TICKS, ROBOTS, SPOILS

LEARNER = ["policy=ddqn", f"world.max_ticks={MAX_TICKS}", f"episodes.robots={ROBOTS}",
           f"episodes.count={len(SPOILS)}", "sims.processes=1", "message_log=false",
           f"training.checkpoint_every_episodes={len(SPOILS)}", "training.tensorboard=false",
           "training.device=cpu", "progress_bar=false"]


@pytest.fixture(scope="module")
def lied_to(tmp_path_factory):
    """(report line per episode, records by episode, stats) of a run served by fake_sim."""
    tmp = tmp_path_factory.mktemp("step_checks")
    run_dir, report = tmp / "run", tmp / "report.jsonl"
    argv = [sys.executable, "-m", "tether", "learn", "--run-dir", str(run_dir)]
    learner = subprocess.Popen([*argv, *(a for pair in LEARNER for a in ("--set", pair))], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        endpoint = wait_for_file(run_dir / "endpoint", learner)
        sim = subprocess.run([sys.executable, "-m", "tests.fake_sim", endpoint, str(report),
                              "--unsigned-angles"], cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
        if sim.returncode != 0:  # a lie was taken: the learner waits for the rest of the episode
            learner.terminate()
        out, _ = learner.communicate(timeout=HANG_S)
    finally:
        if learner.poll() is None:
            learner.kill()
            learner.communicate()
    lies = report.read_text() if report.exists() else ""
    assert sim.returncode == 0, f"fake_sim exited {sim.returncode}: {sim.stderr}\n{lies}"
    assert learner.returncode == 0, out
    lines = sorted((json.loads(line) for line in report.read_text().splitlines()),
                   key=lambda line: line["episode"])
    records = {r["episode"]: r | {"order": n} for n, r in enumerate(read_records(run_dir))}
    return lines, records, json.loads((run_dir / "stats.json").read_text()), run_dir


@pytest.mark.parametrize("index", range(len(SPOILS)), ids=[s.name for s in SPOILS])
def test_a_lying_step_is_refused_counted_and_not_stored(lied_to, index):
    lines, records, stats, _ = lied_to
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
    assert record["replay_size"] == (record["order"] + 1) * MAX_TICKS * ROBOTS


def test_every_refusal_is_counted_by_rule_and_by_code(lied_to):
    _, records, stats, _ = lied_to
    rules = Counter(s.rule for s in SPOILS)
    codes = Counter(s.code for s in SPOILS)
    assert {k: v for k, v in stats.items() if k.startswith("step_checks.")} == {
        f"step_checks.{rule}": n for rule, n in rules.items()}
    assert {k: v for k, v in stats.items() if k.startswith("errors.")} == {
        f"errors.{code}": n for code, n in codes.items()}
    assert stats["episodes_finished"] == len(SPOILS) == len(records)
    assert set(rules) == {rule for rule, _, _ in RULES}  # every rule has its lie


def test_the_protocol_doc_lists_every_rule_with_the_learners_code_in_its_order():
    doc = (ROOT / "docs" / "protocol.md").read_text()
    start = doc.index("## What a Step must mean")
    section = doc[start:doc.index("\n## ", start)]
    table = re.findall(r"^\| `(\w+)` \| `(\w+)` \|", section, re.MULTILINE)
    assert table == [(rule, code) for rule, code, _ in RULES]
    assert {(s.rule, s.code) for s in SPOILS} <= set(table)


def test_a_v1_simulator_writing_angles_in_0_to_2pi_is_served_and_stored_signed(lied_to):
    lines, records, stats, run_dir = lied_to
    assert len(records) == len(SPOILS) and stats["episodes_finished"] == len(SPOILS)
    assert sum(line["angles_over_pi"] for line in lines) > len(SPOILS)  # it did write them
    assert not any(key.startswith("errors.") and key[7:] not in {s.code for s in SPOILS} for key in stats)
    chunks = sorted((run_dir / "checkpoints" / "replay").glob("rows-*.npz"))
    stored = np.concatenate([np.load(chunk)["obs"] for chunk in chunks])
    assert len(stored) == len(SPOILS) * MAX_TICKS * ROBOTS
    assert np.abs(stored[:, [1, 5]]).max() <= PI_F32


def test_unsigned_angles_sign_as_the_simulator_wraps_them():
    signed_f32 = wrap_angle(np.linspace(-math.pi, math.pi, 100_003)[1:]).astype(np.float32)
    unsigned = np.where(signed_f32 < 0, signed_f32.astype(np.float64) + 2 * math.pi, signed_f32)
    unsigned = unsigned.astype(np.float32)
    assert unsigned.min() >= 0.0 and (unsigned > math.pi).any()
    assert np.array_equal(signed(signed_f32), signed_f32)  # signed ones are kept bit for bit
    assert np.abs(signed(unsigned) - signed_f32).max() <= 4.8e-7  # float32's step at 2π
    wide = np.float32([-2 * math.pi, -4.0, 4.0, 2 * math.pi])
    assert np.abs(signed(wide).astype(np.float64) - wrap_angle(wide)).max() < 1e-6


def test_bytes_packed_without_bin_types_are_refused_naming_the_field():
    envs = VecEnv(1, WorldSettings())
    envs.initial()
    step = envs.apply(Act(seq=0, actions=np.zeros((0, 2), np.float32), resets=(EpisodeSpec(0, 1, 2),)))
    as_str = msgpack.packb(msgpack.unpackb(encode(step)), use_bin_type=False)
    with pytest.raises(ProtocolError) as refused:
        decode(as_str)
    assert refused.value.code in ("malformed", "bad_field")  # bad_field when every str is UTF-8
    assert "step." in refused.value.detail and "use_bin_type=True" in refused.value.detail
