"""The study's breakdown of test outcomes by layout (tether.study.breakdown): each grouping against
the layouts computed here, the outcomes gather reads back and restore writes, and the report's
table, on a study directory written by hand."""

from __future__ import annotations

import dataclasses
import json
import math
import random
import shutil
from pathlib import Path

import numpy as np
import pytest

from learner.seeds import episode_seed
from protocol.scenarios import make_params
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.layout import make_layout
from sim_server.physics import CYLINDER_RADIUS_M
from tests.test_study_report import fabricated
from tether.study import breakdown
from tether.study.command import redraw
from tether.study.results import cell_dir, gather, restore
from tether.study.spec import TestPoint as Point
from tether.study.spec import cells
from tether.study.store import load_resolved

WORLD = WorldSettings()
FAILING = Point(robots=4, failures=0.75)
GATE = Point(robots=4, scenario="gate", gate_opening_m=4.0)
EPISODES = 500


def _layout(index: int, scenario: str = "open", params: dict | None = None, failures: float = 0.0):
    spec = EpisodeSpec(env=0, seed=episode_seed("test", 0, index), robots=4, scenario=scenario,
                       params=make_params(scenario, params or {}), failure_max_fraction=failures)
    return make_layout(spec, WORLD)


def _drawn_to_fail(count: int) -> list[int]:
    """How many robots each of the first test episodes at 4 robots, 75 % failing, draws to fail."""
    return [int(np.sum(_layout(i, failures=0.75).fail_tick >= 0)) for i in range(count)]


def test_episodes_with_failures_group_by_the_robots_drawn_to_fail():
    drawn = _drawn_to_fail(40)
    groups = breakdown.episode_groups(FAILING, WORLD, 40)
    assert [g.order for g in groups] == drawn and {g.words for g in groups} == {
        "0 failing", "1 failing", "2 failing", "3 failing"}


def _sampled_clearance(layout) -> float:
    """The least distance, over 4,001 points of the straight line, to any box of the layout."""
    start, goal = layout.cylinder_xy, layout.goal_xy
    end = goal - (goal - start) / np.linalg.norm(goal - start) * WORLD.success_radius_m
    points = start + np.linspace(0.0, 1.0, 4001)[:, None] * (end - start)
    least = math.inf
    for cx, cy, half_w, half_h, angle in layout.boxes:
        turn = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        local = np.abs((points - (cx, cy)) @ turn)
        outside = np.maximum(local - (half_w, half_h), 0.0)
        least = min(least, float(np.min(np.hypot(outside[:, 0], outside[:, 1]))))
    return least


def test_a_gate_episode_is_open_where_the_sampled_straight_line_clears_the_wall():
    groups = breakdown.episode_groups(GATE, WORLD, 30)
    clearances = [_sampled_clearance(_layout(i, "gate", {"gate_opening_m": 4.0})) for i in range(30)]
    clear = [(g, c) for g, c in zip(groups, clearances, strict=True)
             if abs(c - CYLINDER_RADIUS_M) > 0.01]  # the sampling's own error stays below this
    assert len(clear) >= 25
    assert all((g == breakdown.OPEN) == (c > CYLINDER_RADIUS_M) for g, c in clear)
    assert {g for g, _ in clear} == {breakdown.OPEN, breakdown.BLOCKED}


@pytest.mark.parametrize(("box", "is_open"), [
    ((4.0, 1.0, 0.5, 0.45, 0.0), True),  # 0.55 m beside the line
    ((4.0, 1.0, 0.5, 0.55, 0.0), False),  # 0.45 m beside it
    ((4.0, 1.2, 1.0, 0.1, 0.0), True),  # lying flat, 1.1 m away ...
    ((4.0, 1.2, 1.0, 0.1, math.pi / 4), False),  # ... turned, a corner 0.42 m from it
    ((9.0, 0.0, 0.4, 0.4, 0.0), True),  # across the goal: the line stops 2 m short of it
    ((4.0, 0.0, 0.1, 3.0, 0.0), False),  # across the line
])
def test_the_straight_line_keeps_the_cylinder_radius_from_each_box(box, is_open):
    layout = dataclasses.replace(_layout(0, "gate", {"gate_opening_m": 4.0}),
                                 cylinder_xy=np.array([0.0, 0.0]), goal_xy=np.array([10.0, 0.0]),
                                 boxes=np.array([box]))
    assert breakdown.line_open(layout, WORLD.success_radius_m) is is_open


