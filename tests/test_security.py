"""CURVE: only listed simulators reach the learner; non-loopback binds need keys."""

from __future__ import annotations

import json

import pytest

from learner.config import ConfigError, load_config
from protocol.security import make_certificate
from tests.conftest import HANG_S, tether


@pytest.fixture
def keys(tmp_path):
    folder = tmp_path / "keys"
    allowed = tmp_path / "allowed"
    allowed.mkdir()
    _, learner_secret = make_certificate(folder, "learner")
    sim_public, _ = make_certificate(folder, "sim-a")
    make_certificate(folder, "sim-b")  # a simulator nobody listed
    (allowed / sim_public.name).write_bytes(sim_public.read_bytes())
    return folder, allowed, learner_secret


def test_listed_simulator_is_served_and_an_unlisted_one_is_refused(keys, learner_process):
    folder, allowed, learner_secret = keys
    process, endpoint, run_dir = learner_process(
        "episodes.count=1", "episodes.robots=2", "world.max_ticks=20",
        f"curve.server_certificate={learner_secret}", f"curve.allowed_clients={allowed}")
    server_key = str(folder / "learner.key")

    refused = tether("sim", "--endpoint", endpoint, "--reply-timeout", "2", "--name", "b",
                     "--server-key", server_key, "--key", str(folder / "sim-b.key_secret"),
                     check=False, timeout=HANG_S)
    assert refused.returncode == 2 and "refused the connection in the handshake" in refused.stderr

    no_keys = tether("sim", "--endpoint", endpoint, "--reply-timeout", "2", check=False, timeout=HANG_S)
    assert no_keys.returncode == 2 and "refused the connection in the handshake" in no_keys.stderr

    served = tether("sim", "--endpoint", endpoint, "--name", "a", "--server-key", server_key,
                    "--key", str(folder / "sim-a.key_secret"), timeout=HANG_S)
    assert "goodbye" in served.stdout
    assert process.wait(timeout=HANG_S) == 0
    stats = json.loads((run_dir / "stats.json").read_text())
    assert stats["episodes_finished"] == 1 and stats["auth_refused"] >= 1
    assert "refused a simulator" in process.stdout.read()


def test_a_non_loopback_bind_needs_curve_keys(keys):
    _, allowed, learner_secret = keys
    with pytest.raises(ConfigError, match="needs CURVE keys"):
        load_config(None, {"endpoint": "tcp://0.0.0.0:5555"})
    config = load_config(None, {"endpoint": "tcp://0.0.0.0:5555",
                                "curve.server_certificate": str(learner_secret),
                                "curve.allowed_clients": str(allowed)})
    assert config.curve.enabled
    with pytest.raises(ConfigError, match="go together"):
        load_config(None, {"curve.server_certificate": str(learner_secret)})


def test_a_missing_certificate_is_a_clear_error(tmp_path):
    result = tether("sim", "--endpoint", "tcp://127.0.0.1:1", "--server-key",
                    str(tmp_path / "nope.key"), "--key", str(tmp_path / "nope.key_secret"),
                    check=False, timeout=HANG_S)
    assert result.returncode == 2
    assert "not a readable CURVE certificate" in result.stderr and "Traceback" not in result.stderr
