"""Exact resume, the replay journal, and checkpoints that survive kills and full disks."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from learner.checkpoint import CheckpointError, load_checkpoint
from learner.config import EpisodePlan
from learner.director import Director
from learner.records import read_records
from learner.replay import Batch, ReplayBuffer
from learner.replay_journal import ReplayJournal
from tests.compare import assert_same_checkpoint
from tests.conftest import HANG_S, ROOT, tether, wait_for_file

TINY = ["--set", "world.max_ticks=60", "--set", "episodes.robots=2", "--set", "episodes.count=4",
        "--set", "training.checkpoint_every_episodes=2", "--set", "progress_bar=false"]


def rows(first: int, n: int) -> dict[str, np.ndarray]:
    ids = np.arange(first, first + n)
    obs = np.repeat(ids[:, None], 31, axis=1).astype(np.float32)
    return dict(zip(Batch._fields, (obs, ids % 9, ids.astype(np.float32), obs + 0.5, ids % 2 == 0,
                                    ids % 3 == 0), strict=True))


def test_the_journal_keeps_what_a_resume_needs_and_rebuilds_the_memory_exactly(tmp_path):
    replay = ReplayBuffer(10, (), np.int64)
    journal = ReplayJournal(tmp_path, replay)
    saved = []
    for first, n in [(0, 4), (4, 4), (8, 7), (15, 3)]:
        replay.add_batch(*rows(first, n).values())
        saved = journal.append()
        journal.prune()
    # 18 transitions in a memory of 10: the chunks holding only transitions 0-7 are gone.
    assert saved == ["rows-000000000008-000000000015.npz", "rows-000000000015-000000000018.npz"]
    assert sorted(p.name for p in tmp_path.iterdir()) == saved
    (tmp_path / "rows-000000000018-000000000020.npz").write_bytes(b"a chunk no resume point names")

    restored = ReplayBuffer(10, (), np.int64)
    ReplayJournal(tmp_path, restored).restore(saved, added=18)
    for name in Batch._fields:
        np.testing.assert_array_equal(getattr(restored, name), getattr(replay, name))
    a, b = (m.sample(32, np.random.default_rng(3)) for m in (replay, restored))
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    with pytest.raises(CheckpointError, match="end at transition 18, the resume point at 19"):
        ReplayJournal(tmp_path, ReplayBuffer(10, (), np.int64)).restore(saved, added=19)
    with pytest.raises(CheckpointError, match="unreadable"):
        ReplayJournal(tmp_path, ReplayBuffer(10, (), np.int64)).restore(
            ["rows-000000000018-000000000020.npz"], added=20)


def test_the_director_resumes_its_plan_and_reruns_what_was_in_flight():
    director = Director(EpisodePlan(count=5), run_seed=7)
    handed = [director.next_episode(env)[0] for env in range(3)]
    director.episode_finished(handed[1], success=True)
    again = Director(EpisodePlan(count=5), run_seed=7)
    again.load_state_dict(director.state_dict())
    assert again.finished == 1
    assert [again.next_episode(0)[0] for _ in range(4)] == [0, 2, 3, 4]
    assert again.next_episode(0) is None


def wait_for_resume_point(run_dir, process: subprocess.Popen) -> None:
    """Return as soon as the first resume point is written (without reading it)."""
    point = run_dir / "checkpoints" / "resume.pt"
    deadline = time.monotonic() + 120
    while not point.exists():
        assert process.poll() is None and time.monotonic() < deadline, "no resume point written"
        time.sleep(0.005)


def kill_after_first_resume_point(run_dir, *args) -> int:
    """Start `tether run`, SIGKILL its whole process group once the first resume point is
    written (the learner is then into the next episode); returns the records written."""
    launcher = subprocess.Popen([sys.executable, "-m", "tether", "run", "--run-dir", str(run_dir),
                                 *args], cwd=ROOT, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for_resume_point(run_dir, launcher)
    os.killpg(launcher.pid, signal.SIGKILL)
    launcher.wait()
    return len(read_records(run_dir))


@pytest.mark.parametrize(("algorithm", "settings"), [
    ("ddqn", []),
    ("td3", ["--set", "algorithm.n_step=3"]),  # and the n-step returns' windows
])
def test_k_episodes_then_sigkill_then_resume_equals_2k_episodes_bit_for_bit(tmp_path, algorithm,
                                                                             settings):
    config = ["--config", f"configs/{algorithm}.yaml", *TINY, *settings]
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    tether("run", "--run-dir", str(straight), *config)
    assert kill_after_first_resume_point(resumed, *config) < 4, "killed too late to test a resume"
    tether("run", "--resume", str(resumed))

    for name in ("episode-00002.pt", "episode-00004.pt", "resume.pt"):
        # weights, optimisers, rngs, counters, replay chunks
        assert_same_checkpoint(*(run / "checkpoints" / name for run in (straight, resumed)))
    for chunk in (straight / "checkpoints" / "replay").iterdir():
        assert chunk.read_bytes() == (resumed / "checkpoints" / "replay" / chunk.name).read_bytes()
    records = [[{k: v for k, v in r.items() if k != "wall_s"} for r in read_records(run)]
               for run in (straight, resumed)]
    assert records[0] == records[1] and len(records[0]) == 4
    events = [json.loads(line)["event"] for line in (resumed / "events.jsonl").open()]
    assert events.count("resumed") == 1 and events.count("joined") == 2


def test_a_resume_point_whose_replay_chunks_are_lost_is_refused_with_the_reason(tmp_path):
    """Files lost under a run (a restored copy, a full disk's cleanup): the launcher and a study
    reading its last line say what the learner found, not only its exit status."""
    run_dir = tmp_path / "run"
    kill_after_first_resume_point(run_dir, "--config", "configs/ddqn.yaml", *TINY)
    for chunk in (run_dir / "checkpoints" / "replay").iterdir():
        chunk.unlink()
    result = tether("run", "--resume", str(run_dir), check=False)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    reason = result.stderr.strip().splitlines()[-1]
    assert "learner exited with status 2 before binding: " in reason
    assert "replay chunk unreadable or does not fit (FileNotFoundError" in reason
    failed = [e for e in map(json.loads, (run_dir / "events.jsonl").open()) if e["event"] == "failed"]
    assert len(failed) == 1 and "replay chunk unreadable" in failed[0]["error"]


def test_resume_keeps_the_runs_config_and_names_what_it_refuses(tmp_path):
    missing = tether("learn", "--resume", str(tmp_path / "nothing"), check=False)
    assert missing.returncode == 2 and "no config.yaml there" in missing.stderr
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.yaml").write_text("policy: ddqn\n")
    changed = tether("run", "--resume", str(tmp_path / "run"), "--set", "seed=3", check=False)
    assert changed.returncode == 2
    assert "cannot change seed (allowed: episodes.count)" in changed.stderr
    both = tether("learn", "--resume", str(tmp_path / "run"), "--config", "configs/ddqn.yaml",
                  check=False)
    assert both.returncode == 2 and "drop --config" in both.stderr


WRITER = """
import sys, torch
from learner.checkpoint import save_checkpoint
for version in range(1, 10**6):
    save_checkpoint(sys.argv[1], {"version": version, "weights": torch.full((2_000_000,), version)})
    print(version, flush=True)
"""


def test_a_sigkill_during_a_checkpoint_write_leaves_a_whole_checkpoint(tmp_path):
    path = tmp_path / "model.pt"
    for delay in (0.05, 0.13, 0.21, 0.34):
        writer = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], cwd=ROOT,
                                  stdout=subprocess.PIPE, text=True)
        assert writer.stdout.readline()  # one whole checkpoint is there; kill during the next
        time.sleep(delay)
        writer.kill()
        writer.wait()
        payload = load_checkpoint(path)
        assert torch.equal(payload["weights"], torch.full((2_000_000,), payload["version"]))


def test_an_unwritable_run_directory_is_a_clear_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    result = tether("learn", "--run-dir", str(blocker / "run"), check=False)
    assert result.returncode == 2
    assert f"cannot create run directory {blocker / 'run'}" in result.stderr
    assert "Traceback" not in result.stderr


def limit_file_size():
    """In the child: files may not grow past 100 kB, as on a disk that is nearly full."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # fail the write (EFBIG) instead of dying
    resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))


