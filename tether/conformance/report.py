"""Each check's verdict, as `tether conformance` prints it and writes it to --json.

A check passes when messages reached it and none broke it; it fails with the first message
that broke it (and how many did); it is skipped when no message reached it (the simulator
never connected, or the session ended before its first Step). The rules are the learner's,
named and in the order of its table (learner.step_checks.RULES, docs/protocol.md's table);
the session's own checks come around them.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any

from learner.step_checks import RULES
from protocol.messages import Hello

SESSION_CHECKS = {
    "hello": "the first message is a Hello the learner takes, offering a protocol version it speaks",
    "frames": "every message after the Welcome is one frame that the codec reads",
    "turns": "every message after the Welcome is a Step (or a Goodbye) with the next seq and the "
             "Hello's number of envs, written in the session's protocol version",
    "session": "the simulator plays the whole script: every episode to its DONE, until the Goodbye",
}
"""The checks that are not rules of a Step, and what each requires."""
REQUIRES = SESSION_CHECKS | {rule: " ".join(check.__doc__.split()) for rule, _, check in RULES}
"""What each check requires: a rule's is its docstring in learner.step_checks."""
CHECKS: tuple[tuple[str, str | None], ...] = (
    *((name, None) for name in ("hello", "frames", "turns")),
    *((rule, code) for rule, code, _ in RULES),
    ("session", None),
)
"""(check, the learner's error code for a rule, None for a session check), in report order."""


@dataclass(frozen=True)
class Place:
    """Where an episode was on the offending Step."""

    env: int
    """The env running it."""
    episode: int
    """Its number in the script, from 0."""
    tick: int
    """The tick the Step sent for that env."""


@dataclass(frozen=True)
class Offence:
    """The first message that broke a check."""

    detail: str
    """Why, in the learner's words: the Error it answers with (code: detail), or what went wrong."""
    seq: int | None = None
    """The offending Step's seq; None when it was not a Step (a Hello, a silence)."""
    places: tuple[Place, ...] = ()
    """The episodes the kit had running when that Step came."""
    refused_as: str | None = None
    """The rule the learner names for that Step (the first broken), when it is another one:
    this rule may be broken only as a consequence of that one."""

    def words(self) -> str:
        where = "" if self.seq is None else f"seq {self.seq} ({_where(self.places)}): "
        also = (f"; the learner refuses this Step as {self.refused_as}, broken first"
                if self.refused_as else "")
        return f"{where}{self.detail}{also}"


def _where(places: tuple[Place, ...]) -> str:
    if not places:
        return "no episode running"
    if len(places) == 1:
        place = places[0]
        return f"episode {place.episode}, env {place.env}, tick {place.tick}"
    return "episodes " + ", ".join(f"{p.episode} (env {p.env}, tick {p.tick})" for p in places)


class Report:
    """What a session found, filled in as it goes."""

    def __init__(self, endpoint: str, episodes_scripted: int) -> None:
        self.endpoint = endpoint
        self.episodes_scripted = episodes_scripted
        self.simulator: Hello | None = None
        """The Hello the session was opened with."""
        self.version: int | None = None
        """The protocol version agreed."""
        self.first: dict[str, Offence] = {}
        self.broken: Counter[str] = Counter()
        self.reached: set[str] = set()
        self.steps = 0
        """Steps the rules were tried on."""
        self.episodes = 0
        """Episodes run to their DONE."""
        self.failed_robots = 0
        """Robots dead on the DONE Steps."""
        self.successes = 0

    def reach(self, *checks: str) -> None:
        """A message reached these checks (they pass unless something breaks them)."""
        self.reached.update(checks)

    def offend(self, check: str, offence: Offence) -> None:
        self.reached.add(check)
        self.broken[check] += 1
        self.first.setdefault(check, offence)

    def verdict(self, check: str) -> str:
        if check in self.first:
            return "FAIL"
        return "PASS" if check in self.reached else "SKIP"

    @property
    def passed(self) -> bool:
        return all(self.verdict(check) == "PASS" for check, _ in CHECKS)

    def lines(self) -> list[str]:
        """The report as printed: who was checked, one line per check, the summary."""
        width = max(len(check) for check, _ in CHECKS)
        lines = [f"tether conformance at {self.endpoint}: {self._simulator()}"]
        for check, _ in CHECKS:
            verdict = self.verdict(check)
            text = {"PASS": "", "SKIP": "not checked: no message reached it"}.get(verdict)
            if text is None:
                count = self.broken[check]
                text = (f"broken {count} times; the first: " if count > 1 else "") + \
                    self.first[check].words()
            lines.append(f"{verdict}  {check:<{width}}  {text}".rstrip())
        lines.append(self.summary())
        return lines

    def summary(self) -> str:
        verdicts = Counter(self.verdict(check) for check, _ in CHECKS)
        failed = [check for check, _ in CHECKS if self.verdict(check) == "FAIL"]
        text = f"{'PASS' if self.passed else 'FAIL'}: {verdicts['PASS']} of {len(CHECKS)} checks passed"
        if failed:
            text += f"; failed: {', '.join(failed)}"
        if verdicts["SKIP"]:
            text += f"; {verdicts['SKIP']} not checked"
        return (f"{text}; {self.steps} Steps checked, {self.episodes} of {self.episodes_scripted} "
                f"episodes run to DONE ({self.failed_robots} robots failed, {self.successes} "
                f"successes)")

    def _simulator(self) -> str:
        hello = self.simulator
        if hello is None:
            return "no simulator session"
        envs = f"{hello.n_envs} env" + ("s" if hello.n_envs != 1 else "")
        return (f"simulator {hello.sim_name!r} (pid {hello.pid}, {envs}, offers "
                f"protocol {', '.join(map(str, hello.versions))}; session protocol v{self.version})")

    def as_dict(self) -> dict[str, Any]:
        """The same report as plain data, for --json."""
        hello = self.simulator
        return {
            "endpoint": self.endpoint,
            "simulator": None if hello is None else {
                "sim_name": hello.sim_name, "pid": hello.pid, "n_envs": hello.n_envs,
                "versions": list(hello.versions), "version": self.version},
            "passed": self.passed,
            "checks": [{"check": check, "code": code,
                        "requires": REQUIRES[check],
                        "verdict": self.verdict(check), "broken": self.broken[check],
                        "first": asdict(self.first[check]) if check in self.first else None}
                       for check, code in CHECKS],
            "steps_checked": self.steps,
            "episodes_run": self.episodes,
            "episodes_scripted": self.episodes_scripted,
            "failed_robots": self.failed_robots,
            "successes": self.successes,
            "summary": self.summary(),
        }
