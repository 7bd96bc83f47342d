"""What a run directory holds, by name; light enough for the launcher and the simulators.

The run directory holds everything a run leaves: the resolved config, the endpoint the learner
bound (so simulators and the launcher find it without guessing ports), the episode records,
checkpoints, the message log, the server's stats and a summary.
"""

from __future__ import annotations

from pathlib import Path

ENDPOINT_FILE = "endpoint"
SUMMARY_FILE = "summary.json"
MESSAGE_LOG_FILE = "messages.tlog"
CHECKPOINT_DIR = "checkpoints"
CONFIG_FILE = "config.yaml"


def prepare_run_dir(run_dir: Path) -> None:
    """Create the run directory; refuse one that already holds a run."""
    run_dir.mkdir(parents=True, exist_ok=True)
    if (run_dir / CONFIG_FILE).exists():
        raise FileExistsError(f"{run_dir} already holds a run; choose another --run-dir")


def write_atomically(path: Path, text: str) -> None:
    """Readers (the launcher polls for the endpoint) never see a half-written file."""
    partial = path.with_name(path.name + ".partial")
    partial.write_text(text)
    partial.replace(path)