def test_a_full_disk_stops_the_learner_with_a_clear_error(tmp_path):
    run_dir = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "tether", "run", "--config", "configs/ddqn.yaml", "--run-dir",
         str(run_dir), *TINY, "--set", "message_log=false"],
        cwd=ROOT, capture_output=True, text=True, timeout=HANG_S, preexec_fn=limit_file_size)
    assert result.returncode != 0
    assert "cannot write" in result.stderr and "File too large" in result.stderr
    assert f"tether learn --resume {run_dir}" in result.stderr
    assert "Traceback" not in result.stderr
    assert not list((run_dir / "checkpoints").glob(".*.tmp"))  # no half-written file left


def test_a_resumed_learner_takes_its_old_port_and_the_simulator_rejoins_on_its_own(tmp_path):
    run_dir = tmp_path / "run"
    learner = subprocess.Popen([sys.executable, "-m", "tether", "learn", "--run-dir", str(run_dir),
                                "--config", "configs/ddqn.yaml", *TINY], cwd=ROOT,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    endpoint = wait_for_file(run_dir / "endpoint", learner)
    sim = subprocess.Popen([sys.executable, "-m", "tether", "sim", "--endpoint", endpoint,
                            "--rejoin", "60"], cwd=ROOT, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    try:
        wait_for_resume_point(run_dir, learner)
        learner.kill()
        learner.wait()
        resumed = tether("learn", "--resume", str(run_dir), timeout=HANG_S)
        assert f"serving {endpoint}" in resumed.stdout
        output, _ = sim.communicate(timeout=HANG_S)
    finally:
        for process in (learner, sim):
            if process.poll() is None:
                process.kill()
    assert sim.returncode == 0, output
    assert "rejoin" in output
    assert sorted(r["episode"] for r in read_records(run_dir)) == [0, 1, 2, 3]


def test_a_run_resumed_after_its_last_episode_tells_the_rejoining_simulator_it_is_complete(tmp_path):
    """Killed between its last resume point and its summary, a run has nothing left to train;
    its resumed learner must still answer the simulator that comes back, not exit under it."""
    run_dir = tmp_path / "run"
    tether("run", "--run-dir", str(run_dir), "--config", "configs/dqn.yaml", *TINY,
           "--set", "idle_timeout_s=600")  # the learner may end only by dismissing the sim
    (run_dir / "summary.json").unlink()
    learner = subprocess.Popen([sys.executable, "-m", "tether", "learn", "--resume", str(run_dir)],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        endpoint = wait_for_file(run_dir / "endpoint", learner)
        sim = subprocess.run([sys.executable, "-m", "tether", "sim", "--endpoint", endpoint,
                              "--rejoin", "60"], cwd=ROOT, capture_output=True, text=True,
                             timeout=HANG_S)
        output, _ = learner.communicate(timeout=HANG_S)
    finally:
        if learner.poll() is None:
            learner.kill()
            learner.wait()
    assert sim.returncode == 0 and "run complete" in sim.stderr + sim.stdout, sim.stderr
    assert learner.returncode == 0, output
    events = [json.loads(line) for line in (run_dir / "events.jsonl").open()]
    assert events[-1]["event"] == "left" and events[-1]["why"] == "run complete"
    assert json.loads((run_dir / "summary.json").read_text())["episodes"] == 4
