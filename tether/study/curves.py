"""Training curves: per method a figure, a row per training kind, its success rate and return
against episodes with every seed overlaid, from the curve results.json keeps of each trained
cell (``training.curve``, read once from its run records by tether.study.results), so that a
directory seeded from results.json, which keeps no run directories, draws them too."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tether.study.figures import pyplot
from tether.study.spec import Cell, Study
from tether.study.words import kind_words

WINDOW = 20
"""Episodes in the moving mean of a curve."""
CURVE_KEY = "curve"
"""Where a cell's training summary keeps its curve."""
RETURN_DECIMALS = 3
"""A curve's returns are rounded: enough to draw them, small enough to commit 72 of them."""


def curve(records: list[dict[str, Any]]) -> dict[str, list]:
    """A run's per-episode success and return, in episode order, as results.json keeps them."""
    ordered = sorted(records, key=lambda r: r["episode"])
    return {"episode": [r["episode"] for r in ordered],
            "success": [int(bool(r["success"])) for r in ordered],
            "return_mean": [round(r["return_mean"], RETURN_DECIMALS) for r in ordered]}


def training_curves(out: Path, study: Study, found: list[Cell],
                    cells: dict[str, dict[str, Any]]) -> list[str]:
    """Draw each method's figure from results.json's ``cells``; the report's lines that show
    them, or say why none."""
    lines, missing = [], []
    for method in study.methods:
        mine = [c for c in found if c.method == method]
        found_curves = {c.name: (cells[c.name]["training"] or {}).get(CURVE_KEY) for c in mine}
        missing += [c.name for c in mine if not found_curves[c.name] and cells[c.name]["training"]]
        if any(found_curves.values()):
            file = f"curves-{method}.png"
            _draw(out / file, study, method, mine, found_curves)
            lines += [f"![training curves of {method.upper()}]({file})", ""]
    if not lines:
        return ["No training curves: results.json keeps no trained cell's curve.", ""]
    if missing:
        lines += [f"No training records here for: {', '.join(missing)}.", ""]
    return lines


def _moving_mean(values: list[float]) -> np.ndarray:
    series = np.asarray(values, dtype=float)
    sums = np.cumsum(np.r_[0.0, series])
    counts = np.minimum(np.arange(1, len(series) + 1), WINDOW)
    return (sums[1:] - sums[np.arange(len(series)) + 1 - counts]) / counts


def _draw(path: Path, study: Study, method: str, cells: list[Cell],
          curves: dict[str, dict[str, list] | None]) -> None:
    plt = pyplot()
    kinds = list(dict.fromkeys(c.kind for c in cells))
    fig, axes = plt.subplots(len(kinds), 2, figsize=(10, 2.4 * len(kinds) + 0.8), squeeze=False)
    for (success_ax, return_ax), kind in zip(axes, kinds, strict=True):
        for cell in (c for c in cells if c.kind == kind):
            mine = curves[cell.name]
            if not mine:
                continue
            episodes = np.asarray(mine["episode"]) + 1
            success_ax.plot(episodes, _moving_mean(mine["success"]) * 100,
                            label=f"seed {cell.seed}", linewidth=1)
            return_ax.plot(episodes, _moving_mean(mine["return_mean"]),
                           label=f"seed {cell.seed}", linewidth=1)
        success_ax.set_ylim(-3, 103)
        success_ax.set_ylabel("success (%)")
        return_ax.set_ylabel("return per robot")
        for ax, what in ((success_ax, "training success"), (return_ax, "training return")):
            ax.set_title(f"{method.upper()}, {kind_words(study, kind)}: {what}", fontsize=9)
            ax.set_xlabel("training episode")
            ax.grid(alpha=0.3)
            if ax.has_data():
                ax.legend(fontsize=7)
    fig.suptitle(f"{method.upper()} training curves: moving mean over {WINDOW} episodes, "
                 "each seed a line")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
