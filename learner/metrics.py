"""Where finished episodes are reported besides the record files: TensorBoard and a progress bar.

Every sink takes the same two calls, ``write(record, extra)`` and ``close()``, so the server and
the algorithms never import TensorBoard or tqdm (as Stable-Baselines3's logger backends keep its
algorithms free of them).
"""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path
from typing import Any, Protocol

from learner.records import EpisodeRecord

MOVING_WINDOW = 50
"""Episodes in the moving success rate shown while running."""


class Sink(Protocol):
    def write(self, record: EpisodeRecord, extra: dict[str, Any]) -> None: ...

    def close(self) -> None: ...


class TensorBoardSink:
    """Scalars per episode under RUN_DIR/tensorboard (``tensorboard --logdir RUN_DIR``)."""

    def __init__(self, run_dir: Path, first_episode: int = 0) -> None:
        from torch.utils.tensorboard import SummaryWriter

        # purge_step: a resumed run drops the points written after its resume point.
        self.writer = SummaryWriter(log_dir=str(run_dir / "tensorboard"),
                                    purge_step=first_episode or None)
        self.count = first_episode

    def write(self, record: EpisodeRecord, extra: dict[str, Any]) -> None:
        scalars = {"return": record.return_mean, "success": float(record.success),
                   "ticks": record.ticks} | extra
        for name, value in scalars.items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                self.writer.add_scalar(f"episode/{name}", value, self.count)
        self.count += 1

    def close(self) -> None:
        self.writer.close()


class ProgressSink:
    """A progress bar: episodes, moving success rate, exploration and environment ticks/s."""

    def __init__(self, total: int, done: int = 0) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=done, unit="ep", dynamic_ncols=True, mininterval=1.0)
        self.recent: deque[bool] = deque(maxlen=MOVING_WINDOW)
        self.ticks = 0
        self.started = time.monotonic()

    def write(self, record: EpisodeRecord, extra: dict[str, Any]) -> None:
        self.recent.append(record.success)
        self.ticks += record.ticks
        fields = {"success": f"{sum(self.recent) / len(self.recent):.2f}",
                  "ticks/s": f"{self.ticks / max(1e-9, time.monotonic() - self.started):.0f}"}
        if "exploration" in extra:
            fields["explore"] = f"{extra['exploration']:.3f}"
        self.bar.set_postfix(fields, refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


class Sinks:
    """Fan one record out to several sinks."""

    def __init__(self, sinks: list[Sink]) -> None:
        self.sinks = sinks

    def write(self, record: EpisodeRecord, extra: dict[str, Any] | None = None) -> None:
        for sink in self.sinks:
            sink.write(record, extra or {})

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()
