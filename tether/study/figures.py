"""The study's figures, drawn from the test points pooled over seeds (results.json ``points``):
the scalability heat map, the resilience bars and the trajectory panels (the paper's figures,
with our intervals on them), titled and labelled in words and metres.

matplotlib is imported when a figure is drawn, with the file-only Agg backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

NOT_RUN = "not run yet"
LOW_BAR = 5.0
"""Bars below this many percent get their value written above them."""


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def heat_map(out: Path, rows: list[dict[str, Any]], columns: list[tuple[str, int]],
             test_robots: list[int], seeds: int) -> None:
    """Pooled success rate with train (method, team size) on x and test team size on y,
    annotated."""
    plt = pyplot()
    rate = np.full((len(test_robots), len(columns)), np.nan)
    for row in rows:
        key = (row["method"], row["train_robots"])
        if key in columns and row["test_robots"] in test_robots and row["scenario"] == "open" \
                and not row["failures"]:
            rate[test_robots.index(row["test_robots"]), columns.index(key)] = row["success_rate"]
    fig, ax = plt.subplots(figsize=(1.1 * len(columns) + 2.5, 0.7 * len(test_robots) + 2.0))
    image = ax.imshow(rate * 100, cmap="viridis", vmin=0, vmax=100, origin="lower",
                      aspect="auto")
    for (y, x), value in np.ndenumerate(rate):
        if np.isnan(value):
            ax.text(x, y, NOT_RUN, ha="center", va="center", fontsize=7, color="0.45")
        else:
            ax.text(x, y, f"{value * 100:.1f}", ha="center", va="center", fontsize=9,
                    color="white" if value < 0.6 else "black")
    ax.set_xticks(range(len(columns)), [f"{m.upper()}\n{n} robots" for m, n in columns])
    ax.set_yticks(range(len(test_robots)), [str(n) for n in test_robots])
    ax.set_xlabel("method, and the team size it was trained with")
    ax.set_ylabel("team size tested (robots)")
    ax.set_title(f"Scalability: test success (%) in the open arena, mean of {seeds} "
                 f"seed{'s' if seeds > 1 else ''}", fontsize=10)
    fig.colorbar(image, ax=ax, label="test success (%)")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def resilience_bars(out: Path, rows: list[dict[str, Any]], methods: list[str],
                    team_sizes: list[int], train_failures: list[float],
                    test_failures: list[float]) -> None:
    """Per team size a panel; per method and training failure rate a group of bars, one bar
    per test failure rate, with the pooled 95 % interval as whiskers."""
    plt = pyplot()
    found = {(r["method"], r["train_robots"], r["train_failures"], r["failures"]): r for r in rows}
    fig, axes = plt.subplots(len(team_sizes), 1, figsize=(10, 3.2 * len(team_sizes)),
                             squeeze=False)
    colours = plt.get_cmap("viridis")(np.linspace(0.1, 0.9, len(test_failures)))
    groups = [(m, f) for m in methods for f in train_failures]
    width = 0.8 / len(test_failures)
    for ax, robots in zip(axes[:, 0], team_sizes, strict=True):
        for k, test in enumerate(test_failures):
            heights, low, high = [], [], []
            for method, trained in groups:
                row = found.get((method, robots, trained, test))
                rate = row["success_rate"] if row else np.nan
                heights.append(rate * 100)
                low.append((rate - row["ci95_low"]) * 100 if row else 0)
                high.append((row["ci95_high"] - rate) * 100 if row else 0)
            x = np.arange(len(groups)) + (k - (len(test_failures) - 1) / 2) * width
            ax.bar(x, heights, width, color=colours[k],
                   label=f"up to {test * 100:g} % of robots failing in test" if test else
                   "no robot failing in test", yerr=[low, high],
                   capsize=2, error_kw={"linewidth": 0.8})
            for where, height in zip(x, heights, strict=True):
                if height < LOW_BAR:  # a bar too short to see is still a measurement
                    ax.text(where, height + 2.5, f"{height:.0f}", ha="center", fontsize=6)
        for g, (method, trained) in enumerate(groups):
            if not any((method, robots, trained, test) in found for test in test_failures):
                ax.text(g, 50, NOT_RUN, ha="center", va="center", rotation=90, fontsize=7,
                        color="0.45")
        ax.set_xticks(range(len(groups)),
                      [f"{m.upper()}\ntrained with\n" + (f"{f * 100:g} % failing" if f else "no failures")
                       for m, f in groups],
                      fontsize=8)
        ax.set_xlim(-0.5, len(groups) - 0.5)
        ax.set_ylim(0, 105)
        ax.set_ylabel("test success (%)")
        ax.set_title(f"Resilience of the models trained and tested with {robots} robots "
                     "(whiskers: 95 % interval over seeds and episodes)", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=len(test_failures), loc="upper center")
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(out, dpi=120)
    plt.close(fig)


def trajectory_panels(out: Path, title: str, panels: list[tuple[str, list[Any]]],
                      success_radius_m: float) -> None:
    """Rows of episodes (tether.replay.LoggedEpisode), one row per method: its label and the
    episodes to show (successes first); one legend for the figure, axes in metres."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from sim_server.render import OBSTACLE_COLOUR, draw_episode

    plt = pyplot()
    columns = max([len(episodes) for _, episodes in panels] + [1])
    fig, axes = plt.subplots(len(panels), columns, figsize=(4.2 * columns, 2.6 * len(panels) + 0.9),
                             squeeze=False)
    handles: dict[str, Any] = {}
    for (label, episodes), row in zip(panels, axes, strict=True):
        for ax in row:
            ax.set_axis_off()
        for episode, ax in zip(episodes, row, strict=False):
            ax.set_axis_on()
            outcome = "success" if episode.success else "failure"
            draw_episode(ax, cylinder=np.stack(episode.cylinder), robots=np.stack(episode.robots),
                         goal=episode.goal, obstacles=episode.obstacles, walls=episode.walls,
                         success_radius_m=success_radius_m, legend=False)
            ax.set_title(f"{label}:\n{outcome} after {episode.ticks / 10:.0f} s", fontsize=8)
            ax.tick_params(labelsize=6)
            ax.xaxis.label.set_size(7)
            ax.yaxis.label.set_size(7)
            handles |= dict(zip(*reversed(ax.get_legend_handles_labels()), strict=True))
        if not episodes:
            row[0].text(0.5, 0.5, f"{label}: no recorded episodes here", ha="center", va="center")
    handles["each robot's path (a colour per robot)"] = Line2D([], [], color="0.4", linewidth=0.8)
    if any(len(e.obstacles) for _, episodes in panels for e in episodes):
        handles["cylinder obstacle"] = Patch(color=OBSTACLE_COLOUR)
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=len(handles),
               fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(out, dpi=110)
    plt.close(fig)
