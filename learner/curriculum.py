"""The gate opening each training episode runs at, by schedule or by the learner's success.

By schedule (``episodes.gate_curriculum.every_episodes``) an episode's opening is a function of
its number alone. Adaptive (``narrow_on_success``), the opening narrows once enough of the last
episodes at the current opening succeeded, so it depends on how training went: each episode's
opening is fixed when it is first handed out and kept if it is handed out again (its simulator
vanished), and all of it is in the resume point, so a resumed run narrows where the first would
have.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from learner.config import GateCurriculum


class Curriculum:
    """Openings per episode number, and the training outcomes that move an adaptive one on."""

    def __init__(self, plan: GateCurriculum) -> None:
        self.plan = plan
        self.stage = 0
        """Narrowings so far (adaptive)."""
        self._openings: dict[int, float] = {}  # episodes handed out and not finished (adaptive)
        self._outcomes: deque[bool] = deque(maxlen=plan.success_window)

    @property
    def current_m(self) -> float:
        """The opening a new episode is handed out at now (adaptive)."""
        return self.plan.stage_opening_m(self.stage)

    def opening_m(self, episode: int) -> float:
        if not self.plan.adaptive:
            return self.plan.opening_m(episode)
        return self._openings.setdefault(episode, self.current_m)

    def finished(self, episode: int, success: bool) -> None:
        """Count a training episode's outcome, if it ran at the current opening."""
        if not self.plan.adaptive or self._openings.pop(episode, None) != self.current_m:
            return
        self._outcomes.append(success)
        window = self._outcomes.maxlen
        if (len(self._outcomes) == window and sum(self._outcomes) >= self.plan.narrow_on_success * window
                and self.current_m > self.plan.end_m):
            self.stage += 1
            self._outcomes.clear()

    def state_dict(self) -> dict[str, Any]:
        return {"stage": self.stage, "outcomes": list(self._outcomes),
                "openings": [[episode, opening] for episode, opening in sorted(self._openings.items())]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.stage = int(state["stage"])
        self._outcomes = deque((bool(x) for x in state["outcomes"]), maxlen=self.plan.success_window)
        self._openings = {int(episode): float(opening) for episode, opening in state["openings"]}
