"""The layering of README's 'How it fits together': protocol knows no Box2D or torch, the simulator no torch,
the learner no Box2D. A simulator process that imported torch would start seconds slower."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import ROOT


@pytest.mark.parametrize(("modules", "forbidden"), [
    ("protocol.codec, protocol.log, protocol.security, protocol.actions", ("torch", "Box2D")),
    ("sim_server.client, sim_server.vec_env, sim_server.render, tether.cli, tether.envs",
     ("torch",)),
    ("learner.run, learner.trainer, learner.server", ("Box2D",)),
])
def test_packages_import_only_their_own_world(modules, forbidden):
    probe = f"import sys, {modules}; print([m for m in {forbidden!r} if m in sys.modules])"
    result = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True,
                            text=True, timeout=60, check=True)
    assert result.stdout.strip() == "[]"
