"""A test point's success rate pooled over its training seeds, with a 95 % interval that counts
both kinds of chance in it: which seeds trained the models, and which episodes tested them.

The interval is a two-level (cluster) bootstrap, scipy.stats.bootstrap doing the resampling at
each level, with a fixed random generator so that a report reads the same every time:

1. episodes: within each seed, its test episodes are resampled with replacement, giving
   ``RESAMPLES`` replicates of that seed's rate for every place a seed can take in level 2;
2. seeds: the seeds are resampled with replacement, and replicate b's pooled rate is the mean,
   over the seeds it drew, of each drawn seed's own b-th episode replicate (a seed drawn twice
   brings two independent episode replicates).

The interval is the percentile interval of those pooled replicates. With one seed, level 2
always draws that seed and the interval is the bootstrap of its episodes alone. A bootstrap sees
only what was observed: where every seed succeeded (or failed) in every episode, the interval is
that single point, and the per-seed Wilson intervals say how far the truth could be from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import stats

RESAMPLES = 4000
"""Bootstrap replicates of the pooled rate."""
RNG_SEED = 2022
"""Seed of the resampling: the same counts always give the same interval."""
CONFIDENCE = 0.95
"""Coverage of the interval."""
BATCH = 1000
"""Replicates scipy resamples at once: bounds the memory of 500-episode resamples."""


@dataclass(frozen=True)
class Pooled:
    """A test point's rate over its seeds."""

    rate: float
    """Mean of the seeds' success rates: each seed weighs the same."""
    low: float
    """Lower end of the 95 % two-level bootstrap interval."""
    high: float
    """Upper end of it."""


@lru_cache(maxsize=4096)
def pooled(counts: tuple[tuple[int, int], ...]) -> Pooled:
    """The pooled rate of ``counts``, one (successes, episodes) per seed, and its interval;
    cached, since a running study redraws its report after every finished unit."""
    if not counts or any(not 0 <= successes <= episodes or episodes < 1 for successes, episodes in counts):
        raise ValueError(f"need at least one seed, each with 0 <= successes <= episodes >= 1: {counts}")
    rng = np.random.default_rng(RNG_SEED)
    seeds = len(counts)
    rates = np.array([successes / episodes for successes, episodes in counts])
    # replicates[s, j, b]: seed s's b-th episode replicate when it is the j-th seed drawn.
    replicates = np.stack([_episode_replicates(s, n, seeds * RESAMPLES, rng).reshape(seeds, RESAMPLES)
                           for s, n in counts])
    if seeds == 1:
        distribution = replicates[0, 0]
    else:
        places = np.arange(seeds)

        def pooled_replicates(drawn: np.ndarray, axis: int = -1) -> np.ndarray:
            drawn = drawn.astype(int)
            if drawn.ndim == 1:  # the seeds as observed
                return rates[drawn].mean()
            return replicates[drawn, places, np.arange(len(drawn))[:, None]].mean(axis=axis)

        # batch=None hands statistic all RESAMPLES draws of seeds at once, so row b is replicate b.
        distribution = stats.bootstrap((places.astype(float),), pooled_replicates,
                                       n_resamples=RESAMPLES, batch=None, vectorized=True,
                                       method="percentile", rng=rng).bootstrap_distribution
    low, high = np.percentile(distribution, [50 * (1 - CONFIDENCE), 50 * (1 + CONFIDENCE)])
    rate = float(rates.mean())
    return Pooled(rate=rate, low=float(min(low, rate)), high=float(max(high, rate)))


def _episode_replicates(successes: int, episodes: int, count: int,
                        rng: np.random.Generator) -> np.ndarray:
    """``count`` bootstrap replicates of one seed's rate, resampling its test episodes."""
    if episodes < 2:  # one episode resamples into nothing but itself
        return np.full(count, successes / episodes)
    outcomes = np.r_[np.ones(successes), np.zeros(episodes - successes)]
    return stats.bootstrap((outcomes,), np.mean, n_resamples=count, batch=BATCH, vectorized=True,
                           method="percentile", rng=rng).bootstrap_distribution


def versus(low: float, high: float, paper: float) -> str:
    """Where our interval lies against the paper's number: above, overlaps or below."""
    return "above" if low > paper else "below" if high < paper else "overlaps"
