"""Exact resume: what a training run saves so that it can continue as if it had never stopped.

Every ``training.checkpoint_every_episodes`` finished episodes the learner writes, in order:

1. the model checkpoint ``checkpoints/episode-NNNNN.pt`` (small; what select and eval read);
2. a chunk of the replay memory's new transitions (learner.replay_journal), unless
   ``training.checkpoint_replay`` is off;
3. the resume point ``checkpoints/resume.pt``: the trainer (weights, optimisers, targets, rng
   states, learning steps and hence ε, counters), the director's position (the seed schedule
   and the gate curriculum are pure functions of it), the records written, the server's
   counters and the replay chunks to read back.

Each file is written atomically and the resume point last, so a kill at any moment leaves the
previous resume point and every file it names; then a ``checkpoint`` event (its time and the
episodes it holds) goes to ``events.jsonl``, which is how a curve against wall-clock time, or
bench/time_to_target.py, knows when each model existed. The point is taken right after an
episode's record is written and before the next episodes are handed out: with one simulator of
one environment (lockstep) nothing is in flight then, and the resumed run is the same run, bit
for bit. With more environments, the episodes that were running are run again from their start.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from learner.atomic import remove_stray_temporaries, write_text_atomically
from learner.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from learner.director import Director
from learner.early_stop import EarlyStop
from learner.records import EventWriter
from learner.replay_journal import ReplayJournal
from learner.run_dir import CHECKPOINT_DIR, RESUME_FILE, SUMMARY_FILE
from learner.trainer import TrainingController

RESUME_FORMAT = 1


class RunCheckpointer:
    """Writes the model checkpoint and the resume point every ``every`` finished episodes."""

    def __init__(
        self,
        run_dir: Path,
        *,
        every: int,
        trainer: TrainingController,
        director: Director,
        stats: Counter[str],
        journal: ReplayJournal | None,
        events: EventWriter,
        early_stop: EarlyStop | None = None,
    ) -> None:
        self.run_dir = run_dir
        self.every = every
        self.trainer = trainer
        self.director = director
        self.stats = stats
        self.journal = journal
        self.events = events
        self.early_stop = early_stop

    def episode_recorded(self) -> None:
        """Called by the server once a finished episode's record is written."""
        if self.director.finished % self.every == 0:
            self.save()

    def save(self) -> None:
        finished = self.director.finished
        model = checkpoint_name(finished)
        self.trainer.save(self.run_dir / CHECKPOINT_DIR / model)
        replay = None
        if self.journal is not None:
            replay = {"chunks": self.journal.append(), "added": self.journal.replay.added}
        save_checkpoint(self.run_dir / RESUME_FILE, {
            "format": RESUME_FORMAT,
            "records": finished,
            "trainer": self.trainer.state_dict(),
            "director": self.director.state_dict(),
            "stats": dict(self.stats),
            "replay": replay,
        })
        if self.journal is not None:
            self.journal.prune()
        self.events.write("checkpoint", episodes=finished, model=model)
        if self.early_stop is not None:
            self.early_stop.checkpoint_written(self.run_dir / CHECKPOINT_DIR / model, self.every)

    def resumed(self, records: int) -> None:
        """The run continues after its resume point at ``records`` episodes. One that never
        wrote its summary was killed, and the early stop takes up that checkpoint where the
        killed run left it; one that did ended, and is resumed to train on."""
        model = self.run_dir / CHECKPOINT_DIR / checkpoint_name(records)
        ended = (self.run_dir / SUMMARY_FILE).is_file()
        if self.early_stop is not None and model.is_file() and not ended:
            self.early_stop.resumed_at(model, self.every)


def checkpoint_name(episodes: int) -> str:
    """The model checkpoint written after ``episodes`` finished episodes."""
    return f"episode-{episodes:05d}.pt"


def resume_run(
    run_dir: Path,
    *,
    trainer: TrainingController | None,
    director: Director,
    stats: Counter[str],
    journal: ReplayJournal | None,
    events: EventWriter,
) -> int:
    """Continue the run in ``run_dir``: load its resume point into these objects (a training
    run's; other runs keep none and start again) and cut the episode records back to what the
    point had seen. Returns that number of records."""
    remove_stray_temporaries(run_dir)
    remove_stray_temporaries(run_dir / CHECKPOINT_DIR)
    seen = 0 if trainer is None else _restore(run_dir, trainer, director, stats, journal)
    _keep_first_records(run_dir, seen)
    stats["resumes"] += 1
    events.write("resumed", records=seen)
    return seen


def _restore(
    run_dir: Path,
    trainer: TrainingController,
    director: Director,
    stats: Counter[str],
    journal: ReplayJournal | None,
) -> int:
    """Load the resume point; returns how many records it had seen. No resume point yet
    (killed before the first one) restores nothing: the run starts again from its first
    episode, which is the same run."""
    path = run_dir / RESUME_FILE
    if not path.exists():
        return 0
    point = load_checkpoint(path)
    if point.get("format") != RESUME_FORMAT:
        raise CheckpointError(f"{path}: resume point format {point.get('format')!r}, "
                              f"this tether reads {RESUME_FORMAT}")
    try:
        trainer.load_state_dict(point["trainer"])
        director.load_state_dict(point["director"])
        stats.update(point["stats"])
        if journal is not None and point["replay"] is not None:
            journal.restore(point["replay"]["chunks"], int(point["replay"]["added"]))
        return int(point["records"])
    except CheckpointError:
        raise
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"{path}: does not fit this run's config "
                              f"({type(err).__name__}: {err})") from None


def _keep_first_records(run_dir: Path, count: int) -> None:
    """Cut the records back to the first ``count`` episodes: a run killed after its last
    resume point wrote records that the resumed run writes again."""
    for name, header_lines in (("episodes.jsonl", 0), ("episodes.csv", 1)):
        path = run_dir / name
        if not path.exists():
            continue
        with path.open(encoding="utf-8", newline="") as f:
            lines = f.readlines()
        if len(lines) - header_lines < count:
            raise CheckpointError(f"{path} holds {len(lines) - header_lines} records, the resume "
                                  f"point saw {count}: the run directory was changed")
        write_text_atomically(path, "".join(lines[: header_lines + count] if count else []))
