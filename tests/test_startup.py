"""A fixed policy's learner starts without torch: importing it is most of a short eval's start-up
(bench/startup_bench.py)."""

import subprocess
import sys

PROBE = """
import sys
from learner.config import load_config
from learner.run import make_controller
from learner.checkpoint import CheckpointError  # as `tether learn` does
for policy in ("baseline", "random"):
    make_controller(load_config(None, {"policy": policy}))
print("torch" in sys.modules)
make_controller(load_config(None, {"policy": "dqn"}))
print("torch" in sys.modules)
"""


def test_a_fixed_policys_learner_imports_no_torch_and_a_trainer_does():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True"]
