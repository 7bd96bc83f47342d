"""The study's cost against its estimate, on a study directory made by hand: the report's
numbers recompute from the study files and events.jsonl, the early-stop share plans a
stop_when run as docs/study.md says, and a kind of unit none of which is done reads as such."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT
from tether.study.command import redraw
from tether.study.cost import wall_time
from tether.study.estimate import cell_config, estimate_s, expected_episodes, plan, wall_s
from tether.study.results import EVENTS_FILE, cell_dir, model_path, write_json
from tether.study.spec import Estimate, cells, parse_study
from tether.study.store import prepare

pytest.importorskip("scipy")  # the report pools each point's seeds with it
EVENTS = [  # a first run, then one resumed after a gap; the test stopped at 200 never ends
    (0, "started", "train dqn-4r-open", None), (100, "done", "train dqn-4r-open", 98.0),
    (100, "started", "test dqn-4r-open 4r-cyl2", None), (101, "started", "test dqn-4r-open 4r-cyl4", None),
    (160, "done", "test dqn-4r-open 4r-cyl2", 59.5), (200, "started", "test dqn-4r-open 2r-open", None),
    (1000, "started", "test dqn-4r-open 4r-cyl4", None), (1050, "done", "test dqn-4r-open 4r-cyl4", 49.0),
]


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory) -> Path:
    """One DQN cell with the fast recipe (it stops early), trained and tested at two of its
    three points, with the events of two runs of the driver."""
    root = tmp_path_factory.mktemp("study")
    study_file = root / "study.yaml"
    study_file.write_text(yaml.safe_dump({
        "name": "by-hand", "methods": ["dqn"],
        "training": {"dqn": {"config": str(ROOT / "configs/dqn-fast.yaml"),
                             "set": {"episodes.count": 300}}},
        "conditions": {"open": {}},
        "experiments": {"mixed": {"train": ["4r-open"], "test": [
            {"robots": 2}, {"scenario": "cylinders", "obstacles": 2},
            {"scenario": "cylinders", "obstacles": 4}]}},
    }))
    out = root / "out"
    cell = cells(prepare(out, study_file))[0]
    model_path(out, cell).parent.mkdir(parents=True, exist_ok=True)
    model_path(out, cell).write_bytes(b"a model")
    write_json(cell_dir(out, cell) / "trained.json", {
        "episodes": 70, "env_ticks": 300_000, "wall_s": 60.0, "selected_checkpoint": "episode-00070.pt",
        "validation": {"episodes": 20, "successes": 20, "success_rate": 1.0}, "provenance": None})
    for name in ("4r-cyl2", "4r-cyl4"):
        write_json(cell_dir(out, cell) / "tests" / f"{name}.json", {
            "episodes": 500, "successes": 400, "success_rate": 0.8, "mean_ticks": 3000.0, "wall_s": 50.0})
    (out / EVENTS_FILE).write_text("".join(
        json.dumps({"time": 1e9 + t, "event": e, "unit": u} | ({"wall_s": w} if w else {})) + "\n"
        for t, e, u, w in EVENTS))
    redraw(out)
    return out


def _loaded(out: Path):
    from tether.study.store import load_resolved

    study = load_resolved(out)
    return study, cells(study)[0], json.loads((out / "results.json").read_text())["cost"]


def test_the_cost_table_recomputes_from_the_study_files_and_events(study_dir):
    study, cell, cost = _loaded(study_dir)
    points = {p.name: p for p, _, _ in cell.points}
    train, test = cost["kinds"]["train"], cost["kinds"]["test"]
    assert (train["done"], train["actual_s"]) == (1, 98.0)
    assert train["estimate_s"] == pytest.approx(estimate_s(study_dir, study, cell, None))
    assert train["ratio"] == pytest.approx(98.0 / train["estimate_s"])
    assert (test["done"], test["actual_s"]) == (2, 59.5 + 49.0)
    assert test["estimate_s"] == pytest.approx(estimate_s(study_dir, study, cell, points["4r-cyl2"])
                                               + estimate_s(study_dir, study, cell, points["4r-cyl4"]))
    left = estimate_s(study_dir, study, cell, points["2r-open"])
    assert (test["left"], train["left"]) == (1, 0)
    assert test["left_estimate_s"] == pytest.approx(left)
    assert test["left_rescaled_s"] == pytest.approx(left * test["ratio"])
    assert cost["left_wall_s"] == pytest.approx(left * test["ratio"] / cost["cpus"])
    assert cost["plan_wall_s"] == pytest.approx(wall_s(plan(study_dir, study, [cell]), cost["cpus"]))
    report = (study_dir / "report.md").read_text()
    assert "| train | 1 | " in report and f"| {train['ratio']:.2f} | 0 | — | — |" in report
    assert "| test | 2 | " in report and f"| {test['ratio']:.2f} | 1 | " in report


def test_the_wall_time_is_the_span_and_the_time_units_ran(study_dir):
    _, _, cost = _loaded(study_dir)
    assert cost["span_s"] == pytest.approx(1050)  # the first start to the last end, gap included
    assert cost["busy_s"] == pytest.approx(160 + 50)  # the unfinished start at 200 counts nowhere
    assert wall_time([]) == (0.0, 0.0)


def test_a_kind_with_no_unit_done_reads_as_such(study_dir):
    _, _, cost = _loaded(study_dir)
    assert cost["kinds"]["record"] == {
        "done": 0, "estimate_s": 0.0, "actual_s": 0.0, "ratio": None, "left": 0,
        "left_estimate_s": 0.0, "left_rescaled_s": 0.0}
    assert "| record | none done | — | — | — | 0 | — | — |" in (study_dir / "report.md").read_text()


def test_a_run_that_stops_early_is_planned_at_the_early_stop_share(study_dir):
    study, cell, _ = _loaded(study_dir)
    config = cell_config(study_dir, cell)
    assert config.training.stop_when is not None and config.episodes.count == 300
    rates, ticks = study.estimate, config.world.max_ticks
    for share in (0.25, 0.5, 1.0):
        planned = replace(study, estimate=replace(rates, early_stop_share=share))
        episodes = 300 * share
        assert expected_episodes(planned, config) == episodes
        per_tick = (4 / rates.sim_robot_ticks_per_s
                    + config.training.updates_per_env_tick * rates.update_ms["dqn"] / 1000)
        checkpoints = math.ceil(episodes / config.training.checkpoint_every_episodes)
        tried = len(range(checkpoints)[::study.selection.every][:study.selection.last])
        selection = tried * (rates.launch_s + study.selection.episodes * ticks * rates.episode_length
                             * 4 / rates.test_robot_ticks_per_s)
        assert estimate_s(study_dir, planned, cell, None) == pytest.approx(
            rates.launch_s + episodes * ticks * rates.train_episode_length * per_tick + selection)


def test_a_run_without_stop_when_is_planned_at_all_its_episodes():
    study = parse_study({
        "name": "tiny", "methods": ["ddqn"],
        "training": {"ddqn": {"config": "configs/ddqn-throughput.yaml", "set": {"episodes.count": 40}}},
        "conditions": {"open": {}}, "experiments": {"e": {"train": ["4r-open"], "test": [{}]}},
        "estimate": {"early_stop_share": 0.1},
    })
    config = cell_config(ROOT, cells(study)[0])
    assert config.training.stop_when is None and expected_episodes(study, config) == 40
    assert Estimate().early_stop_share == 0.5
