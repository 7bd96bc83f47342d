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

from learner.checkpoint import load_checkpoint, save_checkpoint
from learner.run_dir import CHECKPOINT_DIR, CONFIG_FILE, MODEL_CHECKPOINT_GLOB

GREEDY_NETWORKS = ("q", "actor_average", "actor")
"""Where an algorithm's state keeps the network its greedy actions come from, in the order
DQN, then TD3 with an averaged actor, then TD3 without."""


def greedy_network(algorithm_state: dict) -> dict:
    return next(algorithm_state[key] for key in GREEDY_NETWORKS if key in algorithm_state)


def write_ensembled(run: Path, out: Path, size: int) -> list[Path]:
    """OUT's config and checkpoints; returns the checkpoints written, in episode order."""
    config = yaml.safe_load((run / CONFIG_FILE).read_text(encoding="utf-8"))
    config.setdefault("algorithm", {})["greedy_ensemble"] = size
    (out / CHECKPOINT_DIR).mkdir(parents=True, exist_ok=True)
    (out / CONFIG_FILE).write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    episodes = sorted((int(re.fullmatch(r"episode-(\d+)\.pt", p.name)[1]), p)
                      for p in (run / CHECKPOINT_DIR).glob(MODEL_CHECKPOINT_GLOB))
    written, earlier = [], []
    for _, path in episodes:
        payload = load_checkpoint(path)
        payload["config"].setdefault("algorithm", {})["greedy_ensemble"] = size
        payload["algorithm"]["greedy_ensemble"] = earlier[-(size - 1):] if size > 1 else []
        earlier.append(greedy_network(payload["algorithm"]))
        written.append(out / CHECKPOINT_DIR / path.name)
        save_checkpoint(written[-1], payload)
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
