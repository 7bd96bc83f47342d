"""A progress reward: c for every metre the cylinder came nearer the goal over a tick.

The paper's reward says which way the cylinder moves, not how fast: its direction term is the
same at any speed, and with a horizon of about 100 ticks (γ 0.99) an episode's earlier end is
out of sight, so a value cannot tell a crawl from a fast carry (docs/notes/fast-recipes.md, What a
failing snapshot does). Adding c·(d − d′) to every tick's reward, d and d′ the cylinder's distance to
the goal before and after it, makes the near future of a fast carry worth more than a crawl's.

It changes what is learned, as γ 0.99 does, and on purpose: the potential-based form
c·(d − γ·d′) (Ng, Harada & Russell 1999) would leave every difference between two policies'
values as it is, and so the indifference too. The learner adds it to the rewards it learns
from; the simulator's reward, and so every episode's recorded return, stay the paper's.
"""

from __future__ import annotations

import numpy as np

from protocol.messages import Step


def goal_distance(step: Step) -> np.ndarray:
    """(E,) each env's cylinder-to-goal distance, m."""
    return np.hypot(*(step.goal - step.cylinder[:, :2]).T)


def progress_rewards(per_m: float, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """c·(d − d′) per transition, from the goal distances at its two ends (negative when the
    cylinder went away from the goal)."""
    return (per_m * (before - after)).astype(np.float32)
