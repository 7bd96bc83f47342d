"""Children that end with their parent, so no learner or simulator outlives what started it.

A study's work runs three levels deep (a Ray worker starts a work unit, which starts a learner
and its simulators). When a level is killed outright (SIGKILL, or Ray tearing down its workers)
it runs no clean-up, so each child asks Linux to send it SIGTERM when its parent dies
(``PR_SET_PDEATHSIG``); on SIGTERM every level unwinds as on Ctrl-C and stops its own children.
Elsewhere this is a no-op: children then rely on the clean-up paths alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import signal
import sys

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


def end_with_parent() -> None:
    """``preexec_fn`` for subprocess.Popen: SIGTERM this child when its parent dies."""
    if _PRCTL is not None:
        _PRCTL(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
