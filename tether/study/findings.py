"""Our verdict on each of the paper's findings (the paper file's ``findings``): agrees,
contradicts, or not testable, and the evidence, from the pooled test points (results.json
``points``). Each claim's test is a function here, under the claim's id; the thresholds are ours.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

AGREES, CONTRADICTS, NOT_TESTABLE = "agrees", "contradicts", "not testable"
ROBUST_POINTS = 10.0
"""A model is robust across settings when its pooled rates stay within this many points."""
SLIGHT_DROP_POINTS = 20.0
"""A drop of at most this many points is slight."""
VALUE_BASED, POLICY_BASED = ("dqn", "ddqn"), ("ddpg", "td3")
NOT_RECORDED = ("our tests record each episode's outcome and length, and the recorded message "
                "logs are a few episodes of one model per method, not analysed for this")


@dataclass(frozen=True)
class Verdict:
    """One line of the findings table."""

    experiment: str
    """The experiment the claim is about."""
    paper: str
    """The paper's finding, as the paper file words it."""
    verdict: str
    """agrees, contradicts or not testable."""
    evidence: str
    """Ours: the numbers the verdict rests on, or why there are none."""


Points = list[dict[str, Any]]
Test = Callable[[Points], tuple[str, str]]


def verdicts(findings: list[dict[str, Any]], points: Points) -> list[Verdict]:
    """Each finding with our verdict on it."""
    out = []
    for finding in findings:
        test = TESTS.get(finding["id"])
        verdict, evidence = test(points) if test else (NOT_TESTABLE, "no test of this claim")
        out.append(Verdict(finding["experiment"], finding["paper"], verdict, evidence))
    return out


def table(lines: list[Verdict]) -> list[str]:
    out = ["| experiment | the paper's finding | our verdict | evidence (ours) |", "|---|---|---|---|"]
    return out + [f"| {v.experiment} | {v.paper} | **{v.verdict}** | {v.evidence} |" for v in lines]


def _pct(rate: float) -> str:
    return f"{rate * 100:.1f} %"


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def _in(points: Points, experiment: str, methods: tuple[str, ...]) -> Points:
    return [p for p in points if experiment in p["experiments"] and p["method"] in methods]


def _by_size(points: Points, method: str) -> dict[int, float]:
    """A method's scalability rates per test team size, averaged over its models."""
    sizes: dict[int, list[float]] = {}
    for p in _in(points, "scalability", (method,)):
        sizes.setdefault(p["test_robots"], []).append(p["success_rate"])
    return {size: _mean(rates) for size, rates in sorted(sizes.items())}


def _sizes_shown(sizes: dict[int, float]) -> str:
    return ", ".join(f"{n} robots {_pct(r)}" for n, r in sizes.items())


def _dqn_scales_poorly(points: Points) -> tuple[str, str]:
    sizes = _by_size(points, "dqn")
    if len(sizes) < 2:
        return NOT_TESTABLE, "DQN is not tested at two team sizes yet"
    worst = min(sizes, key=sizes.get)
    spread = (max(sizes.values()) - min(sizes.values())) * 100
    holds = worst == min(sizes) and spread > ROBUST_POINTS
    return (AGREES if holds else CONTRADICTS,
            f"DQN, mean of its models: {_sizes_shown(sizes)}; worst at {worst} robots, "
            f"{spread:.1f} points below its best")


def _ddqn_scales_up_not_down(points: Points) -> tuple[str, str]:
    up, down = [], []
    for p in _in(points, "scalability", ("ddqn",)):
        own = next((q["success_rate"] for q in points if q["method"] == "ddqn"
                    and q["kind"] == p["kind"] and q["test_robots"] == p["train_robots"]
                    and "scalability" in q["experiments"]), None)
        if own is not None and p["test_robots"] != p["train_robots"]:
            (up if p["test_robots"] > p["train_robots"] else down).append((own - p["success_rate"]) * 100)
    if not up or not down:
        return NOT_TESTABLE, "DDQN is not tested both above and below its training team size yet"
    holds = _mean(up) <= ROBUST_POINTS < _mean(down)
    return (AGREES if holds else CONTRADICTS,
            f"DDQN below its own team size's rate: by {_mean(up):.1f} points on larger teams, "
            f"{_mean(down):.1f} on smaller ones (mean over its models)")


def _policy_robust_to_team_size(points: Points) -> tuple[str, str]:
    shown, holds = [], True
    for method in POLICY_BASED:
        sizes = _by_size(points, method)
        if len(sizes) < 2:
            return NOT_TESTABLE, f"{method.upper()} is not tested at two team sizes yet"
        best = max(sizes.values())
        smallest = min(sizes)
        holds &= all((best - r) * 100 <= (SLIGHT_DROP_POINTS if n == smallest else ROBUST_POINTS)
                     for n, r in sizes.items())
        shown.append(f"{method.upper()}: {_sizes_shown(sizes)}")
    return (AGREES if holds else CONTRADICTS,
            "; ".join(shown) + f" (robust: within {ROBUST_POINTS:g} points of the best, "
            f"{SLIGHT_DROP_POINTS:g} at the smallest team)")


