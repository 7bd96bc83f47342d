"""The report's caveats, drawn from the results alone so that none is forgotten: a model whose
selected checkpoint validated below 90 %, a cell that never once succeeded in training, a cell
whose checkpoints did not keep the 90 % one of them reached (tether.study.holding), a test
point whose seeds disagree by more than 20 points (one seed would have told another story), and
a model whose test rate lies outside the interval of its rate on the held-out stream (the test
seeds flatter it there, or shortchange it; tether.study.heldout).
"""

from __future__ import annotations

from typing import Any

from tether.study import holding
from tether.study.results import HOLDOUT_KEY, wilson_interval
from tether.study.words import percent

LOW_VALIDATION = 0.9
"""A selected checkpoint validating below this is a weak choice of model."""
SEED_DISAGREEMENT = 0.2
"""Seeds whose rates at a point lie further apart than this disagree."""


def caveats(results: dict[str, Any]) -> list[str]:
    """One line per caveat, in the order of the cells and the points."""
    lines = []
    for name, cell in results["cells"].items():
        training = cell.get("training") or {}
        validation = training.get("validation")
        if validation and validation["success_rate"] < LOW_VALIDATION:
            lines.append(f"`{name}`: its selected checkpoint ({training['selected_checkpoint']}) "
                         f"validated at {validation['success_rate'] * 100:.1f} % "
                         f"({validation['successes']} of {validation['episodes']}), below "
                         f"{LOW_VALIDATION * 100:g} %.")
        if training.get("successful_episodes") == 0:
            lines.append(f"`{name}`: not one of its {training['episodes']} training episodes "
                         "succeeded.")
        kept = holding.held(training)
        if kept is not None and not kept.holds:
            lines.append(f"`{name}`: after {kept.first} first validated at "
                         f"{holding.TARGET * 100:g} %, {kept.kept} of the {kept.later} later "
                         "checkpoints validated did.")
    for point in results.get("points", []):
        if len(point["seeds"]) > 1 and point["seed_spread"] > SEED_DISAGREEMENT:
            seeds = ", ".join(f"seed {s['seed']} {s['success_rate'] * 100:.1f} %" for s in point["seeds"])
            lines.append(f"{point['method'].upper()} {point['kind']} at {point['point']}: its seeds "
                         f"disagree by {point['seed_spread'] * 100:.1f} points ({seeds}).")
    for row in results.get("rows", []):
        held = row.get(HOLDOUT_KEY)
        if not held:
            continue
        low, high = wilson_interval(held["successes"], held["episodes"])
        if not low <= row["success_rate"] <= high:
            lines.append(f"`{row['cell']}` at {row['point']}: {row['success_rate'] * 100:.1f} % on "
                         f"the test seeds lies outside the interval of its held-out rate, "
                         f"{percent(held['success_rate'], low, high)}.")
    return lines
