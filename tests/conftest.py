"""Shared helpers for tests that start real tether processes."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imported_names(source: str) -> set[str]:
    """Every absolute module ``source`` imports and every name it imports from one (``a.b`` for
    ``from a import b``), wherever the import stands (a function's lazy import too), with
    ``importlib.import_module("...")`` and ``__import__("...")``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.update([node.module, *(f"{node.module}.{alias.name}" for alias in node.names)])
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and getattr(node.func, "attr", getattr(node.func, "id", None)) in ("import_module",
                                                                                   "__import__")):
            names.add(node.args[0].value)
    return names


def tether(*args: str, timeout: float = 120.0, check: bool = True) -> subprocess.CompletedProcess:
    """Run the real `tether` command line in a child process."""
    result = subprocess.run(
        [sys.executable, "-m", "tether", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    if check and result.returncode != 0:
        raise AssertionError(
            f"tether {' '.join(args)} exited {result.returncode}\n"
            f"stdout:\n{result.stdout}\nstderr:\n{result.stderr}"
        )
    return result


def wait_for_file(path: Path, process: subprocess.Popen, timeout: float = 30.0) -> str:
    """The content of ``path`` once a child has written it; fails if the child dies first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            return path.read_text().strip()
        if process.poll() is not None:
            raise AssertionError(f"process exited {process.returncode} before writing {path}")
        time.sleep(0.02)
    raise AssertionError(f"{path} not written within {timeout} s")


def marked_processes(variable: str, value: Path) -> list[int]:
    """Processes other than this one whose environment sets ``variable`` to ``value`` resolved:
    how a study or a search finds every process it started."""
    marker = f"{variable}={value.resolve()}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                if marker in (entry / "environ").read_bytes().split(b"\0"):
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


@pytest.fixture
def learner_process(tmp_path):
    """Start `tether learn` with extra --set options; stops it (SIGTERM) after the test."""
    started: list[subprocess.Popen] = []

    def start(*sets: str) -> tuple[subprocess.Popen, str, Path]:
        run_dir = tmp_path / f"run{len(started)}"
        argv = [sys.executable, "-m", "tether", "learn", "--run-dir", str(run_dir)]
        for pair in sets:
            argv += ["--set", pair]
        process = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        started.append(process)
        endpoint = wait_for_file(run_dir / "endpoint", process)
        return process, endpoint, run_dir

    yield start
    for process in started:
        if process.poll() is None:
            process.terminate()
        process.wait(timeout=10)
