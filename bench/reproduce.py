"""Does a committed training run reproduce here? Re-run its first episodes and compare records.

    python -m bench.reproduce docs/results/ddqn-throughput-episodes.csv [--episodes 8]
                              [--config configs/ddqn-throughput.yaml]

Trains `tether run` with the result's config (configs/NAME.yaml for NAME-episodes.csv) for the
first N episodes (default 8, one round of a throughput run's environments) and compares them,
episode by episode, with the committed records: every field but the wall-clock time must be
equal, as text. A run is a pure function of its code, config and seed only on one platform:
the CPU and library versions choose the floating-point kernels, and one different rounding in
an early update changes every action after it. So it prints the committed result's provenance
(NAME-provenance.json beside the records) and this run's side by side; exit status 1 when the
records differ.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from tether.cli import USER_ERRORS
from tether.launch import run_experiment

IGNORED = {"wall_s"}
"""Fields that measure the machine, not the run."""


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def first_difference(committed: list[dict[str, str]], rerun: list[dict[str, str]],
                     episodes: int) -> tuple[int, list[str]] | None:
    """The first of episodes 0..episodes-1 whose records differ, with the differing fields;
    None when all are equal. An episode missing from either side differs in every field."""
    def by_episode(records: list[dict[str, str]]) -> dict[int, dict[str, str]]:
        return {int(r["episode"]): r for r in records}

    old, new = by_episode(committed), by_episode(rerun)
    for episode in range(episodes):
        a, b = old.get(episode, {}), new.get(episode, {})
        fields = [f for f in sorted((set(a) | set(b) | {"episode"}) - IGNORED)
                  if a.get(f) != b.get(f)]
        if fields:
            return episode, fields
    return None


def provenance_of(records: Path) -> dict[str, Any] | None:
    path = records.with_name(records.name.replace("-episodes.csv", "-provenance.json"))
    return json.loads(path.read_text()) if path.exists() else None


def describe(record: dict[str, Any] | None) -> str:
    if record is None:
        return "not recorded"
    code, versions = record.get("code") or {}, record.get("versions") or {}
    machine = record.get("machine") or {}
    libraries = ", ".join(f"{k} {v}" for k, v in versions.items()) or "versions not recorded"
    return (f"commit {code.get('commit')} (dirty: {code.get('dirty')}); "
            f"{machine.get('cpu', 'cpu not recorded')}; {libraries}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("records", type=Path, help="a committed NAME-episodes.csv")
    parser.add_argument("--config", help="the run's config (default: configs/NAME.yaml)")
    parser.add_argument("--episodes", type=int, default=8, help="episodes to re-run (8)")
    args = parser.parse_args(argv)
    if not args.records.name.endswith("-episodes.csv") or not args.records.is_file():
        parser.error(f"{args.records}: not a committed NAME-episodes.csv")
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    config = args.config or f"configs/{args.records.name.removesuffix('-episodes.csv')}.yaml"
    committed = read_csv(args.records)
    with tempfile.TemporaryDirectory(prefix="tether-reproduce-") as scratch:
        run_dir = Path(scratch) / "run"
        try:
            run_experiment(config, {"episodes.count": args.episodes, "progress_bar": False,
                                    "training.tensorboard": False}, run_dir)
        except USER_ERRORS as err:  # a missing or bad config: one line, as tether's own
            parser.error(str(err))
        rerun = read_csv(run_dir / "episodes.csv")
        here = json.loads((run_dir / "provenance.json").read_text())
    print(f"committed: {describe(provenance_of(args.records))}")
    print(f"this run:  {describe(here)}")
    difference = first_difference(committed, rerun, args.episodes)
    if difference is None:
        print(f"episodes 0..{args.episodes - 1}: every record equal (wall-clock aside)")
        return 0
    episode, fields = difference
    old = next((r for r in committed if int(r["episode"]) == episode), {})
    new = next((r for r in rerun if int(r["episode"]) == episode), {})
    print(f"episode {episode} differs first, in {', '.join(fields)}:")
    for field in fields:
        print(f"  {field}: committed {old.get(field)}, this run {new.get(field)}")
    return 1


if __name__ == "__main__":
    sys.exit(main())
