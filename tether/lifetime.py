"""Children that end with their parent, so no learner or simulator outlives what started it.

A study's work runs three levels deep (a Ray worker starts a work unit, which starts a learner
and its simulators). When a level is killed outright (SIGKILL, or Ray tearing down its workers)
it runs no clean-up, so each child asks Linux to send it SIGTERM when its parent dies
(``PR_SET_PDEATHSIG``); on SIGTERM every level unwinds as on Ctrl-C and stops its own children.
A parent that dies between the fork and that request sends nothing, and a SIGTERM pending while
it starts a child makes this likely (the parent exits as soon as the fork returns, while the child
still runs its ``preexec_fn``), so the child then checks that its parent is still the process that
forked it, and ends at once otherwise. Elsewhere this is a no-op: children then rely on the
clean-up paths alone.

That one signal is all a child whose parent died gets, so it must not be lost. Two places lost it:
the child between the fork and the exec still has its parent's Python handler, which only notes
the signal for Python code that never runs before the exec (so the child takes the default
action instead); and Python drops an exception raised where it cannot propagate, in a weakref
callback or a ``__del__`` ("Exception ignored in ..."), which is where a handler's ``sys.exit``
lands when SIGTERM arrives while imports drop their module locks: the learner of a killed study
then served on for ever, waiting for simulators nobody would start (``unwind_on_sigterm`` ends
such a process at once).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import subprocess
import sys
from collections.abc import Callable

PR_SET_PDEATHSIG = 1


def _resolve_prctl():
    """Looked up once, in the parent: the child between fork and exec only makes the call."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _resolve_prctl()


def ending_with_this_process() -> Callable[[], None]:
    """A ``preexec_fn`` for subprocess.Popen: the child gets SIGTERM when this process dies, and
    ends at once if it already has."""
    parent = os.getpid()

    def end_with_parent() -> None:
        if _PRCTL is not None:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, until the exec
            _PRCTL(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
            if os.getppid() != parent:
                os._exit(128 + signal.SIGTERM)

    return end_with_parent


class Terminated(SystemExit):
    """SIGTERM, unwinding this process as ``sys.exit(143)`` does."""

    def __init__(self) -> None:
        super().__init__(128 + signal.SIGTERM)


def unwind_on_sigterm() -> None:
    """On SIGTERM raise Terminated, so that every level's clean-up runs (a learner closes its
    records, a launcher stops its children). Where Python drops it instead (it landed in a
    weakref callback or a ``__del__``), the process ends as if killed, at once: its children
    end by their own parent-death signal, as when a level is killed outright."""
    previous = sys.unraisablehook

    def end_if_dropped(unraisable) -> None:
        if not isinstance(unraisable.exc_value, Terminated):
            previous(unraisable)
            return
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)

    signal.signal(signal.SIGTERM, _terminate)
    sys.unraisablehook = end_if_dropped


def _terminate(*_: object) -> None:
    raise Terminated


def stop_process_group(child: subprocess.Popen, wait_s: float) -> None:
    """SIGTERM the whole process group that ``child`` leads (started with
    ``start_new_session``; it unwinds as on Ctrl-C), then SIGKILL what stays past ``wait_s``."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(child.pid, sig)
        except ProcessLookupError:
            return
        try:
            child.wait(timeout=wait_s)
            return
        except subprocess.TimeoutExpired:
            continue
