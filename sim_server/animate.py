"""An animation of one episode from its poses per tick: a GIF (Pillow) or an MP4 (ffmpeg).

The world is drawn once with ``sim_server.render.draw_episode`` (arena, gate walls, obstacles,
goal and success radius); each frame then moves the cylinder, its trail, the robots (discs with
a heading line) and the tick counter. One frame shows every ``every``-th tick, so a 4,500-tick
episode is about ``DEFAULT_FRAMES`` frames; the last frame shows the outcome and is held for
``HOLD_LAST_S``. matplotlib is imported when a video is drawn, as in ``render``.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

import numpy as np

from sim_server.physics import CYLINDER_RADIUS_M, ROBOT_RADIUS_M
from sim_server.render import CYLINDER_COLOUR, FIGURE_SIZE_IN, draw_episode

VIDEO_SUFFIXES = (".gif", ".mp4")
DEFAULT_FRAMES = 150
"""Frames of an episode when ``every`` is not given: 4,500 ticks give 30 ticks a frame."""
DEFAULT_FPS = 15
HOLD_LAST_S = 2.0
"""How long a GIF shows its last frame (the outcome) before it loops."""
VIDEO_DPI = 64
"""Pixels per inch of a video frame: 640 x 358 at the figure's 10 x 5.6 in, which keeps a
150-frame GIF near a megabyte."""
FFMPEG_FIX = ("writing an .mp4 needs ffmpeg on PATH (e.g. `apt-get install ffmpeg` or "
              "`conda install ffmpeg`), or write a .gif instead")


class VideoError(RuntimeError):
    """A video that cannot be written here (a format without its encoder); says the fix."""


def check_writer(out: Path) -> None:
    """Refuse a video this machine cannot write: not a .gif or .mp4, or an .mp4 without ffmpeg."""
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise VideoError(f"{out}: a video is a .gif or an .mp4")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise VideoError(FFMPEG_FIX)


def frame_ticks(ticks: int, every: int | None = None) -> np.ndarray:
    """The indices shown of an episode's ``ticks`` poses (index t is tick t, the first pose is
    the episode's start): 0, every, 2·every, ... and always the last one."""
    if ticks < 1:
        raise ValueError("an episode without a tick has nothing to animate")
    every = every or max(1, math.ceil((ticks - 1) / DEFAULT_FRAMES))
    shown = np.arange(0, ticks, every)
    return shown if shown[-1] == ticks - 1 else np.append(shown, ticks - 1)


def animate_episode(out: Path | str, *, cylinder: np.ndarray, robots: np.ndarray,
                    goal: np.ndarray, obstacles: np.ndarray, walls: np.ndarray,
                    title: str = "", outcome: str = "", success_radius_m: float = 2.0,
                    every: int | None = None, fps: int | None = None) -> int:
    """Write a GIF or MP4 (by ``out``'s suffix) of one episode; return the number of frames.

    cylinder (T, 3) and robots (T, N, 3): x, y (m), angle (rad) every tick, as ``draw_episode``
    takes them; ``outcome`` is written on the last frame. The file appears whole or not at all.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    check_writer(out)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    cylinder, robots = np.asarray(cylinder), np.asarray(robots)
    shown = frame_ticks(len(cylinder), every)
    fps = fps or DEFAULT_FPS

    fig, ax = plt.subplots(figsize=FIGURE_SIZE_IN, dpi=VIDEO_DPI)
    draw_episode(ax, cylinder=np.zeros((0, 3)), robots=np.zeros((0, 0, 3)), goal=goal,
                 obstacles=obstacles, walls=walls, success_radius_m=success_radius_m,
                 legend=False)
    ax.set_title(title, fontsize=10)
    trail = ax.plot([], [], linewidth=2.0, color=CYLINDER_COLOUR, alpha=0.6)[0]
    body = ax.add_patch(Circle((0.0, 0.0), CYLINDER_RADIUS_M, color=CYLINDER_COLOUR, alpha=0.5,
                               label="cylinder"))
    colours = matplotlib.colormaps["tab10"]
    n_robots = robots.shape[1]
    discs = [ax.add_patch(Circle((0.0, 0.0), ROBOT_RADIUS_M, color=colours(r % 10)))
             for r in range(n_robots)]
    headings = ax.add_collection(LineCollection([], colors="black", linewidths=1.0))
    clock = ax.text(0.99, 0.98, "", transform=ax.transAxes, ha="right", va="top", fontsize=10,
                    family="monospace", bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    fig.tight_layout()

    def draw(frame: int) -> list:
        tick = int(shown[frame])
        trail.set_data(cylinder[: tick + 1, 0], cylinder[: tick + 1, 1])
        body.set_center(tuple(cylinder[tick, :2]))
        ends = []
        for disc, (x, y, angle) in zip(discs, robots[tick], strict=True):
            disc.set_center((x, y))
            ends.append([(x, y), (x + 2 * ROBOT_RADIUS_M * math.cos(angle),
                                  y + 2 * ROBOT_RADIUS_M * math.sin(angle))])
        headings.set_segments(ends)
        last = frame == len(shown) - 1
        clock.set_text(f"tick {tick:>5}" + (f"\n{outcome}" if last and outcome else ""))
        return [trail, body, *discs, headings, clock]

    movie = animation.FuncAnimation(fig, draw, frames=len(shown), blit=False, repeat=False)
    writer = (_gif_writer(fps, HOLD_LAST_S) if suffix == ".gif"
              else animation.FFMpegWriter(fps=fps))
    partial = out.with_name(f".{out.stem}.{os.getpid()}.partial{out.suffix}")
    try:
        movie.save(partial, writer=writer, dpi=VIDEO_DPI)
        os.replace(partial, out)
    finally:
        partial.unlink(missing_ok=True)
        plt.close(fig)
    return len(shown)


def _gif_writer(fps: int, hold_s: float):
    """matplotlib's GIF writer, but the last frame lasts ``hold_s``, so the outcome stays readable
    before the loop starts again (Pillow takes a duration per frame)."""
    from matplotlib.animation import PillowWriter

    class HoldingPillowWriter(PillowWriter):
        def finish(self) -> None:
            step_ms = int(1000 / self.fps)
            durations = [step_ms] * (len(self._frames) - 1) + [max(step_ms, int(1000 * hold_s))]
            self._frames[0].save(self.outfile, save_all=True, append_images=self._frames[1:],
                                 duration=durations, loop=0)

    return HoldingPillowWriter(fps=fps)