def test_outcomes_pool_by_group_over_seeds_and_must_cover_every_episode():
    groups = breakdown.episode_groups(FAILING, WORLD, 40)
    first, second = "1" * 40, "".join(random.Random(3).choice("01") for _ in range(40))
    pooled = breakdown.pooled([(FAILING, WORLD, first), (FAILING, WORLD, second)])
    for group in set(groups):
        mine = [i for i, g in enumerate(groups) if g == group]
        assert pooled[group] == (len(mine) + sum(second[i] == "1" for i in mine), 2 * len(mine))
    with pytest.raises(ValueError, match="39 outcomes for 40 episodes"):
        breakdown.tally(groups, first[:39])


def _outcomes(seed: int, drawn: list[int]) -> str:
    """Seed 0 fails where 3 robots fail, seed 1 also on odd episodes with 2; seed 2 keeps none."""
    return "".join("1" if k < 3 - seed or (k < 3 and i % 2 == 0) else "0" for i, k in enumerate(drawn))


@pytest.fixture(scope="module")
def failing_dir(tmp_path_factory) -> Path:
    """DQN tested at 4 robots, 75 % failing: seed 0's outcomes only in its test's records (tested
    before point files kept them), seed 1's in its point file, seed 2's nowhere."""
    drawn = _drawn_to_fail(EPISODES)
    ones = tuple(_outcomes(seed, drawn).count("1") for seed in (0, 1)) + (250,)
    out = fabricated(tmp_path_factory.mktemp("failing"), {"resilience": {
        "train": ["4r-open"], "test": [{"failures": 0.75}]}}, {FAILING.name: ones})
    records = [{"episode": i, "seed": episode_seed("test", 0, i), "success": o == "1", "ticks": 9}
               for i, o in enumerate(_outcomes(0, drawn))]
    random.Random(0).shuffle(records)  # a test's records land in the order episodes finish
    run_dir = cell_dir(out, "dqn-4r-open-s0") / "tests" / FAILING.name
    run_dir.mkdir(parents=True)
    (run_dir / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    point = cell_dir(out, "dqn-4r-open-s1") / "tests" / f"{FAILING.name}.json"
    point.write_text(json.dumps(json.loads(point.read_text()) | {"outcomes": _outcomes(1, drawn)}))
    redraw(out)
    return out


def _rows(out: Path) -> dict[str, dict]:
    return {r["cell"]: r for r in json.loads((out / "results.json").read_text())["rows"]}


def test_gather_reads_outcomes_from_a_tests_records_and_keeps_them_out_of_the_csv(failing_dir):
    drawn = _drawn_to_fail(EPISODES)
    rows = _rows(failing_dir)
    assert rows["dqn-4r-open-s0"]["outcomes"] == _outcomes(0, drawn)
    assert rows["dqn-4r-open-s1"]["outcomes"] == _outcomes(1, drawn)
    assert rows["dqn-4r-open-s2"]["outcomes"] is None
    assert "outcomes" not in (failing_dir / "results.csv").read_text().splitlines()[0]


def test_restore_writes_the_outcomes_back(failing_dir, tmp_path):
    seeded = tmp_path / "seeded"
    shutil.copytree(failing_dir, seeded)
    for tests in seeded.glob("cells/*/tests"):
        shutil.rmtree(tests)  # a fresh checkout: results.json and the models alone
    study = load_resolved(seeded)
    assert restore(seeded, study, cells(study)) == 3
    point = json.loads((cell_dir(seeded, "dqn-4r-open-s0") / "tests" / f"{FAILING.name}.json").read_text())
    assert point["outcomes"] == _rows(failing_dir)["dqn-4r-open-s0"]["outcomes"]
    again = {r["cell"]: r["outcomes"] for r in gather(seeded, study, cells(study))["rows"]}
    assert again == {cell: r["outcomes"] for cell, r in _rows(failing_dir).items()}


def test_the_report_breaks_each_failure_point_down_by_robots_failing(failing_dir):
    drawn = _drawn_to_fail(EPISODES)
    counts = []
    for k in range(4):
        mine = [i for i, d in enumerate(drawn) if d == k]
        successes = sum(_outcomes(seed, drawn)[i] == "1" for seed in (0, 1) for i in mine)
        counts.append(f"{successes}/{2 * len(mine)}")
    report = (failing_dir / "report.md").read_text()
    section = report.split("### Which test episodes fail")[1].split("\n## ")[0]
    assert "| model | test | seeds | 0 failing | 1 failing | 2 failing | 3 failing |" in section
    assert ("| DQN, 4 robots, open arena | 4 robots, open arena, up to 75 % failing "
            f"| 0, 1; no outcomes for 2 | {' | '.join(counts)} |") in section
    none_fail, three_fail = 2 * drawn.count(0), 2 * drawn.count(3)
    assert counts[0] == f"{none_fail}/{none_fail}" and counts[3] == f"0/{three_fail}"
