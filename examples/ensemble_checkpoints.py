"""Give a finished run's checkpoints a greedy ensemble afterwards, as if it had trained with it.

    python examples/ensemble_checkpoints.py runs/dqn-fast runs/dqn-fast-ensemble --size 5
    tether select runs/dqn-fast-ensemble --episodes 20

``algorithm.greedy_ensemble`` changes no training (docs/training.md, A greedy ensemble of
checkpoints), so the run that had the key writes, at checkpoint k, what the run without it wrote
plus the greedy networks of the ``size - 1`` checkpoints before k. This writes exactly that into
OUT: the run's config with the key, and each checkpoint with its ensemble's members.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import yaml

from learner.algorithms import make_algorithm
from learner.checkpoint import load_checkpoint, save_checkpoint
from learner.run_dir import CHECKPOINT_DIR, CONFIG_FILE, MODEL_CHECKPOINT_GLOB


def write_ensembled(run: Path, out: Path, size: int) -> list[Path]:
    """OUT's config and checkpoints; returns the checkpoints written, in episode order.

    Each checkpoint goes through an algorithm built with the key, as a training run's does:
    load its state with the copies remembered so far, write that, then remember it (as
    TrainingController.save does), so the ensemble's own code says what a member is."""
    config = yaml.safe_load((run / CONFIG_FILE).read_text(encoding="utf-8"))
    config.setdefault("algorithm", {})["greedy_ensemble"] = size
    (out / CHECKPOINT_DIR).mkdir(parents=True, exist_ok=True)
    (out / CONFIG_FILE).write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    episodes = sorted((int(re.fullmatch(r"episode-(\d+)\.pt", p.name)[1]), p)
                      for p in (run / CHECKPOINT_DIR).glob(MODEL_CHECKPOINT_GLOB))
    written, algorithm = [], None
    for _, path in episodes:
        payload = load_checkpoint(path)
        payload["config"].setdefault("algorithm", {})["greedy_ensemble"] = size
        if algorithm is None:
            algorithm = make_algorithm(payload["algorithm_name"], payload["config"]["algorithm"],
                                       payload["config"]["seed"], "cpu")
        remembered = algorithm.state_dict().get("greedy_ensemble", [])
        payload["algorithm"] |= {"greedy_ensemble": remembered}
        algorithm.load_state_dict(payload["algorithm"])
        written.append(out / CHECKPOINT_DIR / path.name)
        save_checkpoint(written[-1], payload)
        algorithm.checkpoint_saved()
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a tether run directory")
    parser.add_argument("out", type=Path, help="where the ensembled run directory goes")
    parser.add_argument("--size", type=int, default=5, help="greedy_ensemble: checkpoints averaged")
    args = parser.parse_args()
    if args.size < 2:
        parser.error("--size must be at least 2 (1 is the run as it is)")
    written = write_ensembled(args.run, args.out, args.size)
    print(f"wrote {len(written)} checkpoints with greedy_ensemble {args.size} to {args.out}")


if __name__ == "__main__":
    main()
