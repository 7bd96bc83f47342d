"""`tether run` starts a failed simulator again, and the run loses only the episode it held."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

from learner.records import read_events, read_records
from tests.conftest import HANG_S, ROOT, tether
from tests.observe import wait_for_event, wait_until_mid_episode


def test_a_killed_simulator_is_started_again_and_the_run_completes(tmp_path):
    run_dir = tmp_path / "run"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "tether", "run", "--run-dir", str(run_dir),
         "--set", "episodes.count=3", "--set", "episodes.robots=2", "--set", "sims.restarts=1",
         "--set", "progress_bar=false"],
        cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True)
    try:
        first = wait_for_event(run_dir, "joined", launcher)
        # 2 robots need ~2,000 ticks to reach the goal: still mid-episode when the kill lands.
        wait_until_mid_episode(run_dir, first["sim"], launcher)
        os.kill(first["pid"], signal.SIGKILL)
        _, stderr = launcher.communicate(timeout=HANG_S)
    finally:
        if launcher.poll() is None:
            os.killpg(launcher.pid, signal.SIGKILL)
    assert launcher.returncode == 0, stderr
    assert "sim-0 exited with status -9; starting it again in 1 s (0 restarts left)" in stderr
    assert sorted(r["episode"] for r in read_records(run_dir)) == [0, 1, 2]
    kinds = [(e["event"], e.get("why", "")) for e in read_events(run_dir)]
    assert kinds.count(("joined", "")) == 2
    # The restarted process took the dead one's place at once, not after the idle timeout.
    aborted = [e for e in read_events(run_dir) if e["event"] == "episode_aborted"]
    assert [e["episode"] for e in aborted] == [0]
    assert aborted[0]["why"] == "replaced by a new process of the same name"
    stats = json.loads((run_dir / "stats.json").read_text())
    assert stats["episodes_aborted"] == 1 and stats["episodes_finished"] == 3


def test_a_second_live_simulator_of_the_same_name_is_refused(learner_process):
    # The learner holds its episodes until two simulators have joined, so the first stays live
    # (stepping idle) however long the second takes to start: no race with a finished run.
    process, endpoint, run_dir = learner_process(
        "episodes.count=1", "episodes.robots=2", "world.max_ticks=600", "sims.processes=2")
    sims = [subprocess.Popen([sys.executable, "-m", "tether", "sim", "--endpoint", endpoint,
                              "--name", "twin"], cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)]
    try:
        wait_for_event(run_dir, "joined", process, *sims, sim="twin")
        second = tether("sim", "--endpoint", endpoint, "--name", "twin", "--rejoin", "0",
                        check=False, timeout=HANG_S)
        assert second.returncode == 2
        assert "'twin' is the name of a live simulator" in second.stderr
        sims.append(subprocess.Popen([sys.executable, "-m", "tether", "sim", "--endpoint", endpoint,
                                      "--name", "other"], cwd=ROOT, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True))
        for sim in sims:  # served on, undisturbed, to the end of the run
            assert sim.wait(timeout=HANG_S) == 0, sim.stderr.read()
    finally:
        for sim in sims:
            if sim.poll() is None:
                sim.kill()
    assert process.wait(timeout=HANG_S) == 0
    events = [(e["event"], e["sim"], e.get("why")) for e in read_events(run_dir)
              if e["event"] in ("joined", "left")]
    assert sorted(events) == [("joined", "other", None), ("joined", "twin", None),
                              ("left", "other", "run complete"), ("left", "twin", "run complete")]
