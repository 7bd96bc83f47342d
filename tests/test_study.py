"""`tether study`: the study file, its cells and test points, and whole studies over real
processes on a local Ray — killed, continued, failed and redrawn."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from learner.checkpoint import load_checkpoint
from learner.export import is_export
from learner.records import read_records
from tests.conftest import HANG_S, ROOT, marked_processes, tether, wait_for
from tether.study.engine import Unit, reserved_cpus, time_left_s
from tether.study.results import read_events, training_label, wilson_interval
from tether.study.spec import StudyError, cells, load_study, matching, parse_study

pytest.importorskip("ray")

METHODS = ("dqn", "ddqn", "ddpg", "td3")
PAPER_KINDS = ("4r-open", "8r-open", "4r-fail50", "8r-fail50", "4r-cyl2", "4r-gate")
STUDY_DEADLINE_S = 600.0
CLUSTER_STUDY = "tests/data/cluster-study.yaml"
CLUSTER_MARK = "TETHER_TEST_CLUSTER"


def test_the_paper_study_lists_24_cells_on_three_seeds_and_every_test_point():
    listing = tether("study", "configs/studies/paper.yaml", "--dry-run").stdout.splitlines()
    trained = [line.split(":")[0] for line in listing if ": train " in line]
    assert sorted(trained) == sorted(f"{m}-{k}-s{seed}" for m in METHODS for k in PAPER_KINDS
                                     for seed in (0, 1, 2))
    tests = [line for line in listing if line.startswith("    test ")]
    # Per method and seed: 4r-open 10 points, 8r-open 8, each fail50 cell 4, 4r-cyl2 2, 4r-gate 1.
    assert len(tests) == 3 * 4 * (10 + 8 + 4 + 4 + 2 + 1)
    assert listing[-1].startswith("72 training cells, 348 test points, 174,000 test episodes")


def test_shared_cells_and_points_are_trained_and_tested_once():
    study, _ = load_study(ROOT / "configs/studies/paper.yaml")
    found = {c.name: c for c in cells(study)}
    assert len(found) == 24 * 3
    points = {p.name: (asked, record) for p, asked, record in found["ddqn-4r-open-s1"].points}
    assert points["4r-open"] == (("scalability", "resilience"), 0)
    assert points["4r-cyl4"] == (("obstacles", "trajectories_cyl4"), 16)
    assert set(points) == {"2r-open", "4r-open", "6r-open", "8r-open", "10r-open", "4r-open-fail25",
                           "4r-open-fail50", "4r-open-fail75", "4r-cyl2", "4r-cyl4"}
    gate = found["td3-4r-gate-s2"]
    assert gate.seed == 2 and gate.overrides["seed"] == 2
    assert gate.overrides["episodes.gate_curriculum.enabled"] is True
    assert gate.overrides["episodes.gate_curriculum.every_episodes"] == 15
    assert [p.name for p, _, _ in gate.points] == ["4r-gate4"]
    assert [c.name for c in matching(list(found.values()), ["ddqn-*-s0", "*-gate-s0"])] == [
        "dqn-4r-gate-s0", *(f"ddqn-{k}-s0" for k in PAPER_KINDS), "ddpg-4r-gate-s0", "td3-4r-gate-s0"]


def test_a_cells_training_label_names_its_methods_overlay_for_its_condition():
    study, _ = load_study(ROOT / "configs/studies/paper.yaml")
    found = {c.name: c for c in cells(study)}
    assert training_label(found["dqn-4r-open-s0"]) == "dqn-fast"
    assert training_label(found["dqn-8r-fail50-s1"]) == "dqn-fast + algorithm.progress_reward_per_m=20"
    assert found["dqn-8r-fail50-s1"].overrides["algorithm.progress_reward_per_m"] == 20
    assert training_label(found["ddpg-4r-fail50-s0"]) == "ddpg-fast"  # the overlay is DQN's and DDQN's
    assert training_label(found["ddqn-8r-open-s2"]) == "ddqn-fast + algorithm.progress_reward_per_m=20"
    assert training_label(found["ddqn-4r-open-s2"]) == "ddqn-fast"  # the 8r-open overlay alone


def test_a_training_unit_reserves_a_cpu_per_simulator_and_a_test_one_cpu():
    """A learner and its simulator take turns, so two units share a 2-core machine."""
    study, _ = load_study(ROOT / "configs/studies/paper.yaml")
    cell = next(c for c in cells(study) if c.name == "td3-4r-open-s0")
    two_sims = cell.overrides | {"sims.processes": 2}
    assert reserved_cpus(ROOT, Unit(cell)) == 1  # the learner and its one simulator
    assert reserved_cpus(ROOT, Unit(replace(cell, overrides=two_sims))) == 2
    assert {reserved_cpus(ROOT, Unit(cell, point)) for point, _, _ in cell.points} == {1}


def test_the_time_left_counts_down_while_a_unit_runs():
    assert time_left_s(600.0, None) == 600.0  # not started: all of it
    assert time_left_s(600.0, started=1_000.0, now=1_200.0) == 400.0
    assert time_left_s(600.0, started=1_000.0, now=2_000.0) == 0.0  # over its estimate


def test_several_seeds_name_their_cells():
    data = _tiny_study() | {"seeds": [0, 1]}
    assert [c.name for c in cells(parse_study(data))] == ["ddqn-2r-open-s0", "ddqn-2r-open-s1"]


@pytest.mark.parametrize(("change", "message"), [
    ({"speed": 1}, "speed: unknown key"),
    ({"methods": ["baseline"]}, "methods: 'baseline' is not a learning method"),
    ({"methods": ["dqn"]}, "training.dqn: required"),
    ({"experiments": {"e": {"train": ["open"], "test": [{}]}}}, "'open' is not NROBOTSr-CONDITION"),
    ({"experiments": {"e": {"train": ["4r-windy"], "test": [{}]}}}, "condition 'windy'"),
    ({"experiments": {"e": {"train": ["4r-open"], "test": [{"obstacles": 2}]}}},
     "obstacles > 0 goes with scenario: cylinders"),
    ({"test_episodes": 0}, "test_episodes and test_envs must be >= 1"),
    ({"holdout": {"stream_seed": 0}}, "holdout.stream_seed: 0 is a training seed"),
    ({"holdout": {"stream_seed": 7, "seeds": [3]}}, r"holdout.seeds: \[3\] are not training seeds"),
    ({"holdout": {"stream_seed": 7, "seeds": []}}, "holdout.seeds: .* a non-empty subset"),
    ({"holdout": {"stream_seed": 7, "episodes": 0}}, "holdout.episodes must be >= 1"),
    ({"holdout": {"stream_seed": 7, "episode": 9}}, "^study: holdout.episode: unknown key"),
])
def test_a_bad_study_file_names_the_key(change, message):
    with pytest.raises(StudyError, match=message):
        parse_study(_tiny_study() | change)


def test_the_command_line_refuses_a_bad_study_in_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_tiny_study() | {"methods": ["baseline"]}))
    result = tether("study", str(bad), "--out", str(tmp_path / "out"), check=False)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().count("\n") == 0 and "not a learning method" in result.stderr
    missing = tether("study", "--report", str(tmp_path / "nowhere"), check=False)
    assert missing.returncode == 2 and "no study.yaml there" in missing.stderr


def test_a_line_of_events_that_two_nodes_garbled_is_skipped(tmp_path):
    (tmp_path / "events.jsonl").write_text('{"event": "started", "unit": "train a"}\n'
                                           '{"event": "star{"event": "done"\n{"event": "done"}\n')
    assert [e["event"] for e in read_events(tmp_path)] == ["started", "done"]


def test_wilson_interval_matches_known_values():
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    low, high = wilson_interval(500, 500)
    assert high == 1.0 and low == pytest.approx(0.99237, abs=1e-5)
    assert wilson_interval(0, 4) == pytest.approx((0.0, 0.4899), abs=1e-4)
    for trials in (4, 20, 500):  # the interval holds the rate exactly, for the figures' whiskers
        for successes in range(trials + 1):
            low, high = wilson_interval(successes, trials)
            assert low <= successes / trials <= high


@pytest.mark.timeout(3 * STUDY_DEADLINE_S)  # four study runs; each wait has its own deadline
def test_a_killed_study_continues_without_training_a_cell_twice(tmp_path):
    out = tmp_path / "smoke"
    driver = _start_study("configs/studies/smoke.yaml", out)
    try:
        # Killed while the first cell's two first tests run (their learners and simulators up,
        # Ray's workers connected, none still booting: a booting one outlives its dead raylet
        # until its registration times out).
        _wait_for(lambda: sum(e["event"] == "started" and e["unit"].startswith("test ddqn-2r-open")
                              for e in _events(out)) >= 2, driver, "the first cell's tests")
        driver.send_signal(signal.SIGKILL)  # the driver only: Ray, units and runs must follow
        driver.wait(timeout=HANG_S)
    finally:
        if driver.poll() is None:
            driver.kill()
    _wait_until_gone(_study_processes, out, "every process of the study")

    again = tether("study", "configs/studies/smoke.yaml", "--out", str(out),
                   timeout=STUDY_DEADLINE_S)
    assert "finished, 0 cells failed" in again.stdout
    assert "cells 2 done, 0 running, 0 queued, 0 failed" in again.stdout
    trainings = [e for e in _events(out) if e["event"] == "started" and e["unit"].startswith("train")]
    assert [e["unit"] for e in trainings].count("train ddqn-2r-open") == 1
    results = json.loads((out / "results.json").read_text())
    assert len(results["rows"]) == 6 and {c["status"] for c in results["cells"].values()} == {"trained"}
    row = next(r for r in results["rows"] if r["cell"] == "ddqn-2r-open" and r["point"] == "2r-cyl1")
    assert row["episodes"] == 4 and row["ci95_low"] <= row["success_rate"] <= row["ci95_high"]
    assert is_export(load_checkpoint(out / "models" / "ddqn-2r-fail50.pt"))  # not the checkpoint
    run = out / "cells/ddqn-2r-open/run/checkpoints"
    assert (run / "resume.pt").is_file() and not (run / "replay").exists()  # keep_replay: false
    point = json.loads((out / "cells/ddqn-2r-open/tests/2r-cyl1.json").read_text())
    assert point["log_matches_test"] is True and (out / point["log"]).is_file()
    assert point["provenance"]["code"]["commit"]
    report = (out / "report.md").read_text()
    for section in ("## Scalability", "## Resilience", "## Trajectories", "## Cells", "## Provenance"):
        assert section in report
    for figure in ("scalability.png", "resilience.png", "trajectories-2r-cyl1.png"):
        assert (out / figure).read_bytes()[:4] == b"\x89PNG" and f"({figure})" in report

    events_before, report_before = len(_events(out)), (out / "report.md").stat().st_mtime_ns
    finished = tether("study", "configs/studies/smoke.yaml", "--out", str(out), timeout=HANG_S)
    assert finished.returncode == 0 and len(_events(out)) == events_before  # nothing ran
    assert (out / "report.md").stat().st_mtime_ns > report_before
    assert "redrew" in tether("study", "--report", str(out)).stdout

    # A fresh checkout holds only the committed results.json and models: nothing is trained or
    # tested again; only the episodes the trajectory figures draw are recorded again.
    seeded = tmp_path / "seeded"
    (seeded / "models").mkdir(parents=True)
    for model in (out / "models").glob("*.pt"):
        (seeded / "models" / model.name).write_bytes(model.read_bytes())
    (seeded / "results.json").write_text((out / "results.json").read_text())
    (seeded / "events.jsonl").write_text((out / "events.jsonl").read_text())
    carried = len(_events(seeded))
    continued = tether("study", "configs/studies/smoke.yaml", "--out", str(seeded), timeout=HANG_S)
    assert "8 finished units read back" in continued.stdout
    recorded = {f"record {path.parent.parent.name} {path.stem}"
                for path in out.glob("cells/*/tests/*.json") if "log" in json.loads(path.read_text())}
    started = {e["unit"] for e in _events(seeded)[carried:] if e["event"] == "started"}
    assert recorded and started == recorded
    point = json.loads((seeded / "cells/ddqn-2r-open/tests/2r-cyl1.json").read_text())
    assert point["log_matches_test"] is None and (seeded / point["log"]).is_file()
    assert json.loads((seeded / "results.json").read_text())["rows"] == results["rows"]
    seeded_cost = json.loads((seeded / "results.json").read_text())["cost"]["kinds"]
    for kind in ("train", "test"):  # the copied events.jsonl carries the units' record over
        assert seeded_cost[kind]["done"] == results["cost"]["kinds"][kind]["done"] > 0
        assert seeded_cost[kind]["actual_s"] == results["cost"]["kinds"][kind]["actual_s"]
    seeded_report = (seeded / "report.md").read_text()  # the curves come from results.json
    assert "![training curves of" in seeded_report and "No training records" not in seeded_report

    # A held-out stream added to the study plays the tested models on it, and nothing else runs.
    held_out = tmp_path / "held-out.yaml"
    smoke = yaml.safe_load((ROOT / "configs/studies/smoke.yaml").read_text())
    held_out.write_text(yaml.safe_dump(smoke | {"holdout": {"stream_seed": 7, "episodes": 3}}))
    before = len(_events(out))
    tether("study", str(held_out), "--out", str(out), "--only", "ddqn-2r-fail50", timeout=HANG_S)
    started = {e["unit"] for e in _events(out)[before:] if e["event"] == "started"}
    assert started == {"holdout ddqn-2r-fail50 2r-open", "holdout ddqn-2r-fail50 2r-open-fail50"}
    results = json.loads((out / "results.json").read_text())
    held = {r["point"]: r["holdout"] for r in results["rows"] if r["cell"] == "ddqn-2r-fail50"}
    assert {h["stream_seed"] for h in held.values()} == {7}
    assert {h["episodes"] for h in held.values()} == {3} and len(held["2r-open"]["outcomes"]) == 3
    tests = out / "cells/ddqn-2r-fail50/tests"
    test_seeds = {r["seed"] for r in read_records(tests / "2r-open")}
    held_seeds = {r["seed"] for r in read_records(tests / "2r-open-holdout")}
    assert len(held_seeds) == 3 and not held_seeds & test_seeds  # another stream
    report = (out / "report.md").read_text()
    assert "## The held-out stream" in report and "2 points: the test rate lies inside" in report
    assert "holdout_success_rate" in (out / "results.csv").read_text().splitlines()[0]


@pytest.mark.timeout(STUDY_DEADLINE_S)
def test_a_failing_cell_is_retried_then_reported_while_the_rest_completes(tmp_path):
    study = tmp_path / "broken.yaml"
    data = _tiny_study() | {
        "conditions": {"open": {}, "broken": {"set": {"checkpoint": str(tmp_path / "none.pt")}}},
        "experiments": {"e": {"train": ["2r-open", "2r-broken"], "test": [{}]}},
        "retries": 1,
        "keep_replay": True,
    }
    study.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    result = tether("study", str(study), "--out", str(out), timeout=STUDY_DEADLINE_S, check=False)
    assert result.returncode == 1, result.stderr
    assert list((out / "cells/ddqn-2r-open/run/checkpoints/replay").glob("rows-*.npz"))
    assert "retry   train ddqn-2r-broken" in result.stdout
    assert "failed  train ddqn-2r-broken" in result.stdout
    failed = json.loads((out / "cells/ddqn-2r-broken/failed.json").read_text())
    assert failed["attempts"] == 2 and "learner exited with status 2" in failed["error"]
    results = json.loads((out / "results.json").read_text())
    assert [r["cell"] for r in results["rows"]] == ["ddqn-2r-open"]
    assert results["cells"]["ddqn-2r-broken"]["status"] == "failed"
    assert "failed: train ddqn-2r-broken" in (out / "report.md").read_text()


@pytest.fixture
def cluster(tmp_path, monkeypatch):
    """A Ray cluster on loopback: a head with no CPUs, so that every unit runs on one of its two
    worker nodes of 2 CPUs each (a training unit takes both of a node's). Every process of the
    cluster, the drivers' and the units' too, carries CLUSTER_MARK: none may outlive it."""
    from ray.cluster_utils import Cluster

    monkeypatch.setenv(CLUSTER_MARK, str(tmp_path))
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False})
    try:
        for _ in range(2):
            cluster.add_node(num_cpus=2)
        yield cluster
    finally:
        cluster.shutdown()
    _wait_until_gone(lambda path: marked_processes(CLUSTER_MARK, path), tmp_path,
                     "every process of the cluster")


@pytest.mark.timeout(3 * STUDY_DEADLINE_S)  # two study runs; each wait has its own deadline
def test_a_study_runs_on_the_worker_nodes_of_a_cluster_and_survives_losing_one(cluster, tmp_path):
    workers = {node.node_id for node in cluster.worker_nodes}
    whole = tmp_path / "whole"
    tether("study", CLUSTER_STUDY, "--out", str(whole), "--address", cluster.address,
           timeout=STUDY_DEADLINE_S)
    assert {e["node"] for e in _events(whole) if e["event"] == "started"} == workers  # never the head

    lost = tmp_path / "lost"
    driver = _start_study(CLUSTER_STUDY, lost, "--address", cluster.address)
    try:
        # The first cell's node goes away once the cell has a checkpoint: Ray runs the unit
        # again on the other node, which resumes the run from what the lost one wrote.
        _wait_for((lost / "cells/ddqn-2r-open/run/checkpoints/episode-00008.pt").is_file,
                  driver, "the first cell's first checkpoint")
        node = _started(lost, "train ddqn-2r-open")[0]["node"]
        cluster.remove_node(next(n for n in cluster.worker_nodes if n.node_id == node),
                            allow_graceful=False)
        assert driver.wait(timeout=STUDY_DEADLINE_S) == 0
    finally:
        if driver.poll() is None:
            driver.kill()
    again = _started(lost, "train ddqn-2r-open")
    assert len(again) == 2 and again[1]["node"] != node
    assert "resumed after" in (lost / "cells/ddqn-2r-open/logs/train.log").read_text()
    assert _measured(lost) == _measured(whole)
    _wait_until_gone(_study_processes, lost, "every process of the study")


def test_a_directory_keeps_one_study(tmp_path):
    first, second = tmp_path / "a.yaml", tmp_path / "b.yaml"
    first.write_text(yaml.safe_dump(_tiny_study()))
    second.write_text(yaml.safe_dump(_tiny_study() | {"test_episodes": 3}))
    from tether.study.store import prepare

    prepare(tmp_path / "out", first)
    with pytest.raises(StudyError, match="differs from this one's"):
        prepare(tmp_path / "out", second)


def test_a_held_out_stream_added_later_continues_the_directory_and_plans_its_units(tmp_path):
    first, later = tmp_path / "a.yaml", tmp_path / "b.yaml"
    tiny = _tiny_study() | {"seeds": [0, 1]}
    first.write_text(yaml.safe_dump(tiny))
    later.write_text(yaml.safe_dump(tiny | {"holdout": {"stream_seed": 7, "episodes": 3,
                                                         "seeds": [1]}}))
    from tether.study.estimate import plan, plan_lines
    from tether.study.store import prepare

    prepare(tmp_path / "out", first)
    study = prepare(tmp_path / "out", later)  # measured beside the experiment, not part of it
    assert study.holdout.stream_seed == 7
    found = cells(study)
    held = [(u.cell.name, u.point.name) for u in plan(tmp_path / "out", study, found)
            if u.kind == "holdout"]
    assert held == [("ddqn-2r-open-s1", "2r-open")]  # seed 1's cell alone, at its one point
    lines = plan_lines(tmp_path / "out", study, found)
    assert "    holdout 2r-open: 3 episodes of run seed 7's validation stream" in "\n".join(lines)
    assert "1 held-out points of 3 episodes" in lines[-1]


def _tiny_study() -> dict:
    return {
        "name": "tiny",
        "methods": ["ddqn"],
        "training": {"ddqn": {"config": str(ROOT / "configs/ddqn-throughput.yaml"),
                              "set": {"episodes.count": 2}}},
        "conditions": {"open": {}},
        "set": {"world.max_ticks": 40, "sims.envs": 2, "training.tensorboard": False,
                "training.checkpoint_every_episodes": 1},
        "selection": {"episodes": 1},
        "test_episodes": 2,
        "test_envs": 2,
        "experiments": {"e": {"train": ["2r-open"], "test": [{}]}},
    }


def _start_study(study: str, out: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tether", "study", study, "--out", str(out), *args],
                            cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _events(out: Path) -> list[dict]:
    path = out / "events.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def _started(out: Path, unit: str) -> list[dict]:
    return [e for e in _events(out) if e["event"] == "started" and e["unit"] == unit]


def _measured(out: Path) -> list[dict]:
    """The study's result rows without what depends on when and where they were run."""
    rows = json.loads((out / "results.json").read_text())["rows"]
    return [{k: v for k, v in row.items() if not k.endswith("wall_s") and k != "test_provenance"}
            for row in rows]


def _study_processes(out: Path) -> list[int]:
    """Processes started for the study in ``out`` (they carry TETHER_STUDY=out)."""
    return marked_processes("TETHER_STUDY", out)


def _wait_for(condition, process: subprocess.Popen | None, what: str, explain=str) -> None:
    wait_for(condition, process, what, STUDY_DEADLINE_S, explain)


def _wait_until_gone(processes, path: Path, what: str) -> None:
    """Wait for ``processes(path)`` to be none; if some stay, the failure names each with its
    parent chain, state and CPU time: which level was left behind, and why."""
    _wait_for(lambda: not processes(path), None, f"{what} to end",
              lambda: "".join(f"\n  {_describe(pid)}" for pid in processes(path)))


def _describe(pid: int) -> str:
    chain = []
    while pid > 1:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            command = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:120]
        except OSError:
            break
        cpu_s = (int(stat[11]) + int(stat[12])) / os.sysconf("SC_CLK_TCK")
        chain.append(f"{pid} [{stat[0]}, {cpu_s:.1f} s CPU] {' '.join(command.split())}")
        pid = int(stat[1])
    return " <- ".join(chain) + (f" <- {pid}" if pid <= 1 else "")
