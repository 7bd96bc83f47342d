"""Episode layouts: pure functions of the seed, within the ranges of docs/task.md, for every scenario."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest

from protocol import scenarios as wire
from protocol.scenarios import FLAT_KEYS, from_flat
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.layout import (
    CYLINDER_START_X_M,
    CYLINDER_START_Y_M,
    FAILURE_TICK_END,
    FIXED_GOAL_M,
    GOAL_X_M,
    GOAL_Y_M,
    NEVER,
    Layout,
    make_layout,
)
from sim_server.physics import ARENA_HALF_WIDTH_M, ATTACH_RADIUS_M, ROBOT_RADIUS_M
from sim_server.scenarios import get_scenario, scenario_names
from sim_server.scenarios.cylinders import OBSTACLE_RADIUS_M, OBSTACLE_X_RANGE_M, OBSTACLE_Y_RANGE_M
from sim_server.scenarios.gate import GATE_THICKNESS_M, GATE_X_RANGE_M
from sim_server.world import build_world

SEEDS = range(40)
FOOTPRINT_M = ATTACH_RADIUS_M + ROBOT_RADIUS_M


def spec_for(scenario: str, seed: int, **overrides) -> EpisodeSpec:
    """A spec that exercises every option of ``scenario``, plus failures."""
    options = {"obstacles": 4, "gate_opening_m": 5.0, "failure_max_fraction": 0.5, "robots": 6, **overrides}
    flat = {key: options.pop(key) for key in FLAT_KEYS}
    return EpisodeSpec(env=0, seed=seed, scenario=scenario, params=from_flat(scenario, flat, {}), **options)


def layout_bytes(layout: Layout) -> list[bytes]:
    """Every field of a layout, as bytes."""
    out = []
    for field in fields(layout):
        value = getattr(layout, field.name)
        out.append(value.tobytes() if isinstance(value, np.ndarray) else repr(value).encode())
    return out


@pytest.mark.parametrize("scenario", scenario_names())
def test_same_seed_gives_the_same_world_bit_for_bit(scenario):
    for seed in (0, 7, 2**63 - 1):
        first = make_layout(spec_for(scenario, seed), WorldSettings())
        again = make_layout(spec_for(scenario, seed), WorldSettings())
        assert layout_bytes(first) == layout_bytes(again)
        a, b = build_world(first), build_world(again)
        poses = [[(*body.position, body.angle) for body in w.world.bodies] for w in (a, b)]
        assert poses[0] == poses[1]


@pytest.mark.parametrize("scenario", scenario_names())
def test_different_seeds_give_different_worlds(scenario):
    layouts = [make_layout(spec_for(scenario, seed), WorldSettings()) for seed in SEEDS]
    starts = {tuple(layout.cylinder_xy) for layout in layouts}
    goals = {tuple(layout.goal_xy) for layout in layouts}
    offsets = {layout.attach_offset_rad for layout in layouts}
    assert len(starts) == len(goals) == len(offsets) == len(SEEDS)


@pytest.mark.parametrize("scenario", scenario_names())
def test_start_goal_and_robots_within_spec(scenario):
    for seed in SEEDS:
        layout = make_layout(spec_for(scenario, seed), WorldSettings())
        x, y = layout.cylinder_xy
        assert CYLINDER_START_X_M[0] <= x <= CYLINDER_START_X_M[1]
        assert CYLINDER_START_Y_M[0] <= y <= CYLINDER_START_Y_M[1]
        assert GOAL_X_M[0] <= layout.goal_xy[0] <= GOAL_X_M[1]
        assert GOAL_Y_M[0] <= layout.goal_xy[1] <= GOAL_Y_M[1]
        poses = layout.robot_start_poses()
        offsets = poses[:, :2] - layout.cylinder_xy
        np.testing.assert_allclose(np.hypot(*offsets.T), ATTACH_RADIUS_M)
        facing = np.arctan2(-offsets[:, 1], -offsets[:, 0])  # toward the cylinder centre
        np.testing.assert_allclose(np.cos(poses[:, 2] - facing), 1.0)
        spacing = np.diff(np.unwrap(np.arctan2(offsets[:, 1], offsets[:, 0])))
        np.testing.assert_allclose(np.mod(spacing, 2 * math.pi), 2 * math.pi / len(poses))
        assert -math.pi <= layout.attach_offset_rad <= math.pi
        for cx, cy, radius in layout.discs:
            assert math.hypot(cx - x, cy - y) >= radius + FOOTPRINT_M
        for cx, _, half_w, _, _ in layout.boxes:
            assert cx - half_w >= x + FOOTPRINT_M


def test_fixed_goal_variant_changes_only_the_goal():
    spec = spec_for("cylinders", 5)
    drawn = make_layout(spec, WorldSettings())
    fixed = make_layout(spec, WorldSettings(goal="fixed"))
    assert tuple(fixed.goal_xy) == FIXED_GOAL_M
    goal = [f.name for f in fields(Layout)].index("goal_xy")
    drawn_bytes, fixed_bytes = layout_bytes(drawn), layout_bytes(fixed)
    del drawn_bytes[goal], fixed_bytes[goal]
    assert drawn_bytes == fixed_bytes


@pytest.mark.parametrize("count", [0, 1, 2, 4, 12])
def test_cylinders_obstacles_count_size_and_range(count):
    for seed in SEEDS:
        discs = make_layout(spec_for("cylinders", seed, obstacles=count), WorldSettings()).discs
        assert discs.shape == (count, 3)
        assert np.all(discs[:, 2] == OBSTACLE_RADIUS_M)
        assert np.all((OBSTACLE_X_RANGE_M[0] <= discs[:, 0]) & (discs[:, 0] <= OBSTACLE_X_RANGE_M[1]))
        assert np.all((OBSTACLE_Y_RANGE_M[0] <= discs[:, 1]) & (discs[:, 1] <= OBSTACLE_Y_RANGE_M[1]))


@pytest.mark.parametrize("opening", [4.0, 4.5, 7.25, 9.9])
def test_gate_leaves_one_opening_of_the_given_width(opening):
    centres = []
    for seed in SEEDS:
        boxes = make_layout(spec_for("gate", seed, gate_opening_m=opening), WorldSettings()).boxes
        assert 1 <= len(boxes) <= 2
        assert np.all(boxes[:, 2] == GATE_THICKNESS_M / 2) and np.all(boxes[:, 4] == 0.0)
        assert np.all(boxes[:, 0] == boxes[0, 0])
        assert GATE_X_RANGE_M[0] <= boxes[0, 0] <= GATE_X_RANGE_M[1]
        spans = sorted((cy - half_h, cy + half_h) for _, cy, _, half_h, _ in boxes)
        edges = [-ARENA_HALF_WIDTH_M, *(edge for span in spans for edge in span),
                 ARENA_HALF_WIDTH_M]
        gaps = [(low, high) for low, high in zip(edges[::2], edges[1::2], strict=True) if high - low > 1e-9]
        assert len(gaps) == 1 and gaps[0][1] - gaps[0][0] == pytest.approx(opening)
        centre = sum(gaps[0]) / 2
        assert abs(centre) <= ARENA_HALF_WIDTH_M - opening / 2 + 1e-9
        centres.append(centre)
    assert len(set(centres)) > 1


def test_gate_of_ten_metres_is_no_wall():
    assert make_layout(spec_for("gate", 3, gate_opening_m=10.0), WorldSettings()).boxes.shape == (0, 5)


@pytest.mark.parametrize("robots, fraction", [(4, 0.0), (4, 0.25), (4, 0.5), (4, 0.75), (8, 0.5),
                                              (10, 1.0)])
def test_failures_are_drawn_within_spec(robots, fraction):
    most = math.floor(fraction * robots)
    counts = set()
    for seed in range(200):
        fail_tick = make_layout(spec_for("open", seed, robots=robots,
                                         failure_max_fraction=fraction), WorldSettings()).fail_tick
        failing = fail_tick[fail_tick != NEVER]
        counts.add(len(failing))
        assert np.all((failing >= 0) & (failing < FAILURE_TICK_END))
    assert counts == set(range(most + 1))


def test_registry_knows_every_scenario_and_refuses_unknown_ones():
    assert set(scenario_names()) == set(wire.names()) >= {"open", "cylinders", "gate"}
    assert get_scenario("gate").params is wire.params_type("gate")
    with pytest.raises(ValueError, match="unknown scenario 'maze'"):
        get_scenario("maze")


def test_too_many_robots_to_fit_around_the_cylinder_is_refused():
    with pytest.raises(ValueError, match="fit around the cylinder"):
        make_layout(spec_for("open", 0, robots=23), WorldSettings())
