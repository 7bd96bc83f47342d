"""The study report's statistics, caveats, differences from the paper and verdicts, on a study
directory written by hand (three seeds, no processes run)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT
from tether.study import caveats, findings, holding, paper_diff
from tether.study.command import redraw
from tether.study.results import (
    cell_dir,
    holdout_file,
    model_path,
    read_json,
    restore,
    wilson_interval,
    write_json,
)
from tether.study.spec import cells
from tether.study.statistics import pooled, versus
from tether.study.store import load_resolved, paper_numbers, prepare

pytest.importorskip("scipy")

PAPER_FILE = ROOT / "configs/studies/paper-numbers.yaml"
LEARNED_THEN_LOST = {100: 12, 20: 0, 40: 19, 60: 10, 80: 20}
"""Seed 0's validated checkpoints (episode: successes of 20), out of order as nothing promises
it: 90 % first at episode 40, then one of the three later ones there."""
COUNTS = {  # successes of 500 per seed; the paper: 64.4 % at 4r-cyl2, 48.8 % at 4r-cyl4
    "4r-cyl2": (450, 460, 470),  # above the paper
    "4r-cyl4": (100, 150, 230),  # below it, and the seeds 26 points apart
}


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory) -> Path:
    """DQN trained on 4 robots over three seeds, tested at 2 and 4 obstacles, as unit files."""
    out = fabricated(tmp_path_factory.mktemp("study"), {"obstacles": {"train": ["4r-open"], "test": [
        {"scenario": "cylinders", "obstacles": 2}, {"scenario": "cylinders", "obstacles": 4}]}}, COUNTS)
    records = cell_dir(out, "dqn-4r-open-s2") / "run" / "episodes.jsonl"
    records.parent.mkdir(parents=True)
    records.write_text("".join(json.dumps({"episode": e, "success": False, "return_mean": -9.0}) + "\n"
                               for e in range(300)))
    write_json(cell_dir(out, "dqn-4r-open-s0") / "run" / "selection.json", {"tried": [
        {"checkpoint": f"episode-{episode:05d}.pt", "episodes": 20, "successes": successes,
         "success_rate": successes / 20, "mean_ticks": 2000.0}
        for episode, successes in LEARNED_THEN_LOST.items()]})
    redraw(out)
    return out


def fabricated(root: Path, experiments: dict, counts: dict[str, tuple[int, ...]],
               **more: object) -> Path:
    """A study directory of DQN on three seeds, trained and tested by hand (no processes run):
    ``counts`` gives each test point's successes of 500 per seed, ``more`` further keys of the
    study file. Returns the directory."""
    study_file = root / "study.yaml"
    study_file.write_text(yaml.safe_dump({
        "name": "by-hand", "methods": ["dqn"], "seeds": [0, 1, 2],
        "training": {"dqn": {"config": str(ROOT / "configs/dqn-fast.yaml"),
                             "set": {"episodes.count": 300}}},
        "conditions": {"open": {}}, "experiments": experiments, "paper": str(PAPER_FILE), **more,
    }))
    out = root / "out"
    study = prepare(out, study_file)
    for cell in cells(study):
        model_path(out, cell).parent.mkdir(parents=True, exist_ok=True)
        model_path(out, cell).write_bytes(b"a model")
        validation = {"episodes": 20, "successes": 17 if cell.seed == 1 else 20}
        write_json(cell_dir(out, cell) / "trained.json", {
            "episodes": 300, "env_ticks": 1000, "wall_s": 60.0, "selected_checkpoint": "episode-00100.pt",
            "validation": validation | {"success_rate": validation["successes"] / 20}, "provenance": None})
        for point, _, _ in cell.points:
            successes = counts[point.name][cell.seed]
            write_json(cell_dir(out, cell) / "tests" / f"{point.name}.json", {
                "episodes": 500, "successes": successes, "success_rate": successes / 500,
                "mean_ticks": 2000.0, "wall_s": 10.0})
    return out


def _results(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def test_the_report_intervals_recompute_from_results_json(study_dir):
    results = _results(study_dir)
    report = (study_dir / "report.md").read_text()
    assert len(results["points"]) == 2
    for point in results["points"]:
        rows = sorted((r for r in results["rows"] if r["point"] == point["point"]), key=lambda r: r["seed"])
        assert [r["seed"] for r in rows] == [0, 1, 2]
        again = pooled(tuple((r["successes"], r["episodes"]) for r in rows))
        assert (point["success_rate"], point["ci95_low"], point["ci95_high"]) == (
            again.rate, again.low, again.high)
        assert point["success_rate"] == pytest.approx(sum(COUNTS[point["point"]]) / 1500)
        assert f"{again.rate * 100:.1f} % [{again.low * 100:.1f}, {again.high * 100:.1f}]" in report
        for row in rows:  # each seed's own Wilson interval, as the row has it
            low, high = wilson_interval(row["successes"], row["episodes"])
            assert f"{row['success_rate'] * 100:.1f} % [{low * 100:.1f}, {high * 100:.1f}]" in report


def test_each_point_stands_beside_the_paper(study_dir):
    by_point = {p["point"]: p for p in _results(study_dir)["points"]}
    assert by_point["4r-cyl2"]["paper"] == 64.4 and by_point["4r-cyl2"]["vs_paper"] == "above"
    assert by_point["4r-cyl4"]["paper"] == 48.8 and by_point["4r-cyl4"]["vs_paper"] == "below"
    assert by_point["4r-cyl4"]["minus_paper"] == pytest.approx(32.0 - 48.8)
    report = (study_dir / "report.md").read_text()
    assert "| 64.4 % | +27.6 | above |" in report and "| 48.8 % | -16.8 | below |" in report


def test_above_overlaps_below():
    assert versus(70.0, 80.0, 64.4) == "above"
    assert versus(60.0, 70.0, 64.4) == "overlaps"
    assert versus(50.0, 60.0, 64.4) == "below"


def test_seeds_that_disagree_widen_the_interval_and_one_seed_is_its_episodes():
    agreeing, disagreeing = pooled(((400, 500),) * 3), pooled(((300, 500), (400, 500), (500, 500)))
    assert agreeing.rate == pytest.approx(0.8) and disagreeing.rate == pytest.approx(0.8)
    assert disagreeing.high - disagreeing.low > 3 * (agreeing.high - agreeing.low)
    alone = pooled(((400, 500),))  # the episodes' chance alone: about the Wilson interval's width
    low, high = wilson_interval(400, 500)
    assert alone.high - alone.low == pytest.approx(high - low, rel=0.15)
    assert pooled(((500, 500), (500, 500))) == pooled(((500, 500), (500, 500)))  # seeded


def test_results_json_names_each_cells_real_training_config(study_dir):
    cell = _results(study_dir)["cells"]["dqn-4r-open-s1"]
    assert cell["training_label"] == "dqn-fast"
    assert cell["run_config"]["episodes"]["count"] == 300 and cell["run_config"]["seed"] == 1
    assert cell["run_config"]["algorithm"]["gamma"] == 0.99  # dqn-fast's, not the paper's 0.99997
    assert cell["run_config"]["algorithm"]["target_update_interval"] == 1000  # a default, resolved


def test_caveats_fire_on_what_they_name_and_only_there(study_dir):
    results = _results(study_dir)
    noted = caveats.caveats(results)
    assert len(noted) == 4, noted
    assert noted[0].startswith("`dqn-4r-open-s0`: after episode-00040.pt first validated at 90 %, "
                               "1 of the 3 later checkpoints validated did.")
    assert "`dqn-4r-open-s1`: its selected checkpoint (episode-00100.pt) validated at 85.0 %" in noted[1]
    assert "`dqn-4r-open-s2`: not one of its 300 training episodes succeeded" in noted[2]
    assert "at 4r-cyl4: its seeds disagree by 26.0 points" in noted[3]
    report = (study_dir / "report.md").read_text()
    assert all(f"- {line}" in report for line in noted)
    validated = {"episodes": 20, "successes": 18, "success_rate": 0.9}
    calm = {"cells": {"c": {"training": {"episodes": 9, "successful_episodes": 1,
                                         "selected_checkpoint": "x", "validation": validated}}},
            "points": [{"method": "dqn", "kind": "4r-open", "point": "4r-open", "seed_spread": 0.2,
                        "seeds": [{"seed": 0, "success_rate": 0.5}, {"seed": 1, "success_rate": 0.7}]}]}
    assert caveats.caveats(calm) == []


def test_the_cells_table_shows_what_each_cell_kept_of_what_it_learned(study_dir):
    kept = _results(study_dir)["cells"]["dqn-4r-open-s0"]["training"]["validations"]
    assert [v["checkpoint"] for v in kept] == [f"episode-{e:05d}.pt" for e in (20, 40, 60, 80, 100)]
    report = (study_dir / "report.md").read_text()
    assert "| held at 90 % |" in report
    assert "| episode-00100.pt (20/20) | from episode-00040.pt: 1 of 3 |" in report
    assert "| episode-00100.pt (17/20) |  |" in report  # no validations recorded


@pytest.mark.parametrize(("tried", "expected"), [
    ({10: 0, 20: 17}, None),  # never at 90 %
    ({10: 0, 20: 18}, "from episode-00020.pt: none later"),  # stopped early there
    ({**{e: 19 for e in range(10, 110, 10)}, 110: 17}, "from episode-00010.pt: 9 of 10"),
])
def test_holding_counts_the_checkpoints_after_the_first_at_the_target(tried, expected):
    training = {"validations": holding.validations(
        [{"checkpoint": f"episode-{e:05d}.pt", "episodes": 20, "successes": n} for e, n in tried.items()])}
    kept = holding.held(training)
    assert (holding.words(kept) or None) == expected
    if kept is not None:
        assert kept.holds  # 9 of 10 is the least that holds


def test_every_line_of_the_differences_traces_to_a_config_key_and_the_papers_text(study_dir):
    paper = yaml.safe_load(PAPER_FILE.read_text())
    for entry in paper["setting"]:  # the data: what a line compares, it also shows
        assert entry["keys"] and set(entry.get("paper_value") or {}) <= set(entry["keys"]), entry
    from tether.study.store import load_resolved

    study = load_resolved(study_dir)
    lines = paper_diff.differences(study, _results(study_dir), paper_numbers(study_dir, study)["setting"])
    texts = {e["topic"]: e.get("paper") for e in paper["setting"]}
    assert lines and all(line.ours for line in lines)
    for line in lines:
        assert line.paper == texts[line.topic] or line.paper in [e.get("paper") for e in paper["setting"]]
        assert all(key in {k for e in paper["setting"] for k in e["keys"]} for key, _ in line.ours)
    by_topic = {line.topic: line for line in lines}
    assert by_topic["training episodes"].same == "no"
    assert dict(by_topic["training episodes"].ours)["episodes.count"] == "300"
    assert by_topic["checkpoints"].same == "yes"
    assert by_topic["target network"].same == "no"  # every 4,000 ticks, not the paper's 1,000
    assert dict(by_topic["target network"].ours)["derived.target_update_ticks"] == "4,000"
    assert "policy-based networks" not in by_topic  # no DDPG or TD3 cell in this study
    table = (study_dir / "report.md").read_text().split("## How this study differs from the paper")[1]
    rows = [r for r in table.split("\n## ")[0].splitlines() if r.startswith("| ") and "---" not in r][1:]
    assert len(rows) == len(lines) and all("`" in row for row in rows)
    assert "“updated every 1,000 learning iterations”" in table  # the paper's words, quoted


def test_training_curves_are_drawn_where_records_are(study_dir):
    report = (study_dir / "report.md").read_text()
    assert "![training curves of DQN](curves-dqn.png)" in report
    assert (study_dir / "curves-dqn.png").read_bytes()[:4] == b"\x89PNG"
    assert "No training records here for: dqn-4r-open-s0, dqn-4r-open-s1." in report


def test_a_directory_seeded_from_results_json_draws_the_curves_it_keeps(study_dir, tmp_path):
    kept = _results(study_dir)["cells"]["dqn-4r-open-s2"]["training"]["curve"]
    assert kept == {"episode": list(range(300)), "success": [0] * 300, "return_mean": [-9.0] * 300}
    seeded = tmp_path / "seeded"  # what a fresh checkout holds: results.json and the models
    shutil.copytree(study_dir, seeded, ignore=shutil.ignore_patterns("cells", "*.png"))
    study = load_resolved(seeded)
    assert restore(seeded, study, cells(study)) > 0
    redraw(seeded)
    report = (seeded / "report.md").read_text()
    assert "![training curves of DQN](curves-dqn.png)" in report
    assert (seeded / "curves-dqn.png").read_bytes()[:4] == b"\x89PNG"
    assert "No training records here for: dqn-4r-open-s0, dqn-4r-open-s1." in report
    assert _results(seeded)["cells"]["dqn-4r-open-s2"]["training"]["curve"] == kept


def _scalability(method: str, rates: dict[int, float], train_robots: int = 4) -> list[dict]:
    return [{"method": method, "kind": f"{train_robots}r-open", "experiments": ["scalability"],
             "train_robots": train_robots, "test_robots": n, "success_rate": r} for n, r in rates.items()]


def _verdict(claim: str, points: list[dict]) -> str:
    return findings.verdicts([{"id": claim, "experiment": "e", "paper": "p"}], points)[0].verdict


def test_the_findings_verdicts_follow_the_data():
    assert _verdict("dqn_scales_poorly", _scalability("dqn", {2: 0.5, 4: 0.9, 8: 0.95})) == "agrees"
    assert _verdict("dqn_scales_poorly", _scalability("dqn", {2: 0.95, 4: 0.9, 8: 0.5})) == "contradicts"
    assert _verdict("dqn_scales_poorly", _scalability("ddqn", {2: 0.5, 4: 0.9})) == "not testable"
    assert _verdict("ddqn_scales_up_not_down", _scalability("ddqn", {2: 0.4, 4: 1.0, 8: 0.97})) == "agrees"
    flat_down = _scalability("ddqn", {2: 1.0, 4: 1.0, 8: 0.5})
    assert _verdict("ddqn_scales_up_not_down", flat_down) == "contradicts"
    robust = _scalability("ddpg", {2: 0.85, 4: 0.98, 8: 0.97}) + _scalability("td3", {2: 0.9, 4: 0.95})
    assert _verdict("policy_robust_to_team_size", robust) == "agrees"
    assert _verdict("policy_robust_to_team_size", robust + _scalability("td3", {8: 0.5})) == "contradicts"
    obstacles = [{"method": "dqn", "kind": "4r-open", "experiments": ["obstacles"], "obstacles": n,
                  "success_rate": r} for n, r in ((2, 0.9), (4, 0.7))]
    assert _verdict("fewer_obstacles_easier", obstacles) == "agrees"
    obstacles[1]["success_rate"] = 0.95
    assert _verdict("fewer_obstacles_easier", obstacles) == "contradicts"
    gate = [{"method": "dqn", "experiments": ["gate"], "paper": 72.4, "vs_paper": "overlaps",
             "success_rate": 0.7, "ci95_low": 0.6, "ci95_high": 0.8}]
    assert _verdict("gate_like_paper", gate) == "agrees"
    assert _verdict("gate_like_paper", [gate[0] | {"vs_paper": "below"}]) == "contradicts"
    assert _verdict("value_stop_at_gate_midpoint", gate) == "not testable"
    assert _verdict("a claim nobody tests", gate) == "not testable"


def test_resilience_verdicts_follow_the_data():
    def point(method, trained, failures, rate):
        return {"method": method, "experiments": ["resilience"], "train_robots": 4,
                "train_failures": trained, "failures": failures, "success_rate": rate}

    widening = [point("dqn", 0.0, 0.0, 0.9), point("dqn", 0.0, 0.5, 0.5), point("dqn", 0.5, 0.5, 0.7),
                point("ddpg", 0.0, 0.0, 0.95), point("ddpg", 0.0, 0.5, 0.9)]
    assert _verdict("policy_more_resilient", widening) == "agrees"
    assert _verdict("value_trained_with_failures_better", widening) == "agrees"
    narrowing = [p | {"success_rate": 1.0} if p["method"] == "dqn" else p for p in widening]
    assert _verdict("policy_more_resilient", narrowing) == "contradicts"
    assert _verdict("value_trained_with_failures_better", narrowing) == "contradicts"


def test_the_provenance_writes_each_training_commit_once_with_the_cells_it_trained(tmp_path):
    out = fabricated(tmp_path, {"obstacles": {"train": ["4r-open"], "test": [
        {"scenario": "cylinders", "obstacles": 2}]}}, {"4r-cyl2": (400, 410, 420)})
    machine = {"cpu": "a CPU", "cores": 2, "system": "an OS", "gpu": None}
    for seed, commit in ((0, "a" * 40), (1, "b" * 40), (2, "a" * 40)):
        trained = cell_dir(out, f"dqn-4r-open-s{seed}") / "trained.json"
        summary = json.loads(trained.read_text())
        summary["provenance"] = {"code": {"commit": commit, "dirty": False},
                                 "versions": {"torch": "2"}, "machine": machine,
                                 "config_sha256": f"{seed}" * 64}
        trained.write_text(json.dumps(summary))
    redraw(out)
    report = (out / "report.md").read_text()
    assert ("\n## Provenance\n\nWhere this report and each model came from: "
            "[provenance.md](provenance.md).") in report
    provenance = (out / "provenance.md").read_text()
    where = "torch 2 | a CPU, 2 cores, no GPU |"
    assert f"| trained dqn-4r-open-s0, dqn-4r-open-s2 | {'a' * 40} | {where}" in provenance
    assert f"| trained dqn-4r-open-s1 | {'b' * 40} | {where}" in provenance
    assert "\n| what | commit | versions | machine |\n|---|---|---|---|\n| this report | " in provenance
    for commit in ("a" * 40, "b" * 40):  # written once, never again per cell, never in the report
        assert commit[:10] not in provenance.replace(commit, "", 1)
        assert commit[:10] not in report
    assert _results(out)["cells"]["dqn-4r-open-s1"]["training"]["provenance"]["config_sha256"] == "1" * 64


def test_the_held_out_stream_stands_beside_each_test_and_survives_a_fresh_checkout(tmp_path):
    out = fabricated(tmp_path, {"obstacles": {"train": ["4r-open"], "test": [
        {"scenario": "cylinders", "obstacles": 2}, {"scenario": "cylinders", "obstacles": 4}]}},
        COUNTS, holdout={"stream_seed": 7, "episodes": 100})
    study = load_resolved(out)
    first = cells(study)[0]
    assert [c.seed for c in cells(study) if c.held_out(study)] == [0]
    for point, successes in zip((p for p, _, _ in first.points), (90, 30), strict=True):
        write_json(holdout_file(out, first, point), {
            "stream_seed": 7, "episodes": 100, "successes": successes,
            "success_rate": successes / 100, "mean_ticks": 2000.0, "wall_s": 3.0,
            "outcomes": "1" * successes + "0" * (100 - successes)})
    stale = cells(study)[1]  # another stream: not the measurement this study asks for
    write_json(holdout_file(out, stale, first.points[0][0]), {
        "stream_seed": 8, "episodes": 100, "successes": 1, "success_rate": 0.01})
    redraw(out)
    rows = {(r["cell"], r["point"]): r for r in _results(out)["rows"]}
    assert rows[("dqn-4r-open-s0", "4r-cyl2")]["holdout"]["successes"] == 90
    assert rows[("dqn-4r-open-s1", "4r-cyl2")]["holdout"] is None
    report = (out / "report.md").read_text()
    # Seed 0 tests at 450 / 500 and 100 / 500; held out at 90 / 100 and 30 / 100.
    low, high = (100 * x for x in wilson_interval(90, 100))
    assert f"| 90.0 % [{low:.1f}, {high:.1f}] | +0.0 |" in report
    assert "2 points: the test rate lies inside the held-out rate's interval (the wider, of " \
           "fewer episodes) at 1; held-out − test has median +5.0 points, from +0.0 to +10.0." \
           in report  # 20 % lies below 30 of 100's interval, [21.9, 39.6]
    assert "- `dqn-4r-open-s0` at 4r-cyl4: 20.0 % on the test seeds lies outside the interval of " \
           "its held-out rate, 30.0 % [21.9, 39.6]." in report
    assert "`dqn-4r-open-s0` at 4r-cyl2: 90.0 %" not in report

    seeded = tmp_path / "seeded"  # what a fresh checkout holds: results.json and the models
    shutil.copytree(out, seeded, ignore=shutil.ignore_patterns("cells", "*.png"))
    study = load_resolved(seeded)
    assert restore(seeded, study, cells(study)) > 0
    restored = read_json(holdout_file(seeded, first, first.points[0][0]))
    assert restored["successes"] == 90 and restored["restored_from"] == "results.json"
    redraw(seeded)
    again = {(r["cell"], r["point"]): r["holdout"] for r in _results(seeded)["rows"]}
    assert again == {key: row["holdout"] for key, row in rows.items()}
