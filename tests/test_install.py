"""`pip install tether` without extras is a simulator's install: in a fresh virtualenv pip
resolves the checkout from pyproject.toml as a user's pip would, brings no torch (nor the rest of
the `learner` extra), and that install's `tether sim` serves a training learner of the full
install (this test's own environment). `make check-install` runs this file alone."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from learner.records import read_records
from tests.conftest import HANG_S, ROOT

SOURCES = ("pyproject.toml", "README.md", "protocol", "sim_server", "learner", "tether")
"""What docker/Dockerfile copies for an install: the checkout without its venv, runs and tests."""
LEARNER_EXTRA = ("torch", "tensorboard", "tqdm", "matplotlib")
INSTALL_S = 600
TRAINING = ["policy=dqn", "message_log=false", "world.max_ticks=60", "episodes.robots=2",
            "episodes.count=2", "training.checkpoint_every_episodes=1", "training.tensorboard=false",
            "progress_bar=false"]


@pytest.fixture(scope="module")
def sim_install(tmp_path_factory) -> Path:
    """The bin folder of a fresh virtualenv holding `pip install` of a copy of the checkout."""
    root = tmp_path_factory.mktemp("install")
    source = root / "tether"
    source.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(ROOT / name, source / name)
    subprocess.run([sys.executable, "-m", "venv", str(root / "venv")], check=True, timeout=HANG_S)
    bin_dir = root / "venv" / "bin"
    result = subprocess.run([str(bin_dir / "python"), "-m", "pip", "install", "-q", str(source)],
                            capture_output=True, text=True, timeout=INSTALL_S)
    assert result.returncode == 0, result.stdout + result.stderr
    return bin_dir


def test_a_plain_install_brings_no_torch(sim_install):
    probe = (f"import importlib.util; print([m for m in {LEARNER_EXTRA!r} "
             "if importlib.util.find_spec(m)])")
    found = subprocess.run([str(sim_install / "python"), "-c", probe], capture_output=True,
                           text=True, timeout=HANG_S, check=True)
    assert found.stdout.strip() == "[]"
    usage = subprocess.run([str(sim_install / "tether"), "sim", "--help"], capture_output=True,
                           text=True, timeout=HANG_S)
    assert usage.returncode == 0 and "--endpoint" in usage.stdout, usage.stderr


def test_its_simulator_serves_a_learner_of_the_full_install(sim_install, learner_process):
    learner, endpoint, run_dir = learner_process(*TRAINING)
    sim = subprocess.run([str(sim_install / "tether"), "sim", "--endpoint", endpoint],
                         capture_output=True, text=True, timeout=HANG_S)
    assert sim.returncode == 0, sim.stdout + sim.stderr
    assert learner.wait(timeout=HANG_S) == 0, learner.stdout.read()
    assert [r["episode"] for r in read_records(run_dir)] == [0, 1]
    assert json.loads((run_dir / "summary.json").read_text())["episodes"] == 2
    assert sorted(p.name for p in (run_dir / "checkpoints").glob("episode-*.pt")) == [
        "episode-00001.pt", "episode-00002.pt"]  # a torch learner trained on its Steps


def test_a_learners_command_there_says_which_extra_it_needs(sim_install, tmp_path):
    result = subprocess.run([str(sim_install / "tether"), "learn", "--run-dir", str(tmp_path / "run"),
                             "--set", "policy=dqn"], capture_output=True, text=True, timeout=HANG_S)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        "tether learn: needs torch, which this install lacks: pip install 'tether[learner]'"]
