"""tether.lifetime: a child ends with the process that started it, also when that process was
already gone by the time the child could ask for the signal."""

from __future__ import annotations

import subprocess
import sys

import pytest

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
                          timeout=60)
    assert (done.returncode, done.stdout.strip()) == (status, ran), done.stderr
