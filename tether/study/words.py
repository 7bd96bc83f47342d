"""Training kinds and test points in words, for the report's titles, tables and figures, so a
reader needs no cell names (``4r-cyl2``) to follow them."""

from __future__ import annotations

from tether.study.spec import KIND_PATTERN, Study, TestPoint


def kind_words(study: Study, kind: str) -> str:
    """``4r-fail50`` → "4 robots, up to 50 % failing"."""
    match = KIND_PATTERN.match(kind)
    condition = study.conditions[match["condition"]]
    if condition.scenario == "gate":  # its opening is the curriculum's, not one width
        scene = "a gate narrowed by the curriculum" if condition.gate_curriculum else "a gate"
    else:
        scene = condition.settings().words()
    failing = f", up to {condition.failures * 100:g} % failing" if condition.failures else ""
    return f"{match['robots']} robots, {scene}{failing}"


def point_words(point: TestPoint) -> str:
    """``4r-gate4`` → "4 robots, a gate 4 m wide"."""
    failing = f", up to {point.failures * 100:g} % failing" if point.failures else ""
    return f"{point.robots} robots, {point.settings().words()}{failing}"


def percent(rate: float, low: float, high: float) -> str:
    """A rate and its interval: "92.4 % [89.7, 94.4]"."""
    return f"{rate * 100:.1f} % [{low * 100:.1f}, {high * 100:.1f}]"
