"""The experiment director: which episode each environment runs next.

The learner, not the simulator, decides the experiment (docs/task.md, The pipeline). Episodes are
numbered in the order they are handed out; an episode's spec is a pure function of the plan, the run seed and
its number (and, with an adaptive gate curriculum, of the opening it was first handed out at), so an
episode lost with its simulator is handed out again unchanged.
"""

from __future__ import annotations

import heapq
from dataclasses import replace
from typing import Any

from learner.config import EpisodePlan
from learner.curriculum import Curriculum
from learner.seeds import episode_seed
from protocol.scenarios import GateParams
from protocol.world import EpisodeSpec


class Director:
    """Hands out episode numbers 0 … count-1 and knows when all have finished."""

    def __init__(self, plan: EpisodePlan, run_seed: int) -> None:
        self.plan = plan
        self.run_seed = run_seed
        self.params = plan.params()
        """The scenario's parameters: every episode's, but a gate's opening under the curriculum."""
        self.curriculum = Curriculum(plan.gate_curriculum)
        self.finished = 0
        self._next = 0
        self._returned: list[int] = []  # aborted episodes, handed out again first (lowest first)
        self._running: set[int] = set()
        self.stopped = False
        """Stopped early (learner.early_stop): nothing more is handed out or finishes."""

    @property
    def complete(self) -> bool:
        """Every episode of the plan has finished, or the plan was stopped early."""
        return self.stopped or self.finished >= self.plan.count

    def stop(self) -> None:
        """End the plan now: the episodes still running are dropped, none is handed out."""
        self.stopped = True

    def next_episode(self, env: int) -> tuple[int, EpisodeSpec] | None:
        """The next episode for environment ``env``, or None when none is left to hand out."""
        if self.stopped:
            return None
        if self._returned:
            index = heapq.heappop(self._returned)
        elif self._next < self.plan.count:
            index = self._next
            self._next += 1
        else:
            return None
        self._running.add(index)
        return index, self.spec(index, env)

    def spec(self, index: int, env: int) -> EpisodeSpec:
        """The layout of episode ``index``, as run in environment ``env``."""
        plan, params = self.plan, self.params
        if plan.gate_curriculum.enabled and type(params) is GateParams:
            params = replace(params, gate_opening_m=self.curriculum.opening_m(index))
        return EpisodeSpec(
            env=env,
            seed=episode_seed(plan.seed_stream, self.run_seed, index),
            robots=plan.robots_cycle[index % len(plan.robots_cycle)] if plan.robots_cycle
            else plan.robots,
            scenario=plan.scenario,
            params=params,
            failure_max_fraction=plan.failure_max_fraction,
        )

    def episode_finished(self, index: int, success: bool) -> None:
        self._running.discard(index)
        self.finished += 1
        self.curriculum.finished(index, success)

    def state_dict(self) -> dict[str, Any]:
        """Where the plan stands; episodes still running count as returned (run again)."""
        return {"handed_out": self._next, "finished": self.finished,
                "returned": sorted([*self._returned, *self._running]),
                "curriculum": self.curriculum.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._next, self.finished = int(state["handed_out"]), int(state["finished"])
        self._returned = [int(index) for index in state["returned"]]
        heapq.heapify(self._returned)
        self._running = set()
        if "curriculum" in state:  # resume points written before the adaptive curriculum have none
            self.curriculum.load_state_dict(state["curriculum"])

    def episode_aborted(self, index: int) -> None:
        """The episode's simulator vanished: hand the same episode out again."""
        if index in self._running:
            self._running.discard(index)
            heapq.heappush(self._returned, index)
