"""tether.lifetime: a child ends with the process that started it, also when that process was
already gone by the time the child could ask for the signal."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from tests.conftest import HANG_S

PROBE = """
import os, subprocess, sys
from tether.lifetime import ending_with_this_process

preexec = ending_with_this_process()
if sys.argv[1] == "gone":
    # Start the child from a forked copy: to the child, the process that asked is not its parent,
    # as when the parent died between the fork and the child's request.
    pid = os.fork()
    if pid:
        os._exit(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
child = subprocess.Popen([sys.executable, "-c", "print('ran')"], preexec_fn=preexec)
os._exit(child.wait())
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
@pytest.mark.parametrize(("parent", "status", "ran"), [("alive", 0, "ran"), ("gone", 143, "")])
def test_a_child_whose_parent_is_gone_ends_before_it_runs(parent, status, ran):
    done = subprocess.run([sys.executable, "-c", PROBE, parent], capture_output=True, text=True,
                          timeout=HANG_S)
    assert (done.returncode, done.stdout.strip()) == (status, ran), done.stderr


DEATH_BEFORE_EXEC = """
import os, signal, subprocess, sys
from tether.lifetime import ending_with_this_process

signal.signal(signal.SIGTERM, lambda *_: None)  # a parent's Python handler: it only takes note
asked = ending_with_this_process()

def preexec():
    asked()
    os.kill(os.getpid(), signal.SIGTERM)  # the parent's death signal, between the check and the exec

print(subprocess.Popen([sys.executable, "-c", "print('ran')"], preexec_fn=preexec).wait())
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_death_signal_between_the_check_and_the_exec_ends_the_child():
    done = subprocess.run([sys.executable, "-c", DEATH_BEFORE_EXEC], capture_output=True, text=True,
                          timeout=HANG_S)
    assert done.stdout.split() == ["-15"], done.stderr  # ended by SIGTERM, before it ran


DROPPED = """
import os, signal, weakref
from tether.lifetime import unwind_on_sigterm

def went_on():
    print("went on")

unwind_on_sigterm()
lock = type("ModuleLock", (), {})()
# SIGTERM while a weakref callback runs, as when imports drop their module locks: Python prints
# "Exception ignored in ..." and drops the handler's exception.
watch = weakref.ref(lock, lambda _: os.kill(os.getpid(), signal.SIGTERM))
del lock
went_on()
"""


def test_sigterm_that_python_drops_in_a_weakref_callback_still_ends_the_process():
    done = subprocess.run([sys.executable, "-c", DROPPED], capture_output=True, text=True, timeout=HANG_S)
    assert (done.returncode, done.stdout) == (-signal.SIGTERM, ""), done.stderr  # ended at once
