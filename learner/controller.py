"""What the server asks of whoever chooses the actions: a fixed policy or a training agent.

The server owns sockets, sessions and episodes; a controller owns the decisions. Keeping this
seam narrow lets the same server run a scripted policy, evaluate a checkpoint or train.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np

from learner.policies import Policy
from learner.records import EpisodeRecord
from protocol.messages import EnvStatus, Step

if TYPE_CHECKING:  # torch, which a fixed policy's learner never imports (start-up)
    from learner.algorithms import Algorithm


def status_mask(*statuses: EnvStatus) -> np.ndarray:
    """A look-up table: ``table[step.status]`` is True where an env's status is one of
    ``statuses`` (one fancy index per Step, where ``np.isin`` costs several times more)."""
    return np.array([status in statuses for status in EnvStatus])


ACTING = status_mask(EnvStatus.FIRST, EnvStatus.RUNNING)
"""Envs whose robots act on this Step."""


class ActRequest(NamedTuple):
    """One simulator's Step to answer."""

    sim: str
    step: Step
    acting: np.ndarray
    """bool (R,): the rows of running episodes (the simulator ignores the others)."""
    starts: np.ndarray
    """int (E + 1,): env e's robot rows are ``starts[e] : starts[e + 1]``."""
    acting_envs: int
    """How many envs act on this Step (the environment ticks it counts)."""

    @classmethod
    def of(cls, sim: str, step: Step) -> ActRequest:
        envs_acting = ACTING[step.status]
        return cls(sim, step, np.repeat(envs_acting, step.robots),
                   np.concatenate([[0], np.cumsum(step.robots)]), int(envs_acting.sum()))


class Controller(Protocol):
    record_fields: tuple[str, ...]
    """Names of the extra fields ``episode_finished`` adds to each episode record."""

    def actions(self, requests: list[ActRequest]) -> list[np.ndarray]:
        """Wheel-speed changes (R, 2) float32 cm/s for every robot row of each request's Step,
        decided together (the server batches the Steps of all simulators waiting)."""
        ...

    def after_reply(self) -> None:
        """Runs after the answer is sent, while the simulator steps its physics."""
        ...

    def episode_finished(self, record: EpisodeRecord) -> dict[str, Any]:
        """An episode ended: returns extra fields for its record (e.g. loss, epsilon)."""
        ...

    def forget(self, sim: str) -> None:
        """The simulator left: drop whatever was kept for its unfinished episodes."""
        ...


class GreedyPolicy:
    """A trained algorithm acting greedily: no ε, no noise (the paper's test condition)."""

    def __init__(self, algorithm: Algorithm) -> None:
        self.algorithm = algorithm

    def wheel_deltas(self, obs: np.ndarray) -> np.ndarray:
        return self.algorithm.space.to_wheel_deltas(self.algorithm.act(obs, explore=False))


class PolicyController:
    """Acts with a fixed policy; learns nothing."""

    record_fields: tuple[str, ...] = ()

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def actions(self, requests: list[ActRequest]) -> list[np.ndarray]:
        return on_acting_rows(requests, self.policy.wheel_deltas, (2,), np.float32)

    def after_reply(self) -> None:
        pass

    def episode_finished(self, record: EpisodeRecord) -> dict[str, Any]:
        return {}

    def forget(self, sim: str) -> None:
        pass


def on_acting_rows(
    requests: list[ActRequest],
    decide: Callable[[np.ndarray], np.ndarray],
    shape: tuple[int, ...],
    dtype: type[np.generic],
) -> list[np.ndarray]:
    """``decide`` called once on the acting rows of every request (one forward pass for all
    simulators), its answer scattered back per request; rows not acting get zeros. One Step
    whose rows all act (a paper-mode tick) is decided as it is, without gathering."""
    if len(requests) == 1 and len(requests[0].acting) and requests[0].acting.all():
        return [decide(requests[0].step.obs).astype(dtype, copy=False)]
    out = [np.zeros((len(r.step.obs), *shape), dtype=dtype) for r in requests]
    counts = [int(r.acting.sum()) for r in requests]
    if sum(counts):
        decided = decide(np.concatenate([r.step.obs[r.acting] for r in requests]))
        for rows, request, part in zip(out, requests, np.split(decided, np.cumsum(counts)[:-1]),
                                       strict=True):
            rows[request.acting] = part
    return out
