"""The episodes a conformance session hands out, and the world it sends: one fixed list, so
every run asks a simulator the same things (docs/conformance.md, What the session asks).

It covers every scenario (open, cylinders with 1 and 4 discs, the gate at 4 m and at 10 m),
teams of 1, 2, 4 and 8 robots, failures off and at 0.75, and both ways an episode starts: in
the Act answering the last one's DONE (DONE → FIRST) and after an IDLE Step (DONE → IDLE →
FIRST). Episodes are 200 ticks, so a session takes seconds. The seeds with failures on were
picked so that a robot of tether's own simulator fails within those 200 ticks (failure ticks
are drawn over 2250), so the failure rule sees dead robots; another simulator draws its own.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from protocol.world import EpisodeSpec, WorldSettings

WORLD = WorldSettings(max_ticks=200)
"""The Welcome's world: the defaults, with episodes of 20 s."""
ACTION_MAX_CM_S = 1.0
"""The baseline controller's largest wheel-speed change per tick (the original setup's), so the
robots reach full speed within 10 ticks and the short episodes move."""


@dataclass(frozen=True)
class Scripted:
    """One episode of the script."""

    spec: EpisodeSpec
    """What the reset says; its ``env`` is set to the env it is handed to."""
    after_idle: bool = False
    """Hand it only to an env that was IDLE on the Step answered, so that env goes DONE →
    IDLE → FIRST; otherwise it starts in the Act that answers a DONE, as the learner does."""

    def in_env(self, env: int) -> EpisodeSpec:
        return replace(self.spec, env=env)


SCRIPT: tuple[Scripted, ...] = (
    Scripted(EpisodeSpec(env=0, seed=1, robots=1, scenario="open")),
    Scripted(EpisodeSpec(env=0, seed=44, robots=2, scenario="open", failure_max_fraction=0.75),
             after_idle=True),
    Scripted(EpisodeSpec(env=0, seed=1, robots=4, scenario="cylinders", params={"obstacles": 1})),
    Scripted(EpisodeSpec(env=0, seed=17, robots=8, scenario="cylinders", params={"obstacles": 4},
                         failure_max_fraction=0.75), after_idle=True),
    Scripted(EpisodeSpec(env=0, seed=6, robots=4, scenario="gate", params={"gate_opening_m": 4.0},
                         failure_max_fraction=0.75)),
    Scripted(EpisodeSpec(env=0, seed=1, robots=8, scenario="gate", params={"gate_opening_m": 10.0}),
             after_idle=True),
)
"""The session's episodes, handed out in this order to whichever env is free."""
