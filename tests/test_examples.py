"""The examples run end to end: a few hundred training steps, then a greedy evaluation line."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT

SHORT = ["--total-steps", "300", "--worlds", "2", "--max-ticks", "100",
         "--eval-episodes", "2", "--eval-max-ticks", "100"]
SELECT = ["--select-every", "150", "--select-episodes", "2"]
RESULT = re.compile(r"^result: success_rate=(\d\.\d{3}) episodes=2 ", re.MULTILINE)


@pytest.mark.parametrize(("script", "options"), [("examples/cleanrl_dqn.py", SELECT),
                                                  ("examples/sb3_dqn.py", [])])
def test_example_trains_and_prints_its_success_rate(script, options):
    done = subprocess.run([sys.executable, script, *SHORT, *options], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    match = RESULT.search(done.stdout)
    assert match, done.stdout
    assert 0.0 <= float(match.group(1)) <= 1.0


def test_sb3_adapter_refuses_failures():
    done = subprocess.run([sys.executable, "-c", "import sys; sys.argv[1:] = []; "
                           "from examples.sb3_dqn import SB3Robots; SB3Robots(1, 0, failures=0.5)"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode != 0 and "failures=0" in done.stderr
