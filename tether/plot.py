"""`tether plot RUN_DIR`: learning curves from a run's episode records.

Two panels, as the paper's learning curves: the episode return and the success rate, each with
its moving mean, against the episode number (in the order the episodes finished).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learner.records import read_records

RECORDS_FILE = "episodes.jsonl"

DEFAULT_WINDOW = 50


def moving_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` values at each point (fewer at the start)."""
    sums = np.cumsum(np.concatenate([[0.0], values]))
    counts = np.minimum(np.arange(1, len(values) + 1), window)
    return (sums[1:] - sums[np.arange(1, len(values) + 1) - counts]) / counts


def plot_run(run_dirs: list[Path], out: Path, window: int = DEFAULT_WINDOW) -> None:
    """Draw the curves of one or more runs (one line each) to ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for run_dir in run_dirs:
        if not (run_dir / RECORDS_FILE).is_file():
            raise FileNotFoundError(f"{run_dir} is not a run directory (no {RECORDS_FILE}); "
                                    "give one that `tether run` wrote")
        records = read_records(run_dir)
        if not records:
            raise FileNotFoundError(f"{run_dir} has no finished episodes to plot")
        returns = np.array([r["return_mean"] for r in records])
        success = np.array([float(r["success"]) for r in records])
        x = np.arange(1, len(records) + 1)
        line = top.plot(x, moving_mean(returns, window), label=run_dir.name)[0]
        top.plot(x, returns, color=line.get_color(), alpha=0.2, linewidth=0.8)
        bottom.plot(x, moving_mean(success, window), color=line.get_color(), label=run_dir.name)
    top.set_ylabel("return (mean over robots)")
    bottom.set_ylabel(f"success rate ({window}-episode mean)")
    bottom.set_xlabel("episode")
    bottom.set_ylim(-0.02, 1.02)
    for axis in (top, bottom):
        axis.grid(alpha=0.3)
    top.legend(loc="lower right", fontsize="small")
    figure.tight_layout()
    figure.savefig(out, dpi=120)
    plt.close(figure)
