"""The report's "How this study differs from the paper": each setting of the paper, from its
text (the paper file's ``setting``), beside the values our cells actually trained with, read from
their resolved configs (results.json ``run_config``), so the table cannot go stale.

Every line names the config keys it reads; the paper's side is its text, in quotation marks
where it is in the paper's words, and anything else on the line is marked as ours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from protocol.schema import to_dict
from tether.study.spec import Study

NOT_SET = object()
"""A key a cell's config does not have (a DQN cell has no actor)."""
DERIVED = {
    "derived.target_update_ticks": lambda c: c["algorithm"]["target_update_interval"]
    / c["training"]["updates_per_env_tick"],
    "derived.epsilon_decay_per_tick": lambda c: c["algorithm"]["epsilon_decay_per_step"]
    * c["training"]["updates_per_env_tick"],
}
"""Numbers computed from a cell's config: environment ticks between target copies, and the
fall of ε per environment tick (learning steps times updates per tick)."""


@dataclass(frozen=True)
class Difference:
    """One line of the table."""

    topic: str
    """What the line is about."""
    paper: str | None
    """The paper's setting from its text; None where the text we quote says nothing of it."""
    quoted: bool
    """The paper's setting is in its own words."""
    ours: tuple[tuple[str, str], ...]
    """Per config key, our values and the cells that have each."""
    same: str
    """yes, no, or — where the paper gives no value to compare."""
    note: str | None
    """Ours: what the keys mean where the paper's setting works another way."""


def differences(study: Study, results: dict[str, Any], setting: list[dict[str, Any]]) -> list[Difference]:
    """The table's lines, for the cells of ``results`` (results.json's layout)."""
    study_keys = to_dict(study)
    lines = []
    for entry in setting:
        chosen = {name: cell for name, cell in results["cells"].items()
                  if cell.get("run_config")
                  and cell["method"] in entry.get("methods", study.methods)
                  and entry.get("scenario", cell["run_config"]["episodes"]["scenario"])
                  == cell["run_config"]["episodes"]["scenario"]}
        if not chosen:
            continue
        values = {key: {name: _value(key, cell["run_config"], study_keys, results["provenance"])
                        for name, cell in chosen.items()} for key in entry["keys"]}
        lines.append(Difference(
            topic=entry["topic"], paper=entry.get("paper"), quoted=bool(entry.get("quote")),
            ours=tuple((key, _grouped(by_cell, chosen)) for key, by_cell in values.items()
                       if any(v is not NOT_SET for v in by_cell.values())),
            same=_same(entry, values), note=entry.get("note")))
    return lines


def table(lines: list[Difference]) -> list[str]:
    """The lines as a markdown table."""
    out = ["| setting | the paper (its text; “in its words”) | ours (config key = value: cells) "
           "| same? | note (ours) |", "|---|---|---|---|---|"]
    for line in lines:
        paper = "—" if line.paper is None else f"“{line.paper}”" if line.quoted else line.paper
        ours = "<br>".join(f"`{key}` = {value}" for key, value in line.ours)
        out.append(f"| {line.topic} | {paper} | {ours} | {line.same} | {line.note or ''} |")
    return out


def _value(key: str, config: dict[str, Any], study_keys: dict[str, Any],
           provenance: dict[str, Any]) -> Any:
    if key in DERIVED:
        try:
            return DERIVED[key](config)
        except KeyError:
            return NOT_SET
    source, path = {"study": (study_keys, key[6:]), "provenance": (provenance, key[11:])}.get(
        key.split(".")[0], (config, key))
    for part in path.split("."):
        if not isinstance(source, dict) or part not in source:
            return NOT_SET
        source = source[part]
    return source


def _grouped(by_cell: dict[str, Any], chosen: dict[str, Any]) -> str:
    """``v (DQN, DDQN); w (DDPG 4r-gate)``: each value and the cells that have it."""
    groups: dict[str, list[str]] = {}
    for name, value in by_cell.items():
        if value is not NOT_SET:
            groups.setdefault(_shown(value), []).append(name)
    if len(groups) == 1:
        return next(iter(groups))
    return "; ".join(f"{value} ({_cells(names, chosen)})" for value, names in groups.items())


def _cells(names: list[str], chosen: dict[str, Any]) -> str:
    """Whole methods by name, the other cells by method and kind."""
    shown = []
    for method in dict.fromkeys(chosen[n]["method"] for n in names):
        mine = [n for n in names if chosen[n]["method"] == method]
        if len(mine) == sum(c["method"] == method for c in chosen.values()):
            shown.append(method.upper())
        else:
            shown += sorted({f"{method.upper()} {chosen[n]['kind']}" for n in mine})
    return ", ".join(shown)


def _shown(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, float):
        return f"{value:,g}" if abs(value) >= 1 or value == 0 else f"{value:g}"
    if isinstance(value, int) and not isinstance(value, bool):
        return f"{value:,}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_shown(v)}" for k, v in value.items())
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    return str(value)


def _same(entry: dict[str, Any], values: dict[str, dict[str, Any]]) -> str:
    if entry.get("same") is False:
        return "no"
    expected = entry.get("paper_value")
    if not expected:
        return "—"
    for key, paper in expected.items():
        for value in values.get(key, {}).values():
            if value is not NOT_SET and not _equal(value, paper):
                return "no"
    return "yes"


def _equal(ours: Any, paper: Any) -> bool:
    if isinstance(ours, list) and isinstance(paper, list):
        return len(ours) == len(paper) and all(map(_equal, ours, paper))
    if isinstance(ours, int | float) and isinstance(paper, int | float):
        return math.isclose(ours, paper, rel_tol=1e-9)
    return ours == paper
