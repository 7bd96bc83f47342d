"""Which test episodes a model fails: a test point's outcomes (results.json ``outcomes``, one
'1' or '0' per test episode) grouped by a property of each episode's layout, so a reader sees
what limits a model rather than one pooled rate.

- at a point with failures: by how many robots the layout draws to fail;
- at a gate: by whether the straight line to the goal is open, the cylinder's path from its
  start to the edge of the success radius clear of the wall by the cylinder's radius (a team
  that drives straight at the goal passes the opening).

A test episode's layout is a pure function of its seed (sim_server.layout), and the test stream
is the same for every cell, so the groups are computed from the seeds, once per point and world.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import Box2D
import numpy as np

from learner.seeds import episode_seed
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.layout import FAILURE_TICK_END, NEVER, Layout, make_layout
from sim_server.physics import CYLINDER_RADIUS_M
from tether.study.spec import TestPoint


class Group(NamedTuple):
    """A column of the breakdown; groups sort in the order they are shown."""

    order: int
    words: str


_IDENTITY = Box2D.b2Transform()
_IDENTITY.SetIdentity()
OPEN, BLOCKED = Group(0, "straight line open"), Group(1, "straight line blocked")
BY_FAILING = ("with failures: by how many robots the episode draws to fail (each at a tick "
              f"drawn from its first {FAILURE_TICK_END:,})")
BY_LINE = ("at a gate: by whether the straight line from the cylinder's start to the goal's "
           "success radius keeps the cylinder's radius from the wall (a team that drives "
           "straight at the goal passes the opening)")


def grouped_by(point: TestPoint) -> str | None:
    """How the point's episodes are grouped, in words; None where they are not."""
    if point.failures > 0:
        return BY_FAILING
    return BY_LINE if point.scenario == "gate" else None


@lru_cache(maxsize=64)
def episode_groups(point: TestPoint, world: WorldSettings, count: int) -> tuple[Group, ...]:
    """The group of each of the point's first ``count`` test episodes, in test-stream order."""
    params = point.settings()
    groups = []
    for index in range(count):
        spec = EpisodeSpec(env=0, seed=episode_seed("test", 0, index), robots=point.robots,
                           scenario=point.scenario, params=params,
                           failure_max_fraction=point.failures)
        layout = make_layout(spec, world)
        groups.append(_failing(layout) if point.failures > 0 else
                      OPEN if line_open(layout, world.success_radius_m) else BLOCKED)
    return tuple(groups)


def _failing(layout: Layout) -> Group:
    drawn = int(np.count_nonzero(layout.fail_tick != NEVER))
    return Group(drawn, f"{drawn} failing")


def line_open(layout: Layout, success_radius_m: float) -> bool:
    """The segment from the cylinder's start to the point ``success_radius_m`` short of the goal
    keeps the cylinder's radius from every box of the layout, measured by Box2D's own distance
    query on the boxes as the simulator builds them (sim_server.world)."""
    start = layout.cylinder_xy
    towards = layout.goal_xy - start
    end = start + towards * (1.0 - success_radius_m / float(np.hypot(*towards)))
    path = Box2D.b2EdgeShape(vertices=[tuple(start), tuple(end)])
    return all(_distance(path, Box2D.b2PolygonShape(box=(half_w, half_h, (cx, cy), angle)))
               >= CYLINDER_RADIUS_M for cx, cy, half_w, half_h, angle in layout.boxes.tolist())


def _distance(a: Box2D.b2Shape, b: Box2D.b2Shape) -> float:
    """Least distance between two shapes in world coordinates, 0 where they overlap, m."""
    return Box2D.b2Distance(shapeA=a, shapeB=b, transformA=_IDENTITY, transformB=_IDENTITY,
                            useRadii=False).distance


def tally(groups: tuple[Group, ...], outcomes: str) -> dict[Group, tuple[int, int]]:
    """Successes and episodes per group; ``outcomes`` has one character per episode."""
    if len(outcomes) != len(groups):
        raise ValueError(f"{len(outcomes)} outcomes for {len(groups)} episodes")
    counts: dict[Group, tuple[int, int]] = {}
    for group, outcome in zip(groups, outcomes, strict=True):
        won, seen = counts.get(group, (0, 0))
        counts[group] = (won + (outcome == "1"), seen + 1)
    return counts


def pooled(seeds: list[tuple[TestPoint, WorldSettings, str]]) -> dict[Group, tuple[int, int]]:
    """Each group's successes and episodes summed over seeds (point, world, outcomes)."""
    total: dict[Group, tuple[int, int]] = {}
    for point, world, outcomes in seeds:
        for group, (won, seen) in tally(episode_groups(point, world, len(outcomes)),
                                        outcomes).items():
            before = total.get(group, (0, 0))
            total[group] = (before[0] + won, before[1] + seen)
    return total


def table(lines: list[tuple[str, str, list[tuple[int, bool]], dict[Group, tuple[int, int]]]]
          ) -> list[str]:
    """A row per (model, test point, its seeds with whether each kept its outcomes, the groups
    pooled over those that did); a column per group seen."""
    columns = sorted({group for *_, counts in lines for group in counts})
    header = ["model", "test", "seeds", *(group.words for group in columns)]
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for model, point, seeds, counts in lines:
        cells = [f"{counts[g][0]}/{counts[g][1]}" if g in counts else "—" for g in columns]
        rows.append("| " + " | ".join([model, point, _seeds(seeds), *cells]) + " |")
    return rows


def _seeds(seeds: list[tuple[int, bool]]) -> str:
    """``0, 1; no outcomes for 2``."""
    kept = ", ".join(str(seed) for seed, has in seeds if has)
    absent = ", ".join(str(seed) for seed, has in seeds if not has)
    return "; ".join(part for part in (kept, absent and f"no outcomes for {absent}") if part)
