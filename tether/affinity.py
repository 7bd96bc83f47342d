"""`sims.pin_cpus`: the learner on CPUs of its own, the simulators kept off them.

After the learner sends its Acts it goes on to the learning update while the simulators step,
and the two should overlap. On the quiet 2-vCPU development VM they do; with another training
run on its cores a send from the learner took as long as a simulator tick (765 µs against 77
with the two pinned apart, bench/tick_profile.py), most likely because Linux woke the simulator
on the learner's CPU, and pinning gave 1.22-1.27x paper-mode ticks/s there, 0.91-0.99x on the
quiet machine (docs/performance.md). Pinning is opt-in: runs started side by side would all pin
their learners to the same CPUs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable
from dataclasses import dataclass


class PinningError(RuntimeError):
    """Pinning was asked for and this machine or process cannot give it."""


@dataclass(frozen=True)
class Placement:
    """Which CPUs the learner may run on, and which the simulators may share."""

    learner: frozenset[int]
    sims: frozenset[int]


def placement(available: Iterable[int], learner_threads: int) -> Placement:
    """The first ``learner_threads`` of the ``available`` CPUs for the learner, the rest for
    the simulators."""
    cpus = sorted(available)
    if len(cpus) <= learner_threads:
        raise PinningError(f"sims.pin_cpus: this process may use {len(cpus)} CPU(s) and the "
                           f"learner alone takes {learner_threads} (training.torch_threads); "
                           f"pinning needs at least one more for the simulators")
    return Placement(frozenset(cpus[:learner_threads]), frozenset(cpus[learner_threads:]))


def this_machine(learner_threads: int) -> Placement:
    """The placement over the CPUs this process may use (Linux only)."""
    if not hasattr(os, "sched_setaffinity"):
        raise PinningError("sims.pin_cpus needs Linux (os.sched_setaffinity)")
    return placement(os.sched_getaffinity(0), learner_threads)


def pin(pid: int, cpus: frozenset[int]) -> None:
    """Keep process ``pid`` (and the threads it starts) on ``cpus``; one that has already
    exited is left to the launcher, which reports its exit."""
    with contextlib.suppress(ProcessLookupError):
        os.sched_setaffinity(pid, cpus)
