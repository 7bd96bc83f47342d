"""`tether run`: one learner and K simulator processes as real subprocesses, supervised.

The launcher starts the learner, waits for the endpoint it bound (written to the run directory
once the socket is bound, so there is no sleeping and no port guessing), starts the simulators,
and then watches. A simulator that fails is started again (``sims.restarts`` times each; the
learner re-issues the episodes it lost); the learner failing, a simulator out of restarts, or
Ctrl-C stops them all and the launcher exits non-zero.
"""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from learner.config import SimulatorPlan, load_config, resumed_config
from learner.records import read_events
from learner.run_dir import ENDPOINT_FILE
from tether.affinity import PinningError, Placement, pin, this_machine
from tether.lifetime import ending_with_this_process

ENDPOINT_WAIT_S = 300.0
"""How long a live learner may take to bind: it only ends a hang (a learner that exits is seen
at once), and a learner starting on a starved machine took over 60 s."""
SIM_EXIT_WAIT_S = 15.0
STOP_WAIT_S = 5.0
POLL_S = 0.05
VALIDATION_WAIT_S = 600.0
"""How long the simulators of a run that stops early wait for an answer: the learner validates
each checkpoint before it answers them again (learner.early_stop)."""
RESTART_DELAY_S = 1.0
"""Pause before starting a failed simulator again: no tight loop of crashes, and the learner
sees its old session fall silent before the new one takes over its name."""


class LaunchError(RuntimeError):
    """A child process failed; the message says which and how."""


def run_experiment(
    config_path: str | None, overrides: dict[str, Any], run_dir: Path, *, resume: bool = False
) -> None:
    """Launch the run that ``config_path`` + ``overrides`` describe into ``run_dir``, or with
    ``resume`` continue the run there (its own config; overrides as `--resume` allows)."""
    # Refuse a bad config before starting anything.
    config = resumed_config(run_dir, overrides) if resume else load_config(config_path, overrides)
    if resume:
        learner_args = ["--resume", str(run_dir)]
    else:
        learner_args = [*(["--config", config_path] if config_path else []), "--run-dir", str(run_dir)]
    for key, value in overrides.items():
        learner_args += ["--set", f"{key}={json.dumps(value)}"]
    try:
        cpus = this_machine(config.training.torch_threads) if config.sims.pin_cpus else None
    except PinningError as err:
        raise LaunchError(str(err)) from None
    waits = VALIDATION_WAIT_S if config.training.stop_when is not None else None
    launch(learner_args, run_dir, config.sims, cpus, reply_timeout_s=waits)


def launch(learner_args: list[str], run_dir: Path, sims: SimulatorPlan,
           cpus: Placement | None = None, *, reply_timeout_s: float | None = None) -> None:
    """Run one learner (`tether learn` + args) and its simulators to the end, each
    pinned to its share of ``cpus`` when given; the simulators wait ``reply_timeout_s`` for
    an answer (their own default when None)."""
    children: dict[str, subprocess.Popen] = {}
    started = time.time()
    try:
        endpoint_file = run_dir / ENDPOINT_FILE
        stale = _identity(endpoint_file)  # a resumed run's old file, until the learner replaces it
        children["learner"] = _start([sys.executable, "-m", "tether", "learn", *learner_args],
                                     cpus and cpus.learner)
        endpoint = _wait_for_endpoint(run_dir, children["learner"], stale, started)

        def start_sim(name: str) -> subprocess.Popen:
            waits = [] if reply_timeout_s is None else ["--reply-timeout", str(reply_timeout_s)]
            return _start([sys.executable, "-m", "tether", "sim", "--endpoint", endpoint,
                           "--envs", str(sims.envs), "--name", name, *waits], cpus and cpus.sims)

        for k in range(sims.processes):
            children[f"sim-{k}"] = start_sim(f"sim-{k}")
        _supervise(children, start_sim, sims.restarts, run_dir, started)
    except KeyboardInterrupt:
        # Ctrl-C reached the children too (one process group): let them unwind first.
        _stop(children.values(), grace_s=STOP_WAIT_S)
        raise
    finally:
        _stop(children.values())


def _start(argv: list[str], cpus: frozenset[int] | None) -> subprocess.Popen:
    """Children report on the launcher's stderr, so its stdout stays for results (eval's JSON);
    they end with the launcher even when it is killed outright (tether.lifetime)."""
    child = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=sys.stderr,
                             preexec_fn=ending_with_this_process())
    if cpus:
        pin(child.pid, cpus)
    return child


def _identity(path: Path) -> tuple[int, int] | None:
    try:
        status = path.stat()
    except FileNotFoundError:
        return None
    return status.st_ino, status.st_mtime_ns


def _wait_for_endpoint(run_dir: Path, learner: subprocess.Popen, stale: tuple[int, int] | None,
                       started: float) -> str:
    path = run_dir / ENDPOINT_FILE
    deadline = time.monotonic() + ENDPOINT_WAIT_S
    while time.monotonic() < deadline:
        found = _identity(path)
        if found is not None and found != stale:
            return path.read_text().strip()
        if learner.poll() is not None:
            raise _learner_exit(learner, run_dir, started, " before binding")
        time.sleep(POLL_S)
    raise LaunchError(f"learner did not bind within {ENDPOINT_WAIT_S:.0f} s")


def _learner_exit(learner: subprocess.Popen, run_dir: Path, started: float,
                  when: str = "") -> LaunchError:
    """The learner's exit status, and why where it said so: its ``failed`` event in the run's
    events.jsonl (tether.cli) since this launch ``started``."""
    try:
        failures = [e for e in read_events(run_dir) if e["event"] == "failed" and e["time"] >= started]
    except (OSError, ValueError):  # no run directory, or a line cut short by a crash
        failures = []
    why = f": {failures[-1]['error']}" if failures else ""
    return LaunchError(f"learner exited with status {learner.returncode}{when}{why}")


def _supervise(
    children: dict[str, subprocess.Popen],
    start_sim: Callable[[str], subprocess.Popen],
    restarts: int,
    run_dir: Path,
    started: float,
) -> None:
    learner = children["learner"]
    restarts_left = {name: restarts for name in children if name != "learner"}
    due: dict[str, float] = {}  # failed simulators and when to start them again
    while learner.poll() is None:
        for name, status in [(name, child.poll()) for name, child in children.items()]:
            if status in (None, 0) or name == "learner" or name in due:
                continue
            if restarts_left[name] == 0:
                raise LaunchError(f"{name} exited with status {status}, and has no restarts left")
            restarts_left[name] -= 1
            print(f"tether run: {name} exited with status {status}; starting it again in "
                  f"{RESTART_DELAY_S:.0f} s ({restarts_left[name]} restarts left)",
                  file=sys.stderr, flush=True)
            due[name] = time.monotonic() + RESTART_DELAY_S
        for name in [name for name, at in due.items() if at <= time.monotonic()]:
            children[name] = start_sim(name)
            del due[name]
        time.sleep(POLL_S)
    if learner.returncode != 0:
        raise _learner_exit(learner, run_dir, started)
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
