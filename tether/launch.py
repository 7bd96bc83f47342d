"""`tether run`: one learner and K simulator processes as real subprocesses, supervised.

The launcher starts the learner, waits for the endpoint it bound (written to the run directory
once the socket is bound, so there is no sleeping and no port guessing), starts the simulators,
and then watches: any child failing, or Ctrl-C, stops them all and the launcher exits non-zero.
"""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from learner.config import load_config
from learner.run_dir import ENDPOINT_FILE

ENDPOINT_WAIT_S = 60.0
SIM_EXIT_WAIT_S = 15.0
STOP_WAIT_S = 5.0
POLL_S = 0.05


class LaunchError(RuntimeError):
    """A child process failed; the message says which and how."""


def run_experiment(config_path: str | None, overrides: dict[str, Any], run_dir: Path) -> None:
    """Launch the run that ``config_path`` + ``overrides`` describe, into ``run_dir``."""
    config = load_config(config_path, overrides)  # refuse a bad config before starting anything
    learner_args = [*(["--config", config_path] if config_path else []), "--run-dir", str(run_dir)]
    for key, value in overrides.items():
        learner_args += ["--set", f"{key}={json.dumps(value)}"]
    launch(learner_args, run_dir, config.sims.processes, config.sims.envs)


def launch(learner_args: list[str], run_dir: Path, processes: int, envs: int) -> None:
    """Run one learner (``python -m learner`` + args) and ``processes`` simulators to the end."""
    children: dict[str, subprocess.Popen] = {}
    try:
        children["learner"] = _start([sys.executable, "-m", "learner", *learner_args])
        endpoint = _wait_for_endpoint(run_dir / ENDPOINT_FILE, children["learner"])
        for k in range(processes):
            name = f"sim-{k}"
            children[name] = _start([sys.executable, "-m", "sim_server", "--endpoint", endpoint,
                                     "--envs", str(envs), "--name", name])
        _supervise(children)
    except KeyboardInterrupt:
        # Ctrl-C reached the children too (one process group): let them unwind first.
        _stop(children.values(), grace_s=STOP_WAIT_S)
        raise
    finally:
        _stop(children.values())


def _start(argv: list[str]) -> subprocess.Popen:
    """Children report on the launcher's stderr, so its stdout stays for results (eval's JSON)."""
    return subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=sys.stderr)


def _wait_for_endpoint(path: Path, learner: subprocess.Popen) -> str:
    deadline = time.monotonic() + ENDPOINT_WAIT_S
    while time.monotonic() < deadline:
        if path.exists():
            return path.read_text().strip()
        if learner.poll() is not None:
            raise LaunchError(f"learner exited with status {learner.returncode} before binding")
        time.sleep(POLL_S)
    raise LaunchError(f"learner did not bind within {ENDPOINT_WAIT_S:.0f} s")


def _supervise(children: dict[str, subprocess.Popen]) -> None:
    learner = children["learner"]
    while learner.poll() is None:
        for name, child in children.items():
            status = child.poll()
            if status not in (None, 0):
                raise LaunchError(f"{name} exited with status {status}")
        time.sleep(POLL_S)
    if learner.returncode != 0:
        raise LaunchError(f"learner exited with status {learner.returncode}")
    deadline = time.monotonic() + SIM_EXIT_WAIT_S
    for name, child in children.items():
        try:
            status = child.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            raise LaunchError(f"{name} did not exit after the learner finished") from None
        if status != 0:
            raise LaunchError(f"{name} exited with status {status}")


def _stop(children, grace_s: float = 0.0) -> None:
    """After ``grace_s``, SIGTERM every child still running, then SIGKILL what stays."""
    deadline = time.monotonic() + grace_s
    for child in children:
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.wait(timeout=max(0.0, deadline - time.monotonic()))
    running = [c for c in children if c.poll() is None]
    for child in running:
        child.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_WAIT_S
    for child in running:
        try:
            child.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
