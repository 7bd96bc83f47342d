"""Early stop: validate each checkpoint as it is written, and end the run at the target.

A checkpoint is validated greedily on the validation seeds by the ``validate`` that whoever
starts the learner hands in (`tether learn` hands `tether.evaluate.early_stop_validation`, the code
`tether select` uses: a separate evaluation with its own learner and simulator processes and
its own seeds), so the learner knows nothing of how evaluations are launched. The learner waits
meanwhile, so the training run's own draws are untouched and a run stops at the same checkpoint
every time its training is the same. Once a checkpoint reaches
``training.stop_when.validation_success`` (and, where it is set, carries within
``validation_mean_ticks``) the director stops: the episodes in flight are
dropped, the simulators are told Goodbye, and the run ends with that checkpoint's resume point
as its last (docs/training.md, Stopping early).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from learner.config import ExperimentConfig
from learner.director import Director
from learner.records import EventWriter, read_events, read_records

Validator = Callable[[Path, ExperimentConfig, int], dict[str, float]]
"""(checkpoint, the config it was trained with, validation episodes) -> its greedy validation's
``success_rate`` and ``mean_ticks``."""


class EarlyStop:
    """Validates the checkpoints of one training run and stops its director at the target."""

    def __init__(self, config: ExperimentConfig, run_dir: Path, director: Director,
                 events: EventWriter, validate: Validator) -> None:
        assert config.training.stop_when is not None
        self.rule = config.training.stop_when
        self.config = config
        self.run_dir = run_dir
        self.director = director
        self.events = events
        self.validate = validate

    def checkpoint_written(self, model: Path, since: int) -> None:
        """Validate checkpoint ``model``, written ``since`` episodes after the one before, if
        its training episodes qualify it; stop the director if it reaches the target."""
        recent = read_records(self.run_dir)[-since:]
        training = sum(bool(r["success"]) for r in recent) / max(1, len(recent))
        if training < self.rule.training_success:
            return
        began = time.monotonic()
        validation = self.validate(model, self.config, self.rule.validation_episodes)
        rate, mean_ticks = validation["success_rate"], validation["mean_ticks"]
        episodes = self.director.finished
        self.events.write("validated", episodes=episodes, model=model.name, success_rate=rate,
                          mean_ticks=mean_ticks, validation_episodes=self.rule.validation_episodes,
                          training_success=training, seconds=round(time.monotonic() - began, 1))
        print(f"learner: {model.name} validated at {rate:.0%} on "
              f"{self.rule.validation_episodes} episodes, {mean_ticks:,.0f} ticks each", flush=True)
        limit = self.rule.validation_mean_ticks
        if rate >= self.rule.validation_success and (limit is None or mean_ticks <= limit):
            self.director.stop()
            self.events.write("stopped_early", episodes=episodes, model=model.name,
                              success_rate=rate, mean_ticks=mean_ticks,
                              target=self.rule.validation_success)
            print(f"learner: stopping early, {model.name} reached the target "
                  f"{self.rule.validation_success:.0%}", flush=True)

    def resumed_at(self, model: Path, since: int) -> None:
        """Finish what a run stopped at checkpoint ``model`` had left undone, so that a resumed
        run stops where an unbroken one does: stop again if the checkpoint had reached the
        target (the run was killed before its summary), validate it if a kill cut its
        validation short."""
        seen = {e["event"] for e in read_events(self.run_dir)
                if e["event"] in ("validated", "stopped_early") and e.get("model") == model.name}
        if "stopped_early" in seen:
            self.director.stop()
        elif not seen:
            self.checkpoint_written(model, since)
