"""`sims.pin_cpus`: the learner on CPUs of its own, the simulators off them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from learner.records import read_events
from tests.conftest import HANG_S, ROOT, tether
from tether.affinity import PinningError, placement


def test_the_learner_takes_the_first_cpus_and_the_simulators_share_the_rest():
    cpus = placement([3, 1, 2, 0], learner_threads=1)
    assert cpus.learner == {0} and cpus.sims == {1, 2, 3}
    assert placement(range(8), learner_threads=2).learner == {0, 1}
    with pytest.raises(PinningError, match="may use 2 CPU.*learner alone takes 2"):
        placement([0, 1], learner_threads=2)


def learner_pid(run_dir: Path) -> int:
    """The learner process serving ``run_dir`` (its command line names the directory)."""
    for entry in Path("/proc").iterdir():
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"learn" in argv and str(run_dir).encode() in argv:
            return int(entry.name)
    raise AssertionError(f"no learner process for {run_dir}")


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="pinning needs two CPUs")
def test_tether_run_pins_the_learner_and_keeps_the_simulators_off_its_cpus(tmp_path):
    run_dir = tmp_path / "run"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "tether", "run", "--run-dir", str(run_dir), "--set", "policy=random",
         "--set", "episodes.count=1", "--set", "world.max_ticks=3000", "--set", "sims.processes=1",
         "--set", "sims.pin_cpus=true", "--set", "progress_bar=false"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    expected = placement(os.sched_getaffinity(0), learner_threads=1)
    try:
        deadline = time.monotonic() + 60
        while not (joined := [e for e in read_events(run_dir) if e["event"] == "joined"]):
            assert time.monotonic() < deadline and launcher.poll() is None, "no simulator joined"
            time.sleep(0.02)
        assert os.sched_getaffinity(joined[0]["pid"]) == expected.sims
        assert os.sched_getaffinity(learner_pid(run_dir)) == expected.learner
    finally:
        assert launcher.wait(timeout=HANG_S) == 0
    assert json.loads((run_dir / "summary.json").read_text())["episodes"] == 1


def test_pinning_on_too_few_cpus_is_refused_with_the_keys_that_ask_for_it(tmp_path):
    threads = len(os.sched_getaffinity(0))
    result = tether("run", "--run-dir", str(tmp_path / "run"), "--set", "sims.pin_cpus=true",
                    "--set", f"training.torch_threads={threads}", check=False)
    assert result.returncode == 1
    assert "sims.pin_cpus" in result.stderr and "training.torch_threads" in result.stderr
    assert "Traceback" not in result.stderr
