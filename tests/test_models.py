"""The committed models still do what docs/results.md says (a small sample of test worlds)."""

from __future__ import annotations

import json

from tests.conftest import HANG_S, tether


def test_committed_ddqn_carries_the_cylinder_home(tmp_path):
    result = tether("eval", "--checkpoint", "models/ddqn-open-4.pt", "--robots", "4",
                    "--episodes", "8", "--run-dir", str(tmp_path / "eval"), timeout=HANG_S)
    summary = json.loads(result.stdout)
    assert summary["episodes"] == 8 and summary["successes"] >= 7
