"""Bad input to every subcommand, as a new user meets it: wrong kinds of file, missing files,
out-of-range values, a folder that is not a run directory. Each is refused with one line on
stderr that names the problem, a non-zero exit and no traceback, before any process starts."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import ROOT

from protocol.log import MessageLogWriter
from protocol.world import MAX_ATTACHED_ROBOTS
from tests.conftest import HANG_S

README = str(ROOT / "README.md")

CASES = [
    # (command line; {tmp} is a scratch folder with the files below, expected words in the line)
    ("learn --run-dir {readme}", "is a file, not a directory"),
    ("learn --resume {empty}", "no config.yaml there"),
    ("learn --config {bad_yaml}", "is not valid YAML: line 2"),
    ("learn --set episode.count=3", "episode: unknown key"),
    ("sim --endpoint localhost:5555", "--endpoint must be tcp://HOST:PORT or ipc://PATH"),
    ("sim --endpoint tcp://127.0.0.1:9 --envs 0", "argument --envs: must be >= 1"),
    ("sim --endpoint tcp://127.0.0.1:9 --server-key {tmp}/learner.key --key {tmp}/sim.key_secret",
     "not a readable CURVE certificate"),
    ("run --resume {readme}", "no config.yaml there, so no run to resume"),
    ("run --resume {empty}", "no config.yaml there, so no run to resume"),
    ("run --config {tmp}/missing.yaml", "cannot read config"),
    ("run --config {readme}", "is not valid YAML"),
    ("run --run-dir {old_run}", "already holds a run"),
    ("run --set episodes.robots=30", f"episodes.robots must be at most {MAX_ATTACHED_ROBOTS}"),
    ("eval --robots 40", f"episodes.robots must be at most {MAX_ATTACHED_ROBOTS}"),
    ("eval --failures 2", "episodes.failure_max_fraction must be in [0, 1]"),
    ("eval --scenario gate --gate-opening 1", "episodes.gate_opening_m must be in [4, 10]"),
    ("eval --scenario cylinders --obstacles 99", "episodes.obstacles must be in [0, 64]"),
    ("eval --episodes 0", "argument --episodes: must be >= 1"),
    ("eval --episodes many", "expected a whole number"),
    ("eval --checkpoint {tmp}/missing.pt", "no checkpoint file there"),
    ("eval --checkpoint {readme}", "not a readable checkpoint"),
    ("eval --run-dir {old_run}", "already holds a run"),
    ("eval --record {readme}", "is a file, not a directory"),
    ("eval --record-episodes 2", "--record-episodes K needs --record DIR"),
    ("select {readme}", "is not a run directory"),
    ("select {empty}", "is not a run directory"),
    ("select {old_run}", "has no model checkpoints"),
    ("select {old_run} --episodes 0", "argument --episodes: must be >= 1"),
    ("plot {empty}", "is not a run directory"),
    ("plot {readme}", "is not a run directory"),
    ("plot {empty} --window 0", "argument --window: must be >= 1"),
    ("replay info {readme}", "not a tether message log"),
    ("replay info {tmp}/missing.tlog", "No such file or directory"),
    ("replay info {empty}", "Is a directory"),
    ("replay verify {readme}", "not a tether message log"),
    ("replay render {readme} --out {tmp}/e.png", "not a tether message log"),
    ("replay render {empty_log} --out {tmp}/e.gif", "has no episode 0"),
    ("replay render {empty_log} --out {tmp}/e.txt", "expected a .png, .gif or .mp4"),
    ("replay render {empty_log} --out {tmp}/e.gif --every 0", "argument --every: must be >= 1"),
    ("replay render {empty_log} --out {tmp}/e.png --fps 5", "are for a video"),
    ("keys {readme} --name learner", "is a file, not a folder"),
    ("keys {tmp}/keys --name ../learner", "--name must be a plain file name"),
    ("study", "needs a study file"),
    ("study {tmp}/missing.yaml --dry-run", "cannot read study"),
    ("study {readme} --dry-run", "is not valid YAML"),
    ("study --report {empty}", "no study.yaml there"),
    ("frobnicate", "invalid choice"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad-input")
    (tmp / "empty").mkdir()
    (tmp / "bad.yaml").write_text("episodes: [\n")
    (tmp / "old_run").mkdir()
    (tmp / "old_run" / "config.yaml").write_text("name: old\n")
    (tmp / "old_run" / "episodes.jsonl").write_text("")
    MessageLogWriter(tmp / "empty.tlog", {"role": "learner"}).close()
    return {"tmp": tmp, "readme": README, "empty": tmp / "empty", "bad_yaml": tmp / "bad.yaml",
            "old_run": tmp / "old_run", "empty_log": tmp / "empty.tlog"}


@pytest.mark.parametrize(("line", "expected"), CASES, ids=[c[0].split(" {")[0] for c in CASES])
def test_bad_input_is_one_line_and_a_non_zero_exit(files, line, expected):
    argv = line.format(**files).split()
    result = subprocess.run([sys.executable, "-m", "tether", *argv], cwd=files["tmp"],
                            capture_output=True, text=True, timeout=HANG_S,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert result.stderr.count("\n") == 1, result.stderr
    assert result.stderr.startswith(("tether", "sim ")), result.stderr  # the simulator names itself
    assert expected in result.stderr, result.stderr
    assert not (files["tmp"] / "runs").exists()  # nothing started, no run directory made
