"""`tether eval` and `tether select`: greedy test runs through the real pipeline.

An evaluation is an ordinary run whose policy learns nothing: the fixed controller, or a
checkpoint acting greedily (no ε, no noise), on a fixed family of seeded episodes. Model
selection evaluates every checkpoint of a training run on validation seeds, which are disjoint
from the test seeds, and keeps the best (docs/task.md, The learners).

Any evaluation can keep a message log of its episodes (``log_dir``, or ``record`` for the first
K), so that `tether replay` can verify and draw them.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

from learner.atomic import write_text_atomically
from learner.config import ConfigError, ExperimentConfig, load_config
from learner.records import read_records
from learner.run_dir import (
    CHECKPOINT_DIR,
    CONFIG_FILE,
    MESSAGE_LOG_FILE,
    MODEL_CHECKPOINT_GLOB,
    SUMMARY_FILE,
)
from protocol.schema import to_dict
from protocol.world import WorldSettings
from tether.launch import run_experiment

ENVS_MAX = 64
"""Environments per simulator in an evaluation: episodes are independent of the batching, and
a wide batch makes a 500-episode test a few waves of episodes instead of dozens."""
BEST_FILE = "best.pt"
SELECTION_FILE = "selection.json"
EVAL_FILE = "eval.json"
"""What `tether eval` printed, kept in its run directory."""
EARLY_STOP_SIMS = 2
"""Simulator processes of an early stop's validation: the training run's own wait idle
meanwhile, so the validation may have the cores they leave."""


def evaluate(overrides: dict[str, Any], config_path: str | None = None,
             run_dir: Path | None = None, log_dir: Path | None = None) -> dict[str, Any]:
    """Run the evaluation and return its summary (episodes, successes, success_rate, ...).
    With ``log_dir``, the run's message log is moved to LOG_DIR/messages.tlog, named by the
    summary's ``log``."""
    overrides = {"name": "eval", "message_log": False, "progress_bar": False} | overrides
    if log_dir is not None:
        overrides["message_log"] = True
    if "sims.envs" not in overrides:
        config = load_config(config_path, overrides)
        per_sim = config.episodes.count // config.sims.processes
        overrides["sims.envs"] = min(ENVS_MAX, max(1, per_sim))
    with tempfile.TemporaryDirectory(prefix="tether-eval-") as scratch:
        target = run_dir or Path(scratch) / "eval"
        run_experiment(config_path, overrides, target)
        summary = json.loads((target / SUMMARY_FILE).read_text())
        if log_dir is not None:
            log_dir.mkdir(parents=True, exist_ok=True)
            log = log_dir / MESSAGE_LOG_FILE
            shutil.move(target / MESSAGE_LOG_FILE, log)  # a rename on one file system
            summary["log"] = str(log)
        return summary


def record(overrides: dict[str, Any], config_path: str | None, log_dir: Path,
           count: int) -> Path:
    """Run the first ``count`` episodes of the evaluation that ``overrides`` describe again,
    into run directory ``log_dir``, with a message log; return the log's path.

    They are the same episodes as the first ``count`` of the evaluation: the episodes take
    the same seeds in the same order, a greedy policy on a seed is deterministic, and an
    episode does not depend on how the simulators batch it (``same_outcomes`` checks it).
    """
    evaluate(overrides | {"episodes.count": count, "message_log": True}, config_path, log_dir)
    return log_dir / MESSAGE_LOG_FILE


def same_outcomes(recorded: Path, full: Path) -> bool:
    """The episodes of run directory ``recorded`` ended as those of ``full`` with the same
    seeds did (same success, same ticks)."""
    outcome = {r["seed"]: (r["success"], r["ticks"]) for r in read_records(full)}
    return all(outcome.get(r["seed"]) == (r["success"], r["ticks"]) for r in read_records(recorded))


def check_checkpoint(path: Path) -> None:
    """Refuse a model file the learner could not load, before any process starts."""
    from learner.checkpoint import CheckpointError, is_onnx, load_checkpoint

    try:
        if is_onnx(path):
            from learner.onnx_policy import OnnxPolicy

            OnnxPolicy(path)
        else:
            load_checkpoint(path)
    except CheckpointError as err:
        raise ConfigError(f"--checkpoint {err}") from None


