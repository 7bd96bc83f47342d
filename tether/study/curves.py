"""Training curves: per method a figure, a row per training kind, its success rate and return
against episodes with every seed overlaid, from each cell's run records
(``cells/CELL/run/episodes.jsonl``). A directory seeded from results.json has no run
directories, and then there is nothing to draw."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from learner.records import read_records
from tether.study.figures import pyplot
from tether.study.results import cell_dir
from tether.study.spec import Cell, Study
from tether.study.words import kind_words

WINDOW = 20
"""Episodes in the moving mean of a curve."""
RUN_DIR = "run"


def training_curves(out: Path, study: Study, found: list[Cell]) -> list[str]:
    """Draw each method's figure; the report's lines that show them, or say why none."""
    lines, missing = [], []
    for method in study.methods:
        mine = [c for c in found if c.method == method]
        records = {c.name: _records(out, c) for c in mine}
        missing += [c.name for c in mine if not records[c.name]]
        if any(records.values()):
            file = f"curves-{method}.png"
            _draw(out / file, study, method, mine, records)
            lines += [f"![training curves of {method.upper()}]({file})", ""]
    if not lines:
        return ["No training curves: this directory holds no training records (a directory "
                "seeded from results.json keeps no run directories).", ""]
    if missing:
        lines += [f"No training records here for: {', '.join(missing)}.", ""]
    return lines


def _records(out: Path, cell: Cell) -> list[dict[str, Any]]:
    run_dir = cell_dir(out, cell) / RUN_DIR
    if not (run_dir / "episodes.jsonl").is_file():
        return []
    return sorted(read_records(run_dir), key=lambda r: r["episode"])


def _moving_mean(values: list[float]) -> np.ndarray:
    series = np.asarray(values, dtype=float)
    sums = np.cumsum(np.r_[0.0, series])
    counts = np.minimum(np.arange(1, len(series) + 1), WINDOW)
    return (sums[1:] - sums[np.arange(len(series)) + 1 - counts]) / counts


def _draw(path: Path, study: Study, method: str, cells: list[Cell],
          records: dict[str, list[dict[str, Any]]]) -> None:
    plt = pyplot()
    kinds = list(dict.fromkeys(c.kind for c in cells))
    fig, axes = plt.subplots(len(kinds), 2, figsize=(10, 2.4 * len(kinds) + 0.8), squeeze=False)
    for (success_ax, return_ax), kind in zip(axes, kinds, strict=True):
        for cell in (c for c in cells if c.kind == kind):
            mine = records[cell.name]
            if not mine:
                continue
            episodes = [r["episode"] + 1 for r in mine]
            success_ax.plot(episodes, _moving_mean([float(r["success"]) for r in mine]) * 100,
                            label=f"seed {cell.seed}", linewidth=1)
            return_ax.plot(episodes, _moving_mean([r["return_mean"] for r in mine]),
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