def _policy_more_resilient(points: Points) -> tuple[str, str]:
    gaps = {}
    for failures in sorted({p["failures"] for p in _in(points, "resilience", VALUE_BASED + POLICY_BASED)}):
        at = [p for p in _in(points, "resilience", VALUE_BASED + POLICY_BASED) if p["failures"] == failures]
        policy = [p["success_rate"] for p in at if p["method"] in POLICY_BASED]
        value = [p["success_rate"] for p in at if p["method"] in VALUE_BASED]
        if policy and value:
            gaps[failures] = (_mean(policy) - _mean(value)) * 100
    if len(gaps) < 2:
        return NOT_TESTABLE, "value- and policy-based models are not both tested at two failure rates yet"
    most, least = gaps[max(gaps)], gaps[min(gaps)]
    holds = most > 0 and most > least
    return (AGREES if holds else CONTRADICTS,
            "policy-based minus value-based mean rate: " + ", ".join(
                f"{gap:+.1f} points at {f * 100:g} % failing" for f, gap in gaps.items()))


def _value_trained_with_failures_better(points: Points) -> tuple[str, str]:
    pairs = []
    for method in VALUE_BASED:
        for robots in sorted({p["train_robots"] for p in _in(points, "resilience", (method,))}):
            mine = [p for p in _in(points, "resilience", (method,))
                    if p["train_robots"] == robots and p["failures"] > 0]
            trained = [p["success_rate"] for p in mine if p["train_failures"] > 0]
            untrained = [p["success_rate"] for p in mine if p["train_failures"] == 0]
            if trained and untrained:
                pairs.append((f"{method.upper()} {robots} robots", (_mean(trained) - _mean(untrained)) * 100))
    if not pairs:
        return NOT_TESTABLE, "no value-based model trained with and without failures is tested yet"
    better = sum(gain > 0 for _, gain in pairs)
    return (AGREES if better > len(pairs) / 2 else CONTRADICTS,
            "trained with failures minus without, mean over tests with failures: "
            + ", ".join(f"{name} {gain:+.1f} points" for name, gain in pairs)
            + f" (better in {better} of {len(pairs)})")


def _fewer_obstacles_easier(points: Points) -> tuple[str, str]:
    rates: dict[tuple[str, str], dict[int, float]] = {}
    for p in points:
        if "obstacles" in p["experiments"]:
            rates.setdefault((p["method"], p["kind"]), {})[p["obstacles"]] = p["success_rate"]
    pairs = {model: (r[2], r[4]) for model, r in rates.items() if {2, 4} <= set(r)}
    if not pairs:
        return NOT_TESTABLE, "no model is tested at both 2 and 4 obstacles yet"
    worse = [model for model, (two, four) in pairs.items() if four < two]
    shown = ", ".join(f"{m.upper()} {kind} {_pct(two)} → {_pct(four)}"
                      for (m, kind), (two, four) in pairs.items())
    return (AGREES if len(worse) == len(pairs) else CONTRADICTS,
            f"2 → 4 obstacles: {shown} (lower with 4 in {len(worse)} of {len(pairs)})")


def _gate_like_paper(points: Points) -> tuple[str, str]:
    gate = [p for p in points if "gate" in p["experiments"] and p["paper"] is not None]
    if not gate:
        return NOT_TESTABLE, "no gate model is tested yet"
    shown = ", ".join(f"{p['method'].upper()} {_pct(p['success_rate'])} [{p['ci95_low'] * 100:.1f}, "
                      f"{p['ci95_high'] * 100:.1f}] vs {p['paper']:.1f} % ({p['vs_paper']})" for p in gate)
    return AGREES if all(p["vs_paper"] == "overlaps" for p in gate) else CONTRADICTS, shown


def _not_recorded(_: Points) -> tuple[str, str]:
    return NOT_TESTABLE, NOT_RECORDED


TESTS: dict[str, Test] = {
    "dqn_scales_poorly": _dqn_scales_poorly,
    "ddqn_scales_up_not_down": _ddqn_scales_up_not_down,
    "policy_robust_to_team_size": _policy_robust_to_team_size,
    "policy_more_resilient": _policy_more_resilient,
    "value_trained_with_failures_better": _value_trained_with_failures_better,
    "fewer_obstacles_easier": _fewer_obstacles_easier,
    "paths_above_below_differ": _not_recorded,
    "policy_paths_smoother": _not_recorded,
    "gate_like_paper": _gate_like_paper,
    "value_stop_at_gate_midpoint": _not_recorded,
}
"""Each claim id of the paper file and the test of it on our points."""
