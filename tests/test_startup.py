"""How a learner starts: a fixed policy's without torch (importing it is most of a short eval's
start-up, bench/startup_bench.py), a checkpoint's with the torch threads it was given."""

import subprocess
import sys

from tests.conftest import HANG_S, ROOT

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
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=HANG_S)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True"]


THREADS_PROBE = """
import torch
from learner.config import load_config
from learner.run import make_controller
torch.set_num_threads(2)
make_controller(load_config(None, {"checkpoint": "models/dqn-fast-open-4.pt",
                                   "training.torch_threads": 1}))
print(torch.get_num_threads())
"""


def test_a_checkpoints_learner_keeps_to_its_torch_threads():
    """An evaluation's learner shares the cores with its simulators as a trainer does: more
    torch threads than it was given stall each greedy step while a simulator holds a core."""
    done = subprocess.run([sys.executable, "-c", THREADS_PROBE], capture_output=True, text=True,
                          timeout=HANG_S, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1"]