def evaluate_checkpoint(checkpoint: Path, world: WorldSettings, episodes: dict[str, Any],
                        count: int, stream: str, run_dir: Path | None = None,
                        **settings: Any) -> dict[str, Any]:
    """Greedy summary of ``checkpoint`` on ``count`` episodes of seed ``stream`` in ``world``;
    ``episodes`` sets `episodes.*` keys (robots, scenario, ...), ``settings`` other keys."""
    return evaluate(checkpoint_overrides(checkpoint, world, episodes, count, stream, **settings),
                    run_dir=run_dir)


def checkpoint_overrides(checkpoint: Path, world: WorldSettings, episodes: dict[str, Any],
                         count: int, stream: str, **settings: Any) -> dict[str, Any]:
    """The config overrides of ``evaluate_checkpoint``'s evaluation."""
    return {
        "checkpoint": str(checkpoint),
        "episodes.count": count,
        "episodes.seed_stream": stream,
        "world": to_dict(world),
        **{f"episodes.{key}": value for key, value in episodes.items()},
        **settings,
    }


def validate(checkpoint: Path, trained: ExperimentConfig, episodes: int,
             **settings: Any) -> dict[str, Any]:
    """Greedy summary of ``checkpoint`` on ``episodes`` validation seeds of the episodes it was
    trained on; ``settings`` as for ``evaluate_checkpoint`` (how many simulators, ...)."""
    return evaluate_checkpoint(checkpoint, trained.world, trained_episodes(trained), episodes,
                               "validation", **settings)


def early_stop_validation(checkpoint: Path, trained: ExperimentConfig,
                          episodes: int) -> dict[str, float]:
    """The validation success rate and mean ticks of ``checkpoint``, for the early stop of the
    run that trains it (learner.early_stop): `tether learn` hands it to the learner."""
    summary = validate(checkpoint, trained, episodes, **{"sims.processes": EARLY_STOP_SIMS})
    return {key: summary[key] for key in ("success_rate", "mean_ticks")}


def trained_episodes(trained: ExperimentConfig) -> dict[str, Any]:
    """The `episodes.*` keys of the episodes a run trained on (at the end of a gate curriculum,
    the final opening), to validate or test its models on."""
    plan = trained.episodes
    return {
        "robots": plan.robots,
        "scenario": plan.scenario,
        "obstacles": plan.obstacles,
        "gate_opening_m": plan.gate_curriculum.end_m if plan.gate_curriculum.enabled
        else plan.gate_opening_m,
        "scenario_params": plan.scenario_params,
        "failure_max_fraction": plan.failure_max_fraction,
    }


def select_best(run_dir: Path, episodes: int, every: int = 1,
                last: int | None = None) -> dict[str, Any]:
    """Evaluate the run's checkpoints (every ``every``-th counted from the newest, at most
    ``last`` of them) on validation seeds; copy the best to RUN_DIR/best.pt."""
    if not (run_dir / CONFIG_FILE).is_file():
        raise FileNotFoundError(f"{run_dir} is not a run directory (no {CONFIG_FILE}); "
                                "give one that `tether run` wrote")
    models = sorted((run_dir / CHECKPOINT_DIR).glob(MODEL_CHECKPOINT_GLOB))
    checkpoints = models[::-1][::every][:last][::-1]
    if not checkpoints:
        raise FileNotFoundError(f"{run_dir} has no model checkpoints ({CHECKPOINT_DIR}/"
                                f"{MODEL_CHECKPOINT_GLOB}) to select from")
    trained = load_config(run_dir / "config.yaml")
    results = [{"checkpoint": c.name} | validate(c, trained, episodes) for c in checkpoints]
    # Best success rate; among equals the faster one, then the later one.
    best = max(results, key=lambda r: (r["success_rate"], -r["mean_ticks"], r["checkpoint"]))
    shutil.copyfile(run_dir / CHECKPOINT_DIR / best["checkpoint"], run_dir / f".{BEST_FILE}.tmp")
    (run_dir / f".{BEST_FILE}.tmp").replace(run_dir / BEST_FILE)
    choice = {"best": best, "validation_episodes": episodes, "tried": results}
    write_text_atomically(run_dir / SELECTION_FILE, json.dumps(choice, indent=2) + "\n")
    return choice

