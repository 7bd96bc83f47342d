"""The trajectory picture is written from plain arrays."""

from __future__ import annotations

import numpy as np

from sim_server.render import render_trajectory
from sim_server.world import BORDER_WALLS


def test_render_writes_a_png(tmp_path):
    ticks = np.linspace(0.0, 1.0, 50)[:, None]
    cylinder = np.hstack([-7 + 10 * ticks, 0.5 * ticks, 0 * ticks])
    robots = np.stack([cylinder + [0.6 * np.cos(a), 0.6 * np.sin(a), 0] for a in (0, 2, 4)], 1)
    gate = [(-2.0, -3.0, 0.25, 2.0, 0.0)]
    out = tmp_path / "episode.png"
    render_trajectory(out, cylinder=cylinder, robots=robots, goal=np.array([4.0, 1.0]),
                      obstacles=np.array([[-3.0, 2.0, 0.5]]),
                      walls=np.concatenate([BORDER_WALLS, gate]), title="success after 50 ticks")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
