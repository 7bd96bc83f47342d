"""What a run directory holds, by name; light enough for the launcher and the simulators.

The run directory holds everything a run leaves: the resolved config, the endpoint the learner
bound (so simulators and the launcher find it without guessing ports), the episode records,
checkpoints and the resume point, the message log, the server's stats and a summary.
"""

from __future__ import annotations

import time
from pathlib import Path

from learner.atomic import StorageError

ENDPOINT_FILE = "endpoint"
SUMMARY_FILE = "summary.json"
MESSAGE_LOG_FILE = "messages.tlog"
CHECKPOINT_DIR = "checkpoints"
MODEL_CHECKPOINT_GLOB = "episode-*.pt"
"""Model checkpoints, ``episode-00120.pt`` after 120 episodes: what select and eval read."""
RESUME_FILE = "checkpoints/resume.pt"
"""Everything an exact resume needs but the replay memory (learner.resume)."""
REPLAY_DIR = "checkpoints/replay"
"""The replay memory's journal of chunks (learner.replay_journal)."""
CONFIG_FILE = "config.yaml"
STATS_FILE = "stats.json"
PROVENANCE_FILE = "provenance.json"
"""The commit, versions, machine and config hash of the learner that made the run
(learner.provenance); rewritten when a resumed run starts again."""


def new_run_dir(parent: Path, stem: str) -> Path:
    """A default run directory, ``parent/STEM-YYYYmmdd-HHMMSS``, created here and now so that
    two commands started in the same second do not share one (the second gets ``...-2``)."""
    name = f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    for suffix in ("", *(f"-{k}" for k in range(2, 100))):
        candidate = parent / f"{name}{suffix}"
        try:
            candidate.mkdir(parents=True)
        except FileExistsError:
            continue
        except OSError as err:
            raise StorageError(f"{candidate}: {err.strerror or err}") from None
        return candidate
    raise StorageError(f"{parent} holds {name} and 98 more like it; choose a --run-dir")


def prepare_run_dir(run_dir: Path) -> None:
    """Create the run directory; refuse one that already holds a run."""
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise StorageError(f"cannot create run directory {run_dir}: {err.strerror or err}") from None
    if (run_dir / CONFIG_FILE).exists():
        raise FileExistsError(f"{run_dir} already holds a run; choose another --run-dir, "
                              f"or continue it with --resume {run_dir}")
